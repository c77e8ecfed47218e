/*
 * §5 GPS equations for the seed system, on node positions with the exact node equations
 * substituted, p_i = c_y p_iy + c_x p_ix (c_y = 1/(1 - i), c_x = -i/(1 - i)), so the unknown count
 * stays at 2n virtual nodes.
 *   procedure 5, adjacent fixes:  p_c - p_b = w (p_a - p_b),  w = (g_c - g_b) / (g_a - g_b)
 *   procedure 6, cross-map:       p_k - p_i = w (p_j - p_i),  w = (g_k - g_i) / (g_j - g_i)
 * with the draft's corrections: a triple with a side shorter than eps is skipped (continue, not
 * break), a rejected random draw is redrawn, and the ratio tests reject a vertex whose longer
 * adjacent side exceeds p_thres times the shorter.  Weight: sigma^2 = sigma_ij^2 + sigma_ik^2, the
 * variances of the two GPS translations (each the sum of its fixes' variances).
 */
#include <complex.h>
#include <math.h>

#include "core/splitmix.h"
#include "equations/gps.h"

#define VFS_GPS_SIDE_SIGMAS 10.0

static double complex fix_position(const vfs_gps_rec *g)
{
    return g->east_m + I * g->north_m;
}

/* §5 procedure 6's draws: splitmix64 is small, seedable (config.gps_seed) and the same on every
 * platform */
static uint32_t draw(uint64_t *state, uint32_t n)
{
    return (uint32_t)(vfs_splitmix64_next(state) % n);
}

/* both sides at vertex `at` are long enough, and the longer over the shorter is within p_thres */
static int vertex_ok(double side_a, double side_b, double ratio_max)
{
    double lo = fmin(side_a, side_b), hi = fmax(side_a, side_b);
    return lo > 0.0 && hi / lo <= ratio_max;
}

int vfs_gps_triangle_ok(const vfs_stage *S, uint32_t a, uint32_t b, uint32_t c)
{
    const vfs_gps_rec *G = S->graph->gps;
    double complex pa = fix_position(&G[a]), pb = fix_position(&G[b]), pc = fix_position(&G[c]);
    double ab = cabs(pb - pa), ac = cabs(pc - pa), bc = cabs(pc - pb), eps = S->config->gps_eps_m;
    if (G[a].node == G[b].node || G[a].node == G[c].node || G[b].node == G[c].node) return 0;
    /* beyond the draft: a side shorter than VFS_GPS_SIDE_SIGMAS times its own noise makes w
     * mostly noise, and the scale-free frames of §2 bend to fit it (DESIGN.md, GPS) */
    return ab > fmax(eps, VFS_GPS_SIDE_SIGMAS * hypot(G[a].std_m, G[b].std_m)) &&
           ac > fmax(eps, VFS_GPS_SIDE_SIGMAS * hypot(G[a].std_m, G[c].std_m)) &&
           bc > fmax(eps, VFS_GPS_SIDE_SIGMAS * hypot(G[b].std_m, G[c].std_m));
}

int vfs_gps_cross_ok(const vfs_stage *S, uint32_t a, uint32_t b, uint32_t c)
{
    const vfs_gps_rec *G = S->graph->gps;
    double complex pa = fix_position(&G[a]), pb = fix_position(&G[b]), pc = fix_position(&G[c]);
    double ab = cabs(pb - pa), ac = cabs(pc - pa), bc = cabs(pc - pb), r = S->config->gps_ratio_max;
    if (!vfs_gps_triangle_ok(S, a, b, c)) return 0;
    return vertex_ok(ab, ac, r) && vertex_ok(ab, bc, r) && vertex_ok(ac, bc, r);
}

