/*
 * §6 internals shared by the files of src/outliers/ (cycle.c has the design).  Not installed.
 *
 *   paths.c    the odometry backbone, its prefix products, the compressed graph and the bounded
 *              bidirectional search for alternative paths; SE(2) covariance propagation (the
 *              transforms themselves, vfs_rt, are core/se2.h's)
 *   cycle.c    one comparison per candidate edge (IQR fence + Mahalanobis gate), blame, votes
 *   recheck.c  the chi2 test against a solution
 *   connect.c  keeping the accepted set connected (no bridge is ever rejected); a small sort
 *   status.c   vfslam_get_edge_status
 */
#ifndef VFSLAM_OUTLIERS_CYCLE_INTERNAL_H
#define VFSLAM_OUTLIERS_CYCLE_INTERNAL_H

#include "core/se2.h"
#include "outliers/outliers.h"

/* vfs_check.components: bits 0-2 are the components in which the edge's own estimate fell
 * outside the IQR fence (x, y, theta); the others say how the verdict came about. */
#define VFS_CHECK_X 0x01u
#define VFS_CHECK_Y 0x02u
#define VFS_CHECK_THETA 0x04u
#define VFS_CHECK_BACKBONE 0x08u   /* odometry backbone: trusted, not a candidate */
#define VFS_CHECK_UNVERIFIED 0x10u /* candidate without any conclusive comparison */
#define VFS_CHECK_KEPT 0x20u       /* would be rejected, kept so the graph stays connected */
#define VFS_CHECK_BLAMED 0x40u     /* rejected on blame from other edges' comparisons */
#define VFS_CHECK_VERIFIED 0x80u   /* its own comparison agreed with the alternatives */

/* adjacency entry of the compressed graph: `edge` is an edge index, or VFS_CHAIN_EDGE for the
 * odometry segment between two consecutive key nodes of one run */
#define VFS_CHAIN_EDGE 0xFFFFFFFEu

/* a symmetric 3x3 covariance over (x, y, theta): xx xy xt yy yt tt (the g2o order) */
typedef struct vfs_cov3 {
    double a[6];
} vfs_cov3;

/* an estimate of a relative transform with its first-order covariance, expressed in the frame
 * at the end of the transform (the g2o convention: right perturbation) */
typedef struct vfs_est {
    vfs_rt T;
    vfs_cov3 C;
} vfs_est;

typedef struct vfs_adj {
    uint32_t key;  /* neighbour key node */
    uint32_t edge; /* edge index or VFS_CHAIN_EDGE */
} vfs_adj;

/* search state of one key node, for one of the two searches of a comparison (40 bytes: the
 * searches touch these in random order, the estimates below only on the walks used) */
typedef struct vfs_reach {
    double w;         /* prior weight from the root: sum of -ln(1 - p) */
    uint64_t sig;     /* sum of a hash of each candidate edge on the tree path (dedupe) */
    uint32_t stamp;   /* the search that wrote it; stale entries count as unreached */
    uint32_t parent;  /* key reached from (VFS_NO_INDEX at the root) */
    uint32_t via;     /* edge index or VFS_CHAIN_EDGE */
    uint32_t hops;    /* measured edges from the root */
    uint8_t settled;
    uint8_t has_est;  /* est[] is composed lazily, only for keys on walks that are used */
} vfs_reach;

typedef struct vfs_heap_item {
    double w;
    uint32_t key;
    uint32_t hops;
} vfs_heap_item;

/* a walk a ~> x -(via)-> y ~> b found by the two searches (via VFS_NO_INDEX: meeting at x == y),
 * with the candidate edges it uses (sorted) at pool[off .. off + len) */
typedef struct vfs_walk {
    double w;
    uint64_t sig;      /* the sum of its tree paths' and via's edge hashes */
    uint32_t hops;
    uint32_t x, via, y;
    uint32_t off, len;
} vfs_walk;

