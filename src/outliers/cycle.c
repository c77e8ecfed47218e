/*
 * §6 outlier removal by cycle consistency (docs/ALGORITHM.md §6), and what the project adds to it.
 *
 * WHY.  A single false loop closure bends a least-squares map, and the linear method cannot wrap
 * its equations in a robust kernel, so outliers are removed before the solve (§6) and checked
 * once more against the solution afterwards (recheck.c, beyond the draft).
 *
 * CANDIDATES AND THE BACKBONE.  For each pair of consecutive dense indices k, k+1, the first edge
 * joining them (either direction) whose sensor is not LOOP_CLOSURE is the odometry backbone.
 * Every other edge is a candidate and is tested: loop closures by sensor, edges between
 * non-consecutive nodes, and duplicate or LOOP_CLOSURE edges between consecutive nodes.  Where no
 * backbone edge joins k and k+1 the chain breaks; each unbroken stretch is a "run".  Backbone
 * edges are trusted and never blamed: (1) every alternative path of a closure runs along backbone
 * segments, so blame given to odometry would be spread over tens of steps a path and could never
 * single one step out, while the few candidate edges of a path can be singled out; (2) the
 * backbone is the spanning tree that holds the graph together, so a removed step has no
 * replacement; (3) odometry comes from continuous tracking, which does not suffer the gross
 * failure of place recognition (the wrong place) that makes false closures.
 *
 * PRIOR (§6).  p = 0.1 / 0.2 / 0.3 when the edge's σ² (§3: (tr Σ_tt + Σ_θθ)/2) is below
 * config.outlier_sigma2_low / between / above config.outlier_sigma2_high (defaults 0.01, 0.1).
 * A walk's weight is Σ -ln(1 - p) over its measured edges, minus the log of the prior probability
 * that it holds no outlier: lighter walks are found and used first ("paths of low prior outlier
 * probability preferred"; with equal priors, the fewest edges).  Among edges that share the blame
 * of a disagreement equally, the one with the larger p takes it.
 *
 * ALTERNATIVE PATHS (paths.c).  The backbone is composed once into prefix products, O(n): P_k,
 * node k's pose in its run's frame, S_k, the summed world-frame covariance of the steps before k
 * (each step's Ω⁻¹ moved by Ad(P) from the frame of its end node), and W_k their prior weight.  A
 * backbone segment between any two nodes of a run is then O(1) however many steps it follows:
 * T = P_x⁻¹ P_y, covariance Ad(P_y⁻¹) |S_y - S_x| Ad(P_y⁻¹)'.  The compressed graph has the
 * endpoints of candidate edges as key nodes, and as edges the candidate edges and one backbone
 * segment between consecutive key nodes of a run: O(candidates) nodes and edges.  For a candidate
 * c = (a -> b), two Dijkstra searches by prior weight grow from a and from b in the compressed
 * graph without c, alternately on the lighter frontier.  A key node x settled by both gives the
 * walk T_ax·T_xb ("one intermediate node"), an edge x-y between the two settled sets the walk
 * T_ax·T_xy·T_yb ("two intermediate nodes"); since each "node" may sit at the end of a backbone
 * segment, a closure parallel to c one or two steps away is a 3- or 4-edge walk, and longer walks
 * follow as the frontiers grow.  Walks appear in about weight order; one that uses a candidate
 * edge twice is dropped, and two that use the same candidate edges are one estimate (met again at
 * another node: told apart by a running hash of each tree path's edges, so at O(K) a walk).  The
 * searches stop at K = config.outlier_max_paths distinct walks.  Walks are limited to
 * config.outlier_max_path_edges measured edges (a backbone segment counts its steps); when no walk
 * exists within that, the search is repeated without the limit ("longer when none exist"), within
 * the same settle and scan caps.  Each step carries its first-order covariance (compose:
 * C = Ad(T2⁻¹) C1 Ad(T2⁻¹)' + C2; inverse: Ad(T) C Ad(T)', the g2o right-perturbation
 * convention), composed lazily only along the tree paths of walks that are used.
 *
 * ONE COMPARISON (§6).  The estimates of T_ab are the direct measurement Z_c and the P <= K walks
 * T_p, each expressed relative to the direct as v = t2v(Z_c⁻¹ T) (b's frame, θ wrapped), with
 * covariance Ω_c⁻¹ for the direct and C_p for a walk.
 *  - Gate (beyond the draft): two estimates disagree when the Mahalanobis distance of their
 *    difference under the sum of their covariances exceeds config.outlier_chi2_reject (16.27, the
 *    χ²(3) 0.999 quantile).  The sum ignores the edges two walks share, which overstates the
 *    variance of their difference: the gate errs towards agreement.
 *  - IQR (§6): per component x, y, θ (θ unwrapped about the lightest walk, so a cluster never
 *    straddles ±π) the Tukey fence [Q1 - k IQR, Q3 + k IQR], k = config.outlier_iqr_k (1.5).
 *  - An estimate DISAGREES when it disagrees (gate) with more than half of the other estimates
 *    and, with four or more estimates, also lies outside the fence in some component, or agrees
 *    with none of them.  The fence makes the verdict robust to covariances that are too
 *    optimistic: an estimate inside the natural spread of the others is not flagged, whatever the
 *    stated covariances say.  It is waived for an estimate that agrees with no other at all: when
 *    the alternatives form two clusters (one through another false closure), a false direct lies
 *    between them, inside the fence.  With fewer than four estimates Tukey's fence cannot put any
 *    value outside (a property of the quartiles), so the gate decides alone.  An estimate that
 *    agrees with at least half of the others AGREES; any other is inconclusive and votes neither
 *    way.
 *
 * BLAME AND THE RULE.  Each candidate edge collects votes over all the comparisons it takes part
 * in: its own (its direct measurement) and those of other candidates whose walks use it.
 *  - for: an agreeing direct gives +1 to c; an agreeing walk gives +1 to each of its candidate
 *    edges, but only if it agrees with an estimate that does not contain that edge (walks that
 *    agree because they share an edge say nothing about that edge); at most +1 a comparison.
 *  - against: a disagreeing direct gives +1 to c.  Disagreeing walks are explained by the edges
 *    they share (a greedy hitting set): the candidate edge contained in the most disagreeing walks
 *    of the comparison is blamed (ties to the larger prior p, then shared equally), the walks it
 *    explains are set aside, and so on until every disagreeing walk holding a candidate edge is
 *    explained; each blamed edge gets its share of one.
 *  - rule: a candidate edge is REJECTED_CYCLE when against > for: most of its comparisons flag it.
 *    Where its own comparison did not, the verdict says so (blamed by other comparisons).
 *  - two passes: the comparisons whose walks used an edge the first pass rejected have their votes
 *    taken back and are repeated with the rejected edges left out of every walk, so one false
 *    closure cannot make a true one look inconsistent through a walk it spoils (the others would
 *    come out the same and are not repeated).  Each comparison's votes are logged for this.
 *
 * BRIDGES.  A bridge lies on no cycle, so no walk can contain it and it has no alternative: it
 * collects no votes and is never rejected.  As a guarantee for edges that only together hold parts
 * of the graph together, the rejected edges are then restored, weakest evidence first
 * (against - for), for as long as they reconnect components of the accepted set (connect.c,
 * union-find, O(m α(n))).  The restored ones say "kept to keep the graph connected".
 *
 * AFTER THE SOLVE (recheck.c and solve/robust.c, beyond the draft).  With the full method, when the
 * map fails the global chi2 test the robust polish (GNC, truncated least squares, from the
 * odometry) re-decides every candidate; then each candidate is judged by the innovation test:
 * its change of chi2 against the innovation covariance (measurement plus the relative pose's
 * marginal covariance in the solution), leave-one-out for the edges the solution used, at a
 * threshold that holds the gate's false-alarm rate for the whole map.  A rejected edge that
 * passes is READMITTED, a used one that fails is REJECTED_CHI2, and the solve repeats from the
 * linear stage while that changes the set.  The linear methods, which have no least-squares
 * optimum to test at, judge e'Ωe against the gate: an accepted edge above it is REJECTED_CHI2
 * unless its own comparison agreed with the alternatives (VERIFIED: against a map bent by a false
 * closure the cycle test could not reach, true closures fit badly too).  The connectivity
 * guarantee holds throughout.
 *
 * COMPLEXITY.  Building: O(n + m) (backbone, prefix products, compressed graph, priors).  One
 * comparison: each search settles at most 64 K key nodes and scans at most 512 K adjacency entries
 * (binary heap: O(K log K)), stopping at K distinct walks; a new walk costs its tree paths, the
 * estimates their lazy composition, the gate O(K²) and the fence O(K²) (insertion sort of K + 1
 * values).  So a comparison is O(K² + K log K), independent of the graph's size, and the test is
 * O(n + m + c·(1 + r)·K²) for c candidate edges, r the fraction repeated by the second pass: linear
 * in the edges for a fixed K (12 by default).  Memory (solve scratch): about 100 B a node, 140 B an
 * edge and 750 B a candidate edge, plus the vote log (up to 576 B a candidate, sized to what the
 * scratch has left; without room for it the second pass repeats every comparison).
 *
 * MEASURED (bench/outliers.sh, bench/results/outliers.md; 3000-keyframe cities, seeds 1 and 2,
 * 5 / 10 / 20 % false closures): every false closure rejected, by the cycle test alone, and no
 * true one; final ATE equal to the clean optimum's (0.273 / 0.404 m); whole solve 39-70 ms, of
 * which the test 21-42 ms.  GTSAM GNC (TLS) from odometry: 74-85 % of the false closures, 1.3-2.7 %
 * of the true ones, ATE 19-44 m; GTSAM LM from odometry: ATE 33-43 m.  On intel, MIT, manhattan
 * and city10000 nothing is rejected and chi2 is the best known (the test: 10, 0.3, 30, 143 ms).
 */
