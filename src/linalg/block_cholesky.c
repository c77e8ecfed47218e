/*
 * Up-looking sparse Cholesky in blocks (see linalg.h): 3x3 for the Gauss-Newton normal equations,
 * whose unknowns come three to a node, and 4x4 for the certificate (a node's translation and
 * rotation, two complex numbers).  The same algorithm as cholesky.c with a node where that has a
 * scalar: block row k of L from the elimination-tree reach of block column k of H, one block
 * triangular solve against the rows above, and the diagonal block's own dense Cholesky.  Working
 * on the node graph keeps the index work (reach, scatter, cursors) a ninth (a sixteenth) of the
 * scalar factor's.
 */
#include <math.h>
#include <string.h>

#include "linalg/linalg.h"

#define VFS_B 3
#define VFS_BCHOL(name) vfs_bchol_##name
#include "linalg/block_cholesky_body.h"
#undef VFS_BCHOL
#undef VFS_B

#define VFS_B 4
#define VFS_BCHOL(name) vfs_bchol4_##name
#include "linalg/block_cholesky_body.h"
#undef VFS_BCHOL
#undef VFS_B

size_t vfs_bchol_request(const cs_dis *S, int nb, int hnz, int bs)
{
    size_t lnz = (size_t)S->cp[nb], bb = (size_t)(bs * bs);
    /* one allocation: L's values, H's values, the dense block work vector, then the int arrays */
    return sizeof(double) * bb * (lnz + (size_t)hnz + (size_t)nb) +
           sizeof(int) * ((size_t)nb + 1 + lnz + 3 * (size_t)nb);
}

void vfs_bchol_free(vfs_bchol *F)
{
    vfs_heap_free(F->config, F->Lx); /* the start of the one block */
    memset(F, 0, sizeof *F);
}