/* Everything the cycle test builds, in the solve scratch. */
typedef struct vfs_paths {
    const vfs_stage *stage;     /* the graph, settings and scratch the test works on */
    uint32_t n, m;
    uint32_t candidates;       /* edges that are not backbone */
    uint32_t max_hops;         /* the current search's cap on measured edges */
    uint32_t settle_cap;       /* key nodes settled per search */
    uint32_t relax_cap;        /* adjacency entries scanned per search */
    uint32_t walk_cap;         /* distinct walks collected before the searches stop (K) */
    /* the backbone: bb[k] joins nodes k and k+1 (VFS_NO_INDEX: the chain breaks there) */
    uint32_t *bb;
    /* per node: run start, pose in the run's frame, prefix world covariance and prior weight */
    uint32_t *run;
    vfs_rt *P;
    vfs_cov3 *S;
    double *W;
    /* per edge: -ln(1 - p) of its §6 prior, and 1 where the edge is excluded from paths */
    double *w;
    double *p;
    vfs_est *Z;                /* per edge: the measurement and its covariance */
    uint8_t *excluded;
    /* compressed graph over the key nodes (endpoints of candidate edges) */
    uint32_t *key_of;          /* node -> key, VFS_NO_INDEX */
    uint32_t *key_node;        /* key -> node (ascending) */
    uint32_t nk;
    uint32_t *adj_start;       /* nk + 1 */
    vfs_adj *adj;
    /* two searches */
    vfs_reach *reach;          /* 2 per key: [2k] the search from a, [2k + 1] from b */
    vfs_est *est[2];           /* root -> key, valid where reach.has_est */
    vfs_heap_item *heap[2];
    uint32_t heap_n[2], heap_cap;
    uint32_t stamp;
    uint32_t *climb;           /* settle_cap + 2 keys: the lazy composition's stack */
    vfs_walk *walks;
    uint32_t walk_n;
    uint32_t *pool, pool_cap, pool_used; /* the walks' candidate edges */
} vfs_paths;

/* paths.c */
int vfs_paths_build(vfs_paths *G, const vfs_stage *S);
int vfs_is_backbone(const vfs_paths *G, uint32_t k);
/* Both searches from the endpoints of candidate edge c, c left out, walks of at most max_hops
 * measured edges; fills G->walks with up to walk_cap distinct walks, in about weight order (the
 * order the two frontiers meet them). */
void vfs_paths_search(vfs_paths *G, uint32_t c, uint32_t max_hops);
/* A walk as an estimate of T_ab (a = from, b = to of the searched edge). */
void vfs_walk_estimate(vfs_paths *G, const vfs_walk *W, vfs_est *out);

/* covariances over vfs_rt (core/se2.h) and their propagation (paths.c) */
void vfs_cov_from_info(const double info[6], vfs_cov3 *C);
void vfs_cov_adjoint(vfs_rt T, const vfs_cov3 *C, vfs_cov3 *out); /* Ad(T) C Ad(T)' */
void vfs_est_compose(const vfs_est *A, const vfs_est *B, vfs_est *out);
void vfs_est_inverse(const vfs_est *A, vfs_est *out);
/* r' (C1 + C2)^-1 r; 0 (no evidence either way) when the sum is not positive definite */
double vfs_mahalanobis(const double r[3], const vfs_cov3 *C1, const vfs_cov3 *C2);

/* connect.c: restore rejected edges (in the order given) until the active set connects every
 * node; sets VFS_CHECK_KEPT and verdict ACCEPTED on each edge it restores.  Returns how many. */
uint32_t vfs_keep_connected(const vfs_stage *S, uint8_t *active, vfs_check *checks,
                            const uint32_t *order, uint32_t count);
/* sort idx[0..n) by key[idx[i]] ascending (heap sort: no allocation, O(n log n)) */
void vfs_sort_by_key(uint32_t *idx, uint32_t n, const double *key);

#endif /* VFSLAM_OUTLIERS_CYCLE_INTERNAL_H */