#include <math.h>
#include <string.h>

#include "core/se2.h"
#include "outliers/cycle_internal.h"

/* per comparison: one outcome per estimate */
enum { OUT_AGREE = 0, OUT_DISAGREE = 1, OUT_UNSURE = 2 };

/* what one comparison gave one edge (every candidate edge it involved, votes or not) */
typedef struct vfs_vote {
    uint32_t edge;
    float df, da;
} vfs_vote;

typedef struct vfs_cycle {
    vfs_paths G;
    uint32_t K;
    double gate, iqr_k;
    uint32_t max_hops;        /* config.outlier_max_path_edges */
    /* per edge */
    float *vote_for, *vote_against;
    uint32_t *slot;           /* index in touch[] during a comparison, VFS_NO_INDEX otherwise */
    uint32_t *count;          /* hitting-set counts, zero between uses */
    uint8_t *own;             /* outcome of the edge's own comparison, OUT_* or 3 = none */
    uint8_t *own_bits;        /* fence components of that outcome */
    uint16_t *own_paths, *own_dis;
    /* the comparison under way: the edges it involves and what it gives them */
    vfs_vote *touch;
    uint32_t touch_n, touch_cap;
    /* the log of pass 1, so pass 2 can take a comparison's votes back: log_off/log_len per edge */
    vfs_vote *log;
    uint32_t *log_off, *log_len, log_n, log_cap;
    int log_full;
    /* per comparison, K + 1 estimates */
    vfs_est *est;
    double (*v)[3];
    uint32_t *nd;
    uint64_t *agree;          /* bit r: agrees with estimate r (N <= 64) */
    uint8_t *out, *fence, *covered;
    uint32_t *list_off, *list_len, *blamed;
} vfs_cycle;