/* one triangle equation p_k - p_i = w (p_j - p_i) on fixes (i, j, k), real-expanded into sys */
static void add_triangle(const vfs_stage *S, vfs_rsys *sys, uint32_t fi, uint32_t fj, uint32_t fk)
{
    const vfs_gps_rec *G = S->graph->gps;
    double complex gi = fix_position(&G[fi]), gj = fix_position(&G[fj]), gk = fix_position(&G[fk]);
    double complex w = (gk - gi) / (gj - gi);
    double s_ij = G[fi].std_m * G[fi].std_m + G[fj].std_m * G[fj].std_m;
    double s_ik = G[fi].std_m * G[fi].std_m + G[fk].std_m * G[fk].std_m;
    double weight = 1.0 / sqrt(s_ij + s_ik);
    /* coefficients on node positions, then on each node's two virtual nodes */
    const double complex cy = 1.0 / (1.0 - I), cx = -I / (1.0 - I);
    double complex coef[3];
    uint32_t node[3];
    int row = vfs_rsys_new_row(sys), crow = row / 2, t;
    double complex fixed = 0.0;
    (void)vfs_rsys_new_row(sys);
    node[0] = G[fk].node; coef[0] = 1.0;
    node[1] = G[fj].node; coef[1] = -w;
    node[2] = G[fi].node; coef[2] = w - 1.0;
    for (t = 0; t < 3; ++t) {
        double complex ax = coef[t] * cx, ay = coef[t] * cy;
        if (node[t] == 0) {
            /* the gauge node's virtual nodes are rho and i rho: the rho column */
            fixed += ax * 1.0 + ay * I;
            continue;
        }
        vfs_rsys_add_complex(sys, crow, 2 * (int)(node[t] - 1), creal(ax), cimag(ax), weight);
        vfs_rsys_add_complex(sys, crow, 2 * (int)(node[t] - 1) + 1, creal(ay), cimag(ay), weight);
    }
    vfs_rsys_rhs(sys, 0)[row] -= weight * creal(fixed);
    vfs_rsys_rhs(sys, 0)[row + 1] -= weight * cimag(fixed);
}

/* Delta_req: as configured, else a quarter of the fixes (at least 3); more triangles let the
 * least squares bend more of the scale-free local frames toward GPS noise (DESIGN.md, GPS).
 * Never more than twice the fixes: with procedure 5's g - 2 that keeps within the 3 triangles a
 * fix the solve scratch is planned for (vfs_scratch_bytes). */
static uint32_t cross_wanted(const vfs_stage *S)
{
    uint32_t want = S->graph->gps_count / 4, cap = 2u * S->graph->gps_count;
    if (S->config->gps_cross_triangles) want = S->config->gps_cross_triangles;
    else if (want < 3) want = 3;
    return want < cap ? want : cap;
}

uint32_t vfs_gps_max_triangles(const vfs_stage *S)
{
    return S->graph->gps_count < 3 ? 0 : S->graph->gps_count + cross_wanted(S);
}

uint32_t vfs_gps_add_triangles(const vfs_stage *S, vfs_rsys *sys)
{
    uint32_t g = S->graph->gps_count, q, added = 0, accepted = 0, draws, want;
    uint64_t state = S->config->gps_seed;
    if (g < 3) return 0;
    /* procedure 5: consecutive fixes in arrival order */
    for (q = 0; q + 2 < g; ++q)
        if (vfs_gps_triangle_ok(S, q, q + 1, q + 2)) {
            add_triangle(S, sys, q + 1, q, q + 2);
            ++added;
        }
    /* procedure 6: random well-shaped triangles across the map */
    want = cross_wanted(S);
    draws = S->config->gps_cross_draws ? S->config->gps_cross_draws : 20u * g;
    for (q = 0; q < draws && accepted < want; ++q) {
        uint32_t a = draw(&state, g), b = draw(&state, g), c = draw(&state, g);
        if (a == b || a == c || b == c || !vfs_gps_cross_ok(S, a, b, c)) continue; /* redraw */
        add_triangle(S, sys, a, b, c);
        ++accepted;
    }
    return added + accepted;
}