/*
 * An upper bound on the scratch vfs_outliers_cycle() takes on a graph of at most `nodes` and
 * `edges`, for any config with outlier_max_paths <= max_paths and outlier_max_path_edges <=
 * max_path_edges (the arena's vfslam_limits), for vfs_scratch_bytes().  It mirrors
 * vfs_paths_build(), cycle_alloc(), the final order/key arrays and vfs_keep_connected() with
 * every quantity at the largest the graph allows, every size being monotone in them:
 *   candidates <= m (every edge may be one), key nodes nk <= min(n, 2m),
 *   adjacency <= 2m candidate entries + 2 (nk - 1) chain segments,
 *   walk_cap = min(K, 63, candidates + 1), settle_cap = min(64 K, nk),
 *   heap_cap = min(adjacency, 512 K) + 2, pool_cap = walk_cap min(H, 128, m) + 128.
 * Each array costs its elements (paths.c's ALLOC adds one) and 16 bytes for its alignment (or the
 * one byte an empty one takes).  The vote log takes what is left (none needed: without it pass 2
 * repeats every comparison), so it is not counted.
 */
size_t vfs_outlier_scratch_bytes(size_t nodes, size_t edges, size_t max_paths, size_t max_path_edges)
{
#define ARR(count, size) (bytes = vfs_size_add(bytes, vfs_size_add(vfs_size_mul((count), (size)), 16)))
    size_t n = nodes, m = edges, K = max_paths, H = max_path_edges, bytes = 0;
    size_t nk = n < 2 * m ? n : 2 * m;
    size_t adj = vfs_size_add(vfs_size_mul(2, m), nk > 0 ? vfs_size_mul(2, nk - 1) : 0);
    size_t walk_cap = K < 63 ? K : 63;
    size_t settle = vfs_size_mul(64, K), relax = vfs_size_mul(512, K), heap, per_walk, pool;
    if (walk_cap > m + 1) walk_cap = m + 1;
    if (settle > nk) settle = nk;
    heap = (adj < relax ? adj : relax) + 2;
    per_walk = H < 128 ? H : 128;
    if (per_walk > m) per_walk = m;
    pool = vfs_size_add(vfs_size_mul(walk_cap, per_walk), 128);
    /* vfs_paths_build: per node, per edge, the compressed graph, the searches */
    ARR(n + 1, 4);                      /* bb */
    ARR(n + 1, 4);                      /* run */
    ARR(n + 1, sizeof(vfs_rt));         /* P */
    ARR(n + 1, sizeof(vfs_cov3));       /* S */
    ARR(n + 1, sizeof(double));         /* W */
    ARR(m + 1, sizeof(double));         /* w */
    ARR(m + 1, sizeof(double));         /* p */
    ARR(m + 1, 1);                      /* excluded */
    ARR(m + 1, sizeof(vfs_est));        /* Z */
    ARR(n + 1, 4);                      /* key_of */
    ARR(nk + 1, 4);                     /* key_node */
    ARR(nk + 2, 4);                     /* adj_start */
    ARR(adj + 1, sizeof(vfs_adj));      /* adj */
    ARR(nk + 1, 4);                     /* fill */
    ARR(pool + 1, 4);                   /* pool */
    ARR(2 * nk + 1, sizeof(vfs_reach)); /* reach */
    ARR(nk + 1, sizeof(vfs_est));       /* est[0] */
    ARR(nk + 1, sizeof(vfs_est));       /* est[1] */
    ARR(heap + 1, sizeof(vfs_heap_item)); /* heap[0] */
    ARR(heap + 1, sizeof(vfs_heap_item)); /* heap[1] */
    ARR(walk_cap + 1, sizeof(vfs_walk)); /* walks */
    ARR(settle + 3, 4);                 /* climb */
    /* cycle_alloc: per edge (vote_for .. own_dis, log_off, log_len), per estimate, per pool entry */
    ARR(m, sizeof(float));
    ARR(m, sizeof(float));
    ARR(m, 4);
    ARR(m, 4);
    ARR(m, 1);
    ARR(m, 1);
    ARR(m, sizeof(uint16_t));
    ARR(m, sizeof(uint16_t));
    ARR(walk_cap + 1, sizeof(vfs_est));
    ARR(walk_cap + 1, sizeof(double[3]));
    ARR(walk_cap + 1, 4);               /* nd */
    ARR(walk_cap + 1, sizeof(uint64_t)); /* agree */
    ARR(walk_cap + 1, 1);               /* out */
    ARR(walk_cap + 1, 1);               /* fence */
    ARR(walk_cap + 1, 1);               /* covered */
    ARR(walk_cap + 1, 4);               /* list_off */
    ARR(walk_cap + 1, 4);               /* list_len */
    ARR(pool, 4);                       /* blamed */
    ARR(pool + 1, sizeof(vfs_vote));    /* touch */
    ARR(m, 4);                          /* log_off */
    ARR(m, 4);                          /* log_len */
    /* vfs_outliers_cycle's order and key, then vfs_keep_connected's parent, under everything */
    ARR(m + 1, 4);
    ARR(m + 1, sizeof(double));
    ARR(n, 4);
#undef ARR
    return bytes;
}

/* Everything beyond the paths (built first, in Cy->G). */
static int cycle_alloc(vfs_cycle *Cy, const vfs_stage *S)
{
    uint32_t m = S->graph->edge_count, K;
    vfs_scratch *s = S->scratch;
    K = Cy->G.walk_cap;
    Cy->K = Cy->G.walk_cap;
    Cy->gate = S->config->outlier_chi2_reject;
    Cy->iqr_k = S->config->outlier_iqr_k;
    Cy->max_hops = S->config->outlier_max_path_edges;
    Cy->vote_for = vfs_scratch_alloc(s, sizeof(float) * m);
    Cy->vote_against = vfs_scratch_alloc(s, sizeof(float) * m);
    Cy->slot = vfs_scratch_alloc(s, sizeof(uint32_t) * m);
    Cy->count = vfs_scratch_alloc(s, sizeof(uint32_t) * m);
    Cy->own = vfs_scratch_alloc(s, m);
    Cy->own_bits = vfs_scratch_alloc(s, m);
    Cy->own_paths = vfs_scratch_alloc(s, sizeof(uint16_t) * m);
    Cy->own_dis = vfs_scratch_alloc(s, sizeof(uint16_t) * m);
    Cy->est = vfs_scratch_alloc(s, sizeof(vfs_est) * (K + 1));
    Cy->v = vfs_scratch_alloc(s, sizeof(double[3]) * (K + 1));
    Cy->nd = vfs_scratch_alloc(s, sizeof(uint32_t) * (K + 1));
    Cy->agree = vfs_scratch_alloc(s, sizeof(uint64_t) * (K + 1));
    Cy->out = vfs_scratch_alloc(s, K + 1);
    Cy->fence = vfs_scratch_alloc(s, K + 1);
    Cy->covered = vfs_scratch_alloc(s, K + 1);
    Cy->list_off = vfs_scratch_alloc(s, sizeof(uint32_t) * (K + 1));
    Cy->list_len = vfs_scratch_alloc(s, sizeof(uint32_t) * (K + 1));
    Cy->blamed = vfs_scratch_alloc(s, sizeof(uint32_t) * Cy->G.pool_cap);
    Cy->touch_cap = Cy->G.pool_cap + 1;
    Cy->touch = vfs_scratch_alloc(s, sizeof(vfs_vote) * Cy->touch_cap);
    Cy->log_off = vfs_scratch_alloc(s, sizeof(uint32_t) * m);
    Cy->log_len = vfs_scratch_alloc(s, sizeof(uint32_t) * m);
    /* up to 48 entries a comparison, in what the scratch has left after the arrays still to come
     * (order and key, 12 B an edge); when it runs out, pass 2 repeats every comparison instead */
    {
        size_t want = 48u * (size_t)Cy->G.candidates + Cy->touch_cap;
        size_t reserve = 12u * ((size_t)m + 1) + 4u * ((size_t)S->graph->node_count + 1) + 256u;
        size_t left = s->size > s->used + reserve ? (s->size - s->used - reserve) / sizeof(vfs_vote) : 0;
        if (left > 16) left -= 16; /* alignment */
        Cy->log_cap = (uint32_t)(want < left ? want : left);
        Cy->log = Cy->log_cap ? vfs_scratch_alloc(s, sizeof(vfs_vote) * Cy->log_cap) : NULL;
        if (!Cy->log) Cy->log_cap = 0;
    }
    Cy->log_n = 0;
    Cy->log_full = 0;
    if (!Cy->vote_for || !Cy->vote_against || !Cy->slot || !Cy->count || !Cy->own || !Cy->touch ||
        !Cy->log_off || !Cy->log_len ||
        !Cy->own_bits || !Cy->own_paths || !Cy->own_dis || !Cy->est || !Cy->v || !Cy->nd || !Cy->agree ||
        !Cy->out || !Cy->fence || !Cy->covered || !Cy->list_off || !Cy->list_len || !Cy->blamed)
        return VFSLAM_ERR_SCRATCH;
    memset(Cy->count, 0, sizeof(uint32_t) * m);
    memset(Cy->vote_for, 0, sizeof(float) * m);
    memset(Cy->vote_against, 0, sizeof(float) * m);
    for (K = 0; K < m; ++K) {
        Cy->slot[K] = VFS_NO_INDEX;
        Cy->log_len[K] = 0;
    }
    return VFSLAM_OK;
}

/* a small sort: at most K + 1 values */
static void sort_f64(double *a, uint32_t n)
{
    uint32_t i, j;
    double t;
    for (i = 1; i < n; ++i) {
        t = a[i];
        for (j = i; j > 0 && a[j - 1] > t; --j) a[j] = a[j - 1];
        a[j] = t;
    }
}

/* type-7 quantile of sorted a[0..n) */
static double quantile(const double *a, uint32_t n, double q)
{
    double h = q * (double)(n - 1);
    uint32_t lo = (uint32_t)floor(h);
    if (lo + 1 >= n) return a[n - 1];
    return a[lo] + (h - (double)lo) * (a[lo + 1] - a[lo]);
}

/* The walks of candidate c within max_hops: est[1..P] and their edge lists; returns P. */
static uint32_t collect_walks(vfs_cycle *Cy, uint32_t c, uint32_t max_hops)
{
    vfs_paths *G = &Cy->G;
    uint32_t i;
    vfs_paths_search(G, c, max_hops);
    for (i = 0; i < G->walk_n; ++i) {
        Cy->list_off[i + 1] = G->walks[i].off;
        Cy->list_len[i + 1] = G->walks[i].len;
        vfs_walk_estimate(G, &G->walks[i], &Cy->est[i + 1]);
    }
    return G->walk_n;
}

/* does estimate r (0: the direct, which holds only the tested edge) use edge e? */
static int walk_has(const vfs_cycle *Cy, uint32_t r, uint32_t e)
{
    uint32_t i;
    if (r == 0) return 0;
    for (i = 0; i < Cy->list_len[r]; ++i)
        if (Cy->G.pool[Cy->list_off[r] + i] == e) return 1;
    return 0;
}

/* the entry of edge e in the comparison under way (added on first use) */
static vfs_vote *touched(vfs_cycle *Cy, uint32_t e)
{
    if (Cy->slot[e] == VFS_NO_INDEX) {
        vfs_vote *v = &Cy->touch[Cy->touch_n];
        Cy->slot[e] = Cy->touch_n++;
        v->edge = e;
        v->df = v->da = 0.0f;
    }
    return &Cy->touch[Cy->slot[e]];
}

/* one "for" per comparison and edge */
static void vote_for(vfs_cycle *Cy, uint32_t e)
{
    touched(Cy, e)->df = 1.0f;
}

/* Disagreeing walks explained by the candidate edges they share (greedy hitting set). */
static void blame_walks(vfs_cycle *Cy, uint32_t P)
{
    const double *p = Cy->G.p;
    uint32_t q, i, b;
    for (q = 1; q <= P; ++q) Cy->covered[q] = Cy->out[q] != OUT_DISAGREE;
    for (;;) {
        uint32_t best = 0, nb = 0;
        double pmax = -1.0;
        for (q = 1; q <= P; ++q)
            if (!Cy->covered[q])
                for (i = 0; i < Cy->list_len[q]; ++i) Cy->count[Cy->G.pool[Cy->list_off[q] + i]]++;
        for (q = 1; q <= P; ++q)
            if (!Cy->covered[q])
                for (i = 0; i < Cy->list_len[q]; ++i) {
                    uint32_t e = Cy->G.pool[Cy->list_off[q] + i];
                    if (Cy->count[e] > best || (Cy->count[e] == best && p[e] > pmax)) {
                        best = Cy->count[e];
                        pmax = p[e];
                    }
                }
        if (best > 0) {
            /* the edges shared by the most disagreeing walks, the least trusted of them */
            for (q = 1; q <= P; ++q)
                if (!Cy->covered[q])
                    for (i = 0; i < Cy->list_len[q]; ++i) {
                        uint32_t e = Cy->G.pool[Cy->list_off[q] + i];
                        if (Cy->count[e] == best && p[e] == pmax) {
                            Cy->blamed[nb++] = e;
                            Cy->count[e] = UINT32_MAX;
                        }
                    }
            for (q = 1; q <= P; ++q)
                for (i = 0; i < Cy->list_len[q] && !Cy->covered[q]; ++i)
                    if (Cy->count[Cy->G.pool[Cy->list_off[q] + i]] == UINT32_MAX) Cy->covered[q] = 1;
            for (b = 0; b < nb; ++b) touched(Cy, Cy->blamed[b])->da += 1.0f / (float)nb;
        }
        for (q = 1; q <= P; ++q)
            for (i = 0; i < Cy->list_len[q]; ++i) Cy->count[Cy->G.pool[Cy->list_off[q] + i]] = 0;
        if (best == 0) break; /* what is left holds only backbone: nothing to blame */
    }
}

/* One comparison (§6) for candidate c: its votes into Cy->touch (not applied yet). */
static void compare(vfs_cycle *Cy, uint32_t c)
{
    uint32_t P, N, q, r, i, j, dis0 = 0;
    uint8_t bits0 = 0;

    /* the paper's short paths come first by weight; longer ones only when none exist within
     * config.outlier_max_path_edges (the search's settle and scan caps still bound the work) */
    P = collect_walks(Cy, c, Cy->max_hops);
    if (P == 0) P = collect_walks(Cy, c, UINT32_MAX / 2);
    Cy->own_paths[c] = (uint16_t)(P > 65535 ? 65535 : P);
    Cy->own_dis[c] = 0;
    Cy->own_bits[c] = 0;
    Cy->own[c] = 3;
    if (P == 0) return; /* no alternative: nothing to compare */
    N = P + 1;
    Cy->est[0] = Cy->G.Z[c];
    for (q = 0; q < N; ++q) {
        vfslam_pose d = vfs_rt_between(Cy->est[0].T, Cy->est[q].T);
        if (q == 0) d.x = d.y = d.theta = 0.0;
        Cy->v[q][0] = d.x;
        Cy->v[q][1] = d.y;
        Cy->v[q][2] = d.theta;
        Cy->nd[q] = 0;
        Cy->fence[q] = 0;
        Cy->agree[q] = 0;
    }
    /* the gate, pairwise */
    for (q = 0; q < N; ++q)
        for (r = q + 1; r < N; ++r) {
            double d[3], d2;
            if (q == 0) {
                d[0] = Cy->v[r][0]; d[1] = Cy->v[r][1]; d[2] = Cy->v[r][2];
            } else {
                vfslam_pose b = vfs_rt_between(Cy->est[q].T, Cy->est[r].T);
                d[0] = b.x; d[1] = b.y; d[2] = b.theta;
            }
            d2 = vfs_mahalanobis(d, &Cy->est[q].C, &Cy->est[r].C);
            if (!(d2 > Cy->gate)) {
                Cy->agree[q] |= (uint64_t)1 << r;
                Cy->agree[r] |= (uint64_t)1 << q;
            } else {
                Cy->nd[q]++;
                Cy->nd[r]++;
                if (q == 0) ++dis0;
            }
        }
    /* the IQR fence per component (§6); θ about the lightest walk so clusters do not wrap */
    if (N >= 4) {
        double center = Cy->v[1][2], a[64]; /* N <= 64: K is capped at 63 */
        for (j = 0; j < 3; ++j) {
            double q1, q3, iqr, lo, hi;
            for (q = 0; q < N; ++q)
                a[q] = j == 2 ? vfs_wrap_angle(Cy->v[q][2] - center) : Cy->v[q][j];
            sort_f64(a, N);
            q1 = quantile(a, N, 0.25);
            q3 = quantile(a, N, 0.75);
            iqr = q3 - q1;
            lo = q1 - Cy->iqr_k * iqr;
            hi = q3 + Cy->iqr_k * iqr;
            for (q = 0; q < N; ++q) {
                double x = j == 2 ? vfs_wrap_angle(Cy->v[q][2] - center) : Cy->v[q][j];
                if (x < lo || x > hi) Cy->fence[q] |= (uint8_t)(1u << j);
            }
        }
    }
    for (q = 0; q < N; ++q) {
        int majority = 2 * Cy->nd[q] > N - 1, isolated = Cy->nd[q] == N - 1;
        if (!majority) Cy->out[q] = OUT_AGREE;
        else if (N < 4 || Cy->fence[q] || isolated) Cy->out[q] = OUT_DISAGREE;
        else Cy->out[q] = OUT_UNSURE;
    }
    /* which components the direct is off in, for the reason line */
    if (N >= 4) {
        bits0 = Cy->fence[0];
    } else if (Cy->out[0] == OUT_DISAGREE) {
        for (j = 0; j < 3; ++j) {
            double s2 = Cy->est[0].C.a[j == 0 ? 0 : j == 1 ? 3 : 5] +
                        Cy->est[1].C.a[j == 0 ? 0 : j == 1 ? 3 : 5];
            if (Cy->v[1][j] * Cy->v[1][j] > 9.0 * s2) bits0 |= (uint8_t)(1u << j);
        }
    }
    Cy->own[c] = Cy->out[0];
    Cy->own_bits[c] = bits0;
    Cy->own_dis[c] = (uint16_t)(dis0 > 65535 ? 65535 : dis0);

    /* votes; every edge of every walk is touched, so pass 2 knows what this comparison used */
    for (q = 1; q <= P; ++q)
        for (i = 0; i < Cy->list_len[q]; ++i) touched(Cy, Cy->G.pool[Cy->list_off[q] + i]);
    if (Cy->out[0] == OUT_DISAGREE) touched(Cy, c)->da += 1.0f;
    else if (Cy->out[0] == OUT_AGREE) vote_for(Cy, c);
    /* an edge of an agreeing walk is supported only by an estimate without it: walks that agree
     * because they share an edge say nothing about that edge */
    for (q = 1; q <= P; ++q)
        if (Cy->out[q] == OUT_AGREE)
            for (i = 0; i < Cy->list_len[q]; ++i) {
                uint32_t e = Cy->G.pool[Cy->list_off[q] + i];
                for (r = 0; r < N; ++r)
                    if (r != q && (Cy->agree[q] >> r & 1u) && !walk_has(Cy, r, e)) {
                        vote_for(Cy, e);
                        break;
                    }
            }
    blame_walks(Cy, P);
}

/* A comparison, its votes applied (and logged in pass 1). */
static void run_comparison(vfs_cycle *Cy, uint32_t c, int keep_log)
{
    uint32_t i;
    Cy->touch_n = 0;
    compare(Cy, c);
    touched(Cy, c); /* the edge itself is always part of its comparison */
    if (keep_log && !Cy->log_full && Cy->log_n + Cy->touch_n > Cy->log_cap) Cy->log_full = 1;
    if (keep_log && !Cy->log_full) {
        Cy->log_off[c] = Cy->log_n;
        Cy->log_len[c] = Cy->touch_n;
    }
    for (i = 0; i < Cy->touch_n; ++i) {
        const vfs_vote *v = &Cy->touch[i];
        Cy->vote_for[v->edge] += v->df;
        Cy->vote_against[v->edge] += v->da;
        Cy->slot[v->edge] = VFS_NO_INDEX;
        if (keep_log && !Cy->log_full) Cy->log[Cy->log_n++] = *v;
    }
}

/* The rule: a candidate edge is rejected when against > for.  Returns how many are. */
static uint32_t decide(vfs_cycle *Cy, uint8_t *active)
{
    uint32_t k, rejected = 0;
    for (k = 0; k < Cy->G.m; ++k) {
        if (vfs_is_backbone(&Cy->G, k)) continue;
        /* float sums of shares: a tie must stay a tie after votes are taken back */
        active[k] = (uint8_t)!(Cy->vote_against[k] > Cy->vote_for[k] + 1e-4f);
        rejected += !active[k];
    }
    return rejected;
}

int vfs_outliers_cycle(const vfs_stage *S, uint8_t *active, vfs_check *checks)
{
    vfs_cycle Cy;
    size_t mark = S->scratch->used;
    uint32_t m = S->graph->edge_count, k, rejected = 0, compared;
    uint32_t *order;
    double *key;
    int rc;

    for (k = 0; k < m; ++k) {
        active[k] = 1;
        memset(&checks[k], 0, sizeof checks[k]);
        checks[k].verdict = VFSLAM_VERDICT_ACCEPTED;
        checks[k].innovation = (float)NAN; /* until the innovation test runs */
    }
    rc = vfs_paths_build(&Cy.G, S);
    if (rc == VFSLAM_OK && Cy.G.candidates == 0) { /* all backbone: nothing to compare */
        for (k = 0; k < m; ++k) checks[k].components = VFS_CHECK_BACKBONE;
        S->scratch->used = mark;
        return VFSLAM_OK;
    }
    if (rc == VFSLAM_OK) rc = cycle_alloc(&Cy, S);
    if (rc != VFSLAM_OK) {
        S->scratch->used = mark;
        return rc;
    }
    /* pass 1: every comparison on the whole graph; a streaming deadline is checked every 32
     * comparisons (the verdicts are then left as they were: every edge accepted, none judged) */
    for (k = 0, compared = 0; k < m; ++k) {
        if (vfs_is_backbone(&Cy.G, k)) continue;
        run_comparison(&Cy, k, 1);
        if (S->deadline_ms > 0.0 && (compared++ & 31u) == 0 && vfs_deadline_passed(S)) {
            S->scratch->used = mark;
            return VFS_DEADLINE_PASSED;
        }
    }
    rejected = decide(&Cy, active);
    /* pass 2: the comparisons whose walks used an edge pass 1 rejected are taken back and
     * repeated with those edges left out of every walk; the others would come out the same */
    if (rejected > 0) {
        for (k = 0; k < m; ++k) Cy.G.excluded[k] = (uint8_t)!active[k];
        if (Cy.log_full) { /* no complete log: repeat everything */
            memset(Cy.vote_for, 0, sizeof(float) * m);
            memset(Cy.vote_against, 0, sizeof(float) * m);
            for (k = 0; k < m; ++k)
                if (!vfs_is_backbone(&Cy.G, k)) run_comparison(&Cy, k, 0);
        } else {
            for (k = 0; k < m; ++k) {
                uint32_t i, hit;
                if (vfs_is_backbone(&Cy.G, k)) continue;
                /* the edge itself is never in its own walks: only the others count */
                hit = 0;
                for (i = 0; i < Cy.log_len[k] && !hit; ++i) {
                    uint32_t e = Cy.log[Cy.log_off[k] + i].edge;
                    hit = e != k && Cy.G.excluded[e];
                }
                if (!hit) continue;
                for (i = 0; i < Cy.log_len[k]; ++i) {
                    const vfs_vote *v = &Cy.log[Cy.log_off[k] + i];
                    Cy.vote_for[v->edge] -= v->df;
                    Cy.vote_against[v->edge] -= v->da;
                }
                run_comparison(&Cy, k, 0);
            }
        }
        decide(&Cy, active);
    }
    rejected = 0;
    order = vfs_scratch_alloc(S->scratch, sizeof(uint32_t) * (m + 1));
    key = vfs_scratch_alloc(S->scratch, sizeof(double) * (m + 1));
    if (!order || !key) {
        S->scratch->used = mark;
        return VFSLAM_ERR_SCRATCH;
    }
    for (k = 0; k < m; ++k) {
        vfs_check *ck = &checks[k];
        if (vfs_is_backbone(&Cy.G, k)) {
            ck->components = VFS_CHECK_BACKBONE;
            continue;
        }
        ck->paths = Cy.own_paths[k];
        ck->disagreeing = Cy.own_dis[k];
        ck->components = Cy.own_bits[k];
        if (fabsf(Cy.vote_for[k]) < 1e-4f && fabsf(Cy.vote_against[k]) < 1e-4f)
            ck->components |= VFS_CHECK_UNVERIFIED; /* no conclusive comparison either way */
        if (active[k] && Cy.own[k] == OUT_AGREE) ck->components |= VFS_CHECK_VERIFIED;
        if (!active[k]) {
            ck->verdict = VFSLAM_VERDICT_REJECTED_CYCLE;
            if (Cy.own[k] != OUT_DISAGREE) ck->components |= VFS_CHECK_BLAMED;
            key[k] = (double)Cy.vote_against[k] - (double)Cy.vote_for[k];
            order[rejected++] = k;
        }
    }
    /* no set of rejections may disconnect the graph: restore the weakest-evidence ones first */
    vfs_sort_by_key(order, rejected, key);
    vfs_keep_connected(S, active, checks, order, rejected);
    S->scratch->used = mark;
    return VFSLAM_OK;
}
