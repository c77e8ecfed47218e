/**
 * @file vfslam.h
 * vfslam: a C99 pose-graph SLAM back end built on the virtual-frame linear method.
 *
 * The whole public surface of the core library.  Memory follows littlefs: the caller owns one
 * arena, sized by vfslam_required_bytes(&limits); every keyframe, edge, GPS fix, the complex
 * triplets of the paper's equations, and the solver's own scratch live in it.  Nothing on the
 * ingestion path (vfslam_add_*) allocates.  A solve allocates on the heap what CSparse's
 * analyses and products need and its factorisations (the project's QR and Cholesky factors),
 * all freed before it returns.  The library's own blocks come from the caller's
 * allocator (vfslam_config.alloc / release; libc's by default); CSparse's come from libc's malloc,
 * which Debian's libcxsparse gives no hook for.  Both are bounded before each factorisation:
 * vfslam_solve_bytes() tells the bound before a solve, vfslam_solve_stats.solve_bytes_predicted
 * after it, and vfslam_config.max_solve_bytes caps it (DESIGN.md "Solve memory"; BENCHMARKS.md
 * gives the measured peak against the bound).
 *
 * Sections cited as §N are those of docs/ALGORITHM.md (the paper restated and corrected);
 * DESIGN.md explains each deviation from it.
 *
 * Errors: every function that can fail returns a negative vfslam_error; vfslam_strerror() names the
 * code and vfslam_last_error() gives the detailed message of the last failure on a handle (which
 * node, which field).  A rejected call changes nothing.
 *
 * Threads: one handle, one thread at a time: no call on a handle may overlap another call on the
 * same handle, read-backs (vfslam_get_*, vfslam_last_error, ...) included (a read-back that
 * refuses its arguments writes the handle's message); the caller serialises.
 * Distinct handles in distinct arenas are independent and may be used from different threads at
 * once: the library has no writable globals.  The caller's hooks (config.alloc / release,
 * config.clock_ms) are then called from those threads, so they must be thread-safe themselves or
 * per handle.  (tests/test_threads.c checks this under ThreadSanitizer.)
 */
#ifndef VFSLAM_VFSLAM_H
#define VFSLAM_VFSLAM_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/**@{*/
/** The version of this header; the library built from the same tree has the same.  0.x: a minor
 *  release may change the API and the ABI, so the shared object's soname is
 *  libvfslam.so.MAJOR.MINOR while MAJOR is 0 (libvfslam.so.0.1), libvfslam.so.MAJOR after. */
#define VFSLAM_VERSION_MAJOR 0
#define VFSLAM_VERSION_MINOR 1
#define VFSLAM_VERSION_PATCH 0
#define VFSLAM_VERSION_STRING "0.1.0"
/**@}*/

/** Error codes: stable negative values. */
typedef enum vfslam_error {
    VFSLAM_OK = 0,
    VFSLAM_ERR_INVALID_ARGUMENT = -1,  /**< NULL pointer, unknown enum value, bad config field */
    VFSLAM_ERR_NOT_FINITE = -2,        /**< NaN or infinity in an input number */
    VFSLAM_ERR_NOT_POSITIVE_DEFINITE = -3, /**< information matrix not symmetric positive definite */
    VFSLAM_ERR_SELF_LOOP = -4,         /**< an edge from a node to itself */
    VFSLAM_ERR_UNKNOWN_NODE = -5,      /**< an id that was never added as a keyframe */
    VFSLAM_ERR_DUPLICATE_NODE = -6,    /**< a keyframe id added twice */
    VFSLAM_ERR_CAPACITY = -7,          /**< the arena is full: max_nodes / max_edges / max_gps reached
                                            (ingestion only; a solve's limits have their own codes) */
    VFSLAM_ERR_BUFFER_TOO_SMALL = -8,  /**< vfslam_init: fewer bytes than vfslam_required_bytes() */
    VFSLAM_ERR_BAD_LIMITS = -9,        /**< limits of zero, or so large that sizes overflow */
    VFSLAM_ERR_DISCONNECTED = -10,     /**< the graph has more than one connected component (the
                                            solve leaves unconnected keyframes out instead; kept
                                            for tools that need the whole graph) */
    VFSLAM_ERR_RANK_DEFICIENT = -11,   /**< the linear system does not determine every unknown */
    VFSLAM_ERR_NUMERICAL = -12,        /**< a non-finite intermediate or a failed factorisation */
    VFSLAM_ERR_OUT_OF_MEMORY = -13,    /**< an allocation of a solve failed (the caller's allocator,
                                            libc's, or CSparse's) */
    VFSLAM_ERR_NO_SOLUTION = -14,      /**< a pose asked for before one exists */
    VFSLAM_ERR_EMPTY = -15,            /**< solve with no keyframe, or two or more and no edge */
    VFSLAM_ERR_PARSE = -16,            /**< malformed input file (see the message: file:line: reason) */
    VFSLAM_ERR_IO = -17,               /**< a file could not be opened, read or written */
    VFSLAM_ERR_BAD_GPS = -18,          /**< latitude/longitude out of range, std_m <= 0 */
    VFSLAM_ERR_GPS_DEGENERATE = -19,   /**< no two GPS fixes on different keyframes more than gps_eps_m
                                            apart, or their solved positions coincide: no frame to fit */
    VFSLAM_ERR_NOT_AVAILABLE = -20,    /**< a feature not built into this library (e.g. GeographicLib) */
    VFSLAM_ERR_BAD_ALIGNMENT = -21,    /**< vfslam_init: buffer not aligned to 8 bytes */
    VFSLAM_ERR_SCRATCH = -22,          /**< a solve outgrew the arena's solve scratch (raise the
                                            limits the arena was sized for) */
    VFSLAM_ERR_SOLVE_MEMORY_LIMIT = -23, /**< a solve's heap would exceed config.max_solve_bytes
                                              (the message names the bytes it needs) */
    VFSLAM_ERR_LIVE_HANDLE = -24       /**< vfslam_init on a buffer that holds a live handle:
                                            vfslam_deinit it first */
} vfslam_error;

/** Where a relative pose came from; the values match the LCM edge_t constants. */
typedef enum vfslam_sensor {
    VFSLAM_SENSOR_ODOMETRY = 0,
    VFSLAM_SENSOR_IMU = 1,
    VFSLAM_SENSOR_WHEEL = 2,
    VFSLAM_SENSOR_LIDAR = 3,
    VFSLAM_SENSOR_CAMERA = 4,
    VFSLAM_SENSOR_LOOP_CLOSURE = 5,
    VFSLAM_SENSOR_COUNT = 6
} vfslam_sensor;

/** Which solver vfslam_solve() runs. */
typedef enum vfslam_method {
    /** §1-4, §7: the paper's joint virtual-node solve, quartic scale, registration. */
    VFSLAM_METHOD_SEED = 0,
    /** §8.2: frame axes, refined headings, then positions: with the headings fixed, and jointly
     *  with heading corrections (LAGO's linear step); the lower chi2 is kept. */
    VFSLAM_METHOD_DECOUPLED = 1,
    /** §8.3: decoupled estimate polished by SE(2) Gauss-Newton to the g2o optimum. */
    VFSLAM_METHOD_FULL = 2
} vfslam_method;

/** How each complex equation is weighted (§3 and §8.1). */
typedef enum vfslam_weighting {
    /** §3: one sigma^2 per transform, sigma^2 = (tr(Sigma_tt) + Sigma_thth) / 2, Sigma = Omega^-1. */
    VFSLAM_WEIGHTS_SCALAR = 0,
    /** §8.1: the 3x3 covariance propagated into each equation's residual; its rotation-invariant
     *  part (half the trace) weights the equation. */
    VFSLAM_WEIGHTS_COVARIANCE = 1
} vfslam_weighting;

/** Which CSparse factorisation solves the decoupled and Gauss-Newton least-squares systems.
 *  The seed method always uses QR, as the paper does (its system is too ill-conditioned to square). */
typedef enum vfslam_linear_solver {
    VFSLAM_LINEAR_QR = 0,        /**< sparse QR of the Jacobian, multifrontal on the node graph
                                      (AMD and elimination tree from CSparse; DESIGN.md) */
    VFSLAM_LINEAR_CHOLESKY = 1   /**< Cholesky of the normal equations (faster, the default): the
                                      project's up-looking factor on cs_schol's analysis, in 3x3
                                      node blocks for the polish (DESIGN.md "Deviation: Cholesky") */
} vfslam_linear_solver;

/** §6: what the solve does with transforms that cycle consistency implicates. */
typedef enum vfslam_outlier_mode {
    VFSLAM_OUTLIERS_KEEP = 0,    /**< use every edge */
    VFSLAM_OUTLIERS_REJECT = 1   /**< cycle test before the solve, chi2 test after it (default) */
} vfslam_outlier_mode;

/** When vfslam_update() solves (streaming, DESIGN.md "Streaming"). */
typedef enum vfslam_policy {
    VFSLAM_POLICY_ON_DEMAND = 0,        /**< only vfslam_solve() solves (for callers that schedule solves) */
    VFSLAM_POLICY_EVERY_N_KEYFRAMES = 1,/**< every policy_every_n new keyframes */
    VFSLAM_POLICY_LOOP_CLOSURE = 2,     /**< whenever a loop closure arrived since the last solve (default) */
    VFSLAM_POLICY_TIME_BUDGET = 3       /**< like LOOP_CLOSURE, within policy_budget_ms from the
                                             solve's start: the polish (full method) begins a
                                             Gauss-Newton iteration only when its expected cost
                                             fits, and what it leaves is continued at the next
                                             update (stats.budget_cut); a cold linear stage (after
                                             a loop the warm start cannot take) is not cut */
} vfslam_policy;

/** Whether a solve certifies its map (DESIGN.md "Certificate"): the chordal objective F of SE-Sync
 *  (Rosen et al. 2019) in complex form, its dual certificate S = M - blkdiag(0, Lambda), and one
 *  sparse Cholesky that proves S + eta I >= 0 (rounding included), so that no map has F below
 *  the reported bound. */
typedef enum vfslam_certify_mode {
    VFSLAM_CERTIFY_OFF = 0,     /**< no certificate (default) */
    /** after the method: refine to a critical point of F from the solution, check S; when the
     *  check refuses, escape along S's negative eigenvector (at most certify_escapes times) */
    VFSLAM_CERTIFY_CHECK = 1,
    /** CHECK, then (full method) polish the g2o objective again from the chordal estimate and
     *  keep whichever of the two maps has the lower chi2 (vfslam_certificate.chi2_restart) */
    VFSLAM_CERTIFY_RESTART = 2
} vfslam_certify_mode;

/** Capacities of one arena.  Zero-initialise it (`= {0}`, memset, or all five fields given) before
 *  setting fields one by one: the last two are optional, and 0 there means the config default. */
typedef struct vfslam_limits {
    uint32_t max_nodes;     /**< keyframes, >= 1 */
    uint32_t max_edges;     /**< relative-pose edges, >= 1 */
    uint32_t max_gps_fixes; /**< GPS fixes, may be 0 */
    /** §6: the largest config.outlier_max_paths the arena's solve scratch is sized for, in [2, 1000];
     *  0 = the default, 12.  vfslam_init and vfslam_set_config refuse a config above it. */
    uint32_t max_outlier_paths;
    /** §6: the largest config.outlier_max_path_edges the scratch is sized for, in [2, 100000];
     *  0 = the default, 64.  A config above it is refused likewise. */
    uint32_t max_outlier_path_edges;
} vfslam_limits;

/** Solver settings; start from vfslam_config_default() and change what you need. */
typedef struct vfslam_config {
    vfslam_method method;        /**< default VFSLAM_METHOD_FULL */
    vfslam_weighting weighting;  /**< default VFSLAM_WEIGHTS_COVARIANCE */
    vfslam_linear_solver linear_solver; /**< decoupled and polish stages, default CHOLESKY */
    /** §1 degenerate-triangle threshold, in virtual-frame units (the axes have length 1). */
    double eps_thres;            /**< default 1e-9 */
    int gn_max_iterations;       /**< §8.3 Gauss-Newton cap, default 20 */
    double gn_relative_tolerance; /**< stop when chi2 falls by less than this fraction, default 1e-6 */

    /* §6 outlier removal */
    vfslam_outlier_mode outliers;     /**< default VFSLAM_OUTLIERS_REJECT */
    double outlier_sigma2_low;        /**< §6 prior: sigma^2 below this -> p = 0.1 (default 0.01) */
    double outlier_sigma2_high;       /**< above this -> p = 0.3, between -> 0.2 (default 0.1) */
    double outlier_iqr_k;             /**< §6 fence [Q1 - k IQR, Q3 + k IQR], default 1.5 */
    double outlier_chi2_reject;       /**< a closure's e'Omega e above this after the solve is
                                           rejected; below it a cycle-rejected one is re-admitted
                                           (default 16.27: chi2, 3 dof, p = 0.001) */
    uint32_t outlier_max_paths;       /**< alternative paths collected per checked edge, default 12 */
    uint32_t outlier_max_path_edges;  /**< longest alternative path searched first, default 64
                                           edges; longer ones only when none fits */

    /* §5 GPS */
    double gps_eps_m;                 /**< triangles with a side shorter than this, or than 10 sigma of
                                           its two fixes, are skipped (default 1 m) */
    double gps_ratio_max;             /**< p_thres: longest/shortest side at a vertex, default 8 */
    uint32_t gps_cross_draws;         /**< f_max: random draws, 0 = 20 x fixes (default) */
    uint32_t gps_cross_triangles;     /**< Delta_req: accepted triangles, 0 = a quarter of the fixes; at most 2x the fixes */
    uint64_t gps_seed;                /**< cross-map triangle generator seed, default 1 */

    /* streaming */
    vfslam_policy policy;             /**< default VFSLAM_POLICY_LOOP_CLOSURE */
    uint32_t policy_every_n;          /**< EVERY_N_KEYFRAMES: N, default 10 */
    double policy_budget_ms;          /**< TIME_BUDGET: polish time cap, default 20 ms */

    /* certificate of global optimality (DESIGN.md "Certificate") */
    vfslam_certify_mode certify;      /**< default VFSLAM_CERTIFY_OFF */
    /** the largest shift eta on S's rotations a certificate may need, as a fraction of M's
     *  largest rotation diagonal entry: the bound is sum Lambda - n eta, so this caps the gap a
     *  certificate can have (default 1e-10; the eta proven is usually far smaller) */
    double certify_eta;
    uint32_t certify_escapes;         /**< escape steps when the check refuses, default 1 */

    /* the caller's memory and time (DESIGN.md "Memory and time") */
    /** every heap block the library itself takes during a solve comes from here (NULL, the
     *  default: malloc): the project's QR and Cholesky factors and the certificate's arrays, each
     *  released before the solve returns, on success or failure; a NULL return fails the solve
     *  with OUT_OF_MEMORY and changes nothing.  Set with `release`, or leave both NULL
     *  (vfslam_set_config refuses one without the other).  CSparse's own blocks (its analyses
     *  and products) come from libc's malloc in Debian's build, which takes no hook;
     *  they are counted in the bound (vfslam_solve_bytes, max_solve_bytes) all the same */
    void *(*alloc)(void *user, size_t bytes);
    void (*release)(void *user, void *block); /**< frees what `alloc` gave (NULL: free) */
    void *alloc_user;                 /**< passed to alloc and release */
    /** a monotonic clock in milliseconds (any origin) for the stats' times and the time budget;
     *  NULL (the default): CLOCK_MONOTONIC on POSIX, none on bare metal (times read 0, and a
     *  time budget needs a clock here) */
    double (*clock_ms)(void *user);
    void *clock_user;                 /**< passed to clock_ms */
    /** the most heap a solve may hold at once, in bytes, the caller's allocator's and CSparse's
     *  together (0, the default: no limit).  Each factorisation's live heap is predicted from its
     *  symbolic analysis before its numeric phase (vfslam_solve_bytes); one predicted above
     *  this fails the solve with SOLVE_MEMORY_LIMIT, whose message names the stage, the bytes it
     *  needs and the limit, and the solve changes nothing.  The symbolic analyses run before the
     *  check; a limit of at least vfslam_solve_bytes() is refused only by what that query leaves
     *  out (the full method's second start, the certificate's escape) */
    size_t max_solve_bytes;
} vfslam_config;

/** One relative-pose measurement: the pose of `to_id` in the frame of `from_id` (g2o EDGE_SE2). */
typedef struct vfslam_edge {
    /** the keyframe the measurement is made from: the frame dx, dy, dtheta are in */
    int64_t from_id;
    /** the keyframe whose pose in from_id's frame is measured */
    int64_t to_id;
    /**@{*/
    /** to_id's pose in from_id's frame: metres, metres, radians */
    double dx, dy, dtheta;
    /**@}*/
    /** upper triangle of the 3x3 information over (dx, dy, dtheta): I11 I12 I13 I22 I23 I33 */
    double information[6];
    /** where it came from: LOOP_CLOSURE, and any edge not between consecutive keyframes, is a
     *  closure (it triggers the streaming policies, §6 may reject it); another sensor between
     *  consecutive keyframes is the odometry backbone, trusted by §6 */
    vfslam_sensor sensor;
} vfslam_edge;

/** A pose in the map frame. */
typedef struct vfslam_pose {
    /**@{*/
    /** position in metres and heading in radians, [-pi, pi] (wrapped), counter-clockwise from the x axis */
    double x, y, theta;
    /**@}*/
} vfslam_pose;

/** Where a node's current pose came from. */
typedef enum vfslam_pose_source {
    VFSLAM_POSE_NONE = 0,       /**< not reachable from any solved or anchored node yet */
    VFSLAM_POSE_PROPAGATED = 1, /**< the first keyframe (the gauge), or composed along an edge
                                     from a node that had a pose */
    VFSLAM_POSE_SOLVED = 2      /**< from the last successful solve (or kept by vfslam_update's
                                     exact shortcut: only new keyframes, each on the optimum) */
} vfslam_pose_source;

/** What the certificate of a solve concluded. */
typedef enum vfslam_certificate_verdict {
    VFSLAM_CERTIFICATE_NOT_RUN = 0,   /**< config.certify off, or no solve yet */
    /** S + eta I >= 0 proven by a Cholesky factorisation whose rounding error is bounded and
     *  subtracted first: the chordal estimate is globally optimal up to relative_gap */
    VFSLAM_CERTIFICATE_CERTIFIED = 1,
    /** refused: S' (S without node 0) has a negative eigenvalue, witnessed by a vector whose
     *  Rayleigh quotient (lambda_min) is below zero by more than its rounding: the estimate is
     *  not certified by its dual certificate (it may be a local optimum only); the solve then
     *  tries config.certify_escapes escapes */
    VFSLAM_CERTIFICATE_REFUSED = 2,
    /** neither: no margin could be proven above the rounding it must cover (S' nearly singular
     *  in double precision: large maps with few loops), no negative eigenvalue was found
     *  (lambda_min >= 0 is the estimate); or a bound was proven (lower_bound, relative_gap) but
     *  its shift exceeds config.certify_eta's cap; or the refinement to a critical point failed
     *  numerically (lambda_min NAN) */
    VFSLAM_CERTIFICATE_UNDECIDED = 3
} vfslam_certificate_verdict;

/** The certificate of one solve (vfslam_solve_stats.certificate, vfslam_get_certificate).
 *  F is SE-Sync's objective sum kappa |R_j - R_i R_ij|_F^2 + tau |t_j - t_i - R_i t_ij|^2 over the
 *  edges the solve used, kappa = Omega_thth, tau = 2 / tr(Sigma_tt); times in milliseconds. */
typedef struct vfslam_certificate {
    vfslam_certificate_verdict verdict; /**< certified, refused, or not run */
    double objective;        /**< F at the refined chordal estimate (a feasible map: an upper bound) */
    double lower_bound;      /**< CERTIFIED (and UNDECIDED with a bound above the cap): no map has F
                                  below this; otherwise -INFINITY */
    double relative_gap;     /**< (objective - lower_bound) / objective; INFINITY without a bound */
    double lambda_min;       /**< REFUSED, UNDECIDED without a bound: the estimate of S's smallest
                                  eigenvalue (see REFUSED); else NAN */
    double eta;              /**< the shift on the rotations proven to make S + eta I >= 0 (from the
                                  criticality residual and S' >= mu I); NAN when none was proven */
    double eta_relative;     /**< eta / ||M||_inf (M's largest absolute row sum) */
    double rounding;         /**< the bound on the rounding of forming and factorising S' that was
                                  taken off the proven eigenvalue bound, so that a pass is a proof */
    double gradient_norm;    /**< |grad F| on the manifold at the estimate (first-order criticality) */
    int refine_iterations;   /**< Gauss-Newton steps on F from the method's solution */
    int escapes;             /**< escape steps taken from a refused estimate */
    int escaped;             /**< 1: an escape step reached a certified estimate */
    double objective_first;  /**< F at the first refined estimate, before any escape */
    double ms_refine;        /**< refinement to the critical point */
    double ms_check;         /**< forming S and its factorisation (and lambda_min when refused) */
    double ms_escape;        /**< escape steps and their re-checks */
    double chi2_restart;     /**< RESTART: chi2 of the polish started from the chordal estimate; NAN otherwise */
} vfslam_certificate;

/** What a solve did.  Times in milliseconds of wall clock; chi2 is the g2o objective over the
 *  edges the solve used (rejected ones left out; vfslam_chi2() counts every edge). */
typedef struct vfslam_solve_stats {
    /** the method that ran (config.method) */
    vfslam_method method;
    /**@{*/
    /** what the solve saw: keyframes, edges, GPS fixes */
    uint32_t nodes, edges, gps_fixes;
    /**@}*/
    /** keyframes no edge connects to the gauge node (the first keyframe): the solve left them
     *  out, they keep VFSLAM_POSE_NONE and their edges VFSLAM_VERDICT_UNCHECKED until an edge
     *  connects them */
    uint32_t nodes_unconnected;
    double chi2_linear;      /**< after the linear stage (seed or decoupled) */
    double chi2_final;       /**< after the whole method */
    double scale;            /**< seed: the quartic's rho (1 for exact data); others: 1 */
    int iterations;          /**< Gauss-Newton iterations (full) */
    double ms_linear;        /**< equations, QR, scale and frames */
    double ms_polish;        /**< Gauss-Newton */
    double ms_total;         /**< the whole solve */
    size_t qr_nnz_r;         /**< nonzeros in the largest factor of this solve: R (QR) or L (Cholesky) */
    size_t qr_nnz_v;         /**< nonzeros in its Householder vectors (0 for Cholesky) */
    size_t qr_bytes;         /**< bytes of that factorisation and the matrices it was formed from */
    /** the heap this solve was predicted to hold at its peak: the largest of its factorisations'
     *  predictions (each made from its symbolic analysis before its numeric phase, with what
     *  the solve held beside it), glibc's block rounding included; a bound on the measured peak
     *  (DESIGN.md "Solve memory") */
    size_t solve_bytes_predicted;
    uint32_t edges_rejected; /**< §6: edges the solve left out */
    uint32_t edges_readmitted; /**< rejected by the cycle test, re-admitted by the chi2 test */
    int warm_start;          /**< 1: the polish started from the previous solution (streaming) */
    /** TIME_BUDGET: 1 when the budget stopped the polish before it converged (it begins an
     *  iteration only when its expected cost fits): the poses are its last accepted iterate (with
     *  no iteration begun: the previous solution, the new keyframes composed on it), and the
     *  solve stays due, so the next vfslam_update continues from them */
    int budget_cut;
    /** TIME_BUDGET: 1 when the whole-graph §6 cycle test was due but its last run took longer than
     *  the budget: the verdicts were carried over instead (vfslam_solve always runs it) */
    int cycle_test_deferred;
    int georeferenced;       /**< 1: GPS fixed the map to east/north (vfslam_get_pose_enu) */
    double ms_outliers;      /**< time in §6 */
    double ms_certify;       /**< the certificate, all parts (0 when not run) */
    vfslam_certificate certificate; /**< config.certify's verdict (NOT_RUN when off) */
} vfslam_solve_stats;

/** §6: what the last solve made of an edge. */
typedef enum vfslam_verdict {
    VFSLAM_VERDICT_UNCHECKED = 0,      /**< not part of a solve yet: added since the last one, or
                                            between keyframes no edge connects to the first one */
    VFSLAM_VERDICT_ACCEPTED = 1,       /**< used by the last solve */
    VFSLAM_VERDICT_REJECTED_CYCLE = 2, /**< alternative paths disagree with it (§6) */
    VFSLAM_VERDICT_REJECTED_CHI2 = 3,  /**< its chi2 against the solution failed the test */
    VFSLAM_VERDICT_READMITTED = 4      /**< cycle-rejected, then re-admitted by the chi2 test */
} vfslam_verdict;

/** §6: what the last solve made of one edge, and why (vfslam_get_edge_status). */
typedef struct vfslam_edge_status {
    vfslam_verdict verdict;  /**< accepted, rejected (and by which test), re-admitted */
    double chi2;             /**< e' Omega e of the edge at the last solution (NAN before one) */
    uint32_t paths;          /**< alternative paths compared (§6) */
    uint32_t paths_disagreeing; /**< of those, how many failed the chi2 gate against the edge's
                                     own measurement (config.outlier_chi2_reject) */
    char reason[96];         /**< one line for logs: "cycle: 6 of 7 alternative paths disagree (x, theta)" */
} vfslam_edge_status;

/** A similarity z -> scale e^{i rotation} z + (east, north): the local map frame into GPS east/north. */
typedef struct vfslam_georef {
    /**@{*/
    /** the similarity: scale (1 for a metric map), rotation in radians, translation in metres */
    double scale, rotation, east, north;
    /**@}*/
    /**@{*/
    double origin_lat_deg, origin_lon_deg; /**< the first geodetic fix (NAN for local fixes) */
    /**@}*/
} vfslam_georef;

/** A handle: opaque, laid out by vfslam_init at the start of the caller's arena. */
typedef struct vfslam vfslam_t;

/* --- set-up -------------------------------------------------------------------------------- */

/** Fill a config with the documented defaults (nothing happens when `config` is NULL).
 *  Errors: none.  Memory: writes `*config` only. */
void vfslam_config_default(vfslam_config *config);

/** Bytes an arena for these limits needs; 0 if max_nodes or max_edges is 0, a limit exceeds
 *  INT32_MAX / 8, max_outlier_paths or max_outlier_path_edges is non-zero and outside its range, or
 *  the size overflows size_t.
 *  Errors: none (0, also for a NULL `limits`).  Memory: none: a computation. */
size_t vfslam_required_bytes(const vfslam_limits *limits);

/**
 * Lay the handle out in `buffer` (8-byte aligned, `bytes` >= vfslam_required_bytes(limits)).
 * `config` may be NULL for the defaults (outlier_max_paths and outlier_max_path_edges lowered to
 * the limits' max_outlier_paths / max_outlier_path_edges when those are smaller).  Nothing is
 * allocated; the buffer must outlive the handle.  A buffer that holds a live handle is refused
 * (LIVE_HANDLE), so that a second init cannot wipe a map by mistake: vfslam_deinit it first.
 * Errors: INVALID_ARGUMENT (also a config's outlier_max_paths or outlier_max_path_edges above the
 * limits' max_outlier_paths / max_outlier_path_edges), BAD_LIMITS, BUFFER_TOO_SMALL, BAD_ALIGNMENT,
 * LIVE_HANDLE.
 * Memory: the handle and every region of the arena (DESIGN.md) lie in `buffer`; no heap.
 */
int vfslam_init(void *buffer, size_t bytes, const vfslam_limits *limits,
                const vfslam_config *config, vfslam_t **out);

/** End a handle: its buffer may then be freed or given to vfslam_init again.  The handle holds
 *  no heap between calls, so nothing else is released; any later call on it returns
 *  INVALID_ARGUMENT.  Errors: INVALID_ARGUMENT (NULL, not a live handle).  Memory: none. */
int vfslam_deinit(vfslam_t *slam);

/** Replace the solver settings between solves (a new eps_thres re-derives every edge's equations,
 *  O(edges)); a rejected config changes nothing.  Errors: INVALID_ARGUMENT (NULL, a field out of
 *  range, outlier_max_paths or outlier_max_path_edges above what the arena was sized for:
 *  vfslam_limits.max_outlier_paths / max_outlier_path_edges).  Memory: in the arena; no heap. */
int vfslam_set_config(vfslam_t *slam, const vfslam_config *config);

/** Copy the settings in force into `*config`.  Errors: INVALID_ARGUMENT (NULL).  Memory: none. */
int vfslam_get_config(const vfslam_t *slam, vfslam_config *config);

/* --- ingestion: O(1), allocation-free ---------------------------------------------------- */

/**
 * Add a keyframe.  The first keyframe fixes the map frame (the gauge, §4).  `timestamp` is in
 * seconds, from any epoch the caller keeps (the bridge gives LCM's utime / 1e6, the TUM export
 * writes it as given); the library only stores it and gives it back.
 * Errors: INVALID_ARGUMENT, NOT_FINITE (timestamp), DUPLICATE_NODE, CAPACITY.
 * Memory: O(1) in the arena; no heap.
 */
int vfslam_add_keyframe(vfslam_t *slam, int64_t id, double timestamp);

/**
 * Add a relative-pose edge between two existing keyframes and append its two complex equations
 * (§2) to the arena.  Errors: INVALID_ARGUMENT (NULL, sensor out of range), NOT_FINITE (also
 * |dx|, |dy| or |dtheta| above 1e9, where chi2 would overflow), NOT_POSITIVE_DEFINITE (also an
 * information so small that its covariance overflows), SELF_LOOP, UNKNOWN_NODE, CAPACITY.
 * Memory: O(1) in the arena (the edge record and its complex triplets); no heap.
 */
int vfslam_add_edge(vfslam_t *slam, const vfslam_edge *edge);

/**
 * Add a GPS fix on an existing keyframe: WGS84 latitude/longitude in degrees, horizontal standard
 * deviation in metres.  Errors: INVALID_ARGUMENT, NOT_FINITE, BAD_GPS, UNKNOWN_NODE, CAPACITY.
 * Also INVALID_ARGUMENT when the handle holds local fixes, NOT_AVAILABLE when built without
 * GeographicLib.  Memory: O(1) in the arena; the conversion runs on the stack; no heap.
 */
int vfslam_add_gps(vfslam_t *slam, int64_t node_id, double latitude_deg, double longitude_deg,
                   double std_m);

/**
 * Add a GPS fix already converted to the local east/north frame (metres, any fixed origin): the
 * path for builds without GeographicLib and for robots that project GPS themselves.  A handle
 * takes either geodetic or local fixes, not both.  Errors as vfslam_add_gps (but never
 * NOT_AVAILABLE).  Memory: O(1) in the arena; no heap.
 */
int vfslam_add_gps_local(vfslam_t *slam, int64_t node_id, double east_m, double north_m,
                         double std_m);

/* --- solving ---------------------------------------------------------------------------- */

/**
 * Solve the graph with config.method: the keyframes edges connect to the first one (the gauge).
 * On success each of them is SOLVED; a keyframe no edge connects to it (its only edge refused, or
 * not sent yet) does not stop the solve: it keeps VFSLAM_POSE_NONE, its edges stay UNCHECKED,
 * stats.nodes_unconnected counts it, and it joins the solve an edge connects it at.  On failure
 * (RANK_DEFICIENT, NUMERICAL, OUT_OF_MEMORY, SCRATCH, SOLVE_MEMORY_LIMIT, EMPTY) the previous
 * poses stay readable and vfslam_last_error() names the node or the bytes.  `stats` may be NULL.
 * Errors: INVALID_ARGUMENT (not a handle), EMPTY, RANK_DEFICIENT, NUMERICAL,
 * OUT_OF_MEMORY (the caller's allocator, libc's or CSparse's returned NULL), SCRATCH (the solve
 * scratch exhausted), SOLVE_MEMORY_LIMIT (a factorisation predicted above
 * config.max_solve_bytes).
 * Memory: every array the solvers build comes from the arena's solve scratch.  On the heap: the
 * project's Cholesky factors and the certificate's arrays, from config.alloc (libc's malloc when
 * NULL), and CSparse's symbolic analyses, products (A', A'A, the permuted pattern) and QR
 * factors, from libc's malloc (Debian's CSparse takes no hook).  Before each numeric
 * factorisation the heap live at its peak is predicted from the analysis (factor, the matrices
 * it is formed from, CSparse's workspaces, what the solve holds beside it, glibc's rounding of
 * every block) and checked against config.max_solve_bytes; the largest prediction is
 * vfslam_solve_stats.solve_bytes_predicted, a bound on the measured peak, and the largest factor
 * alone is qr_bytes.  All of it is freed before returning, on success or failure.
 */
int vfslam_solve(vfslam_t *slam, vfslam_solve_stats *stats);

/**
 * The heap bound of the next vfslam_solve(), in bytes, known before it runs: the symbolic analyses
 * (no numeric factorisation) of every factorisation that solve runs on every graph, with
 * config.method, linear_solver and certify as set, each predicted as vfslam_solve_stats.
 * solve_bytes_predicted is: the factor, the matrices it is formed from, CSparse's workspaces, what
 * the solve holds beside it, glibc's rounding of each block (DESIGN.md "Solve memory").  With
 * every edge in use, and with config.outliers REJECT also with the edges §6's cycle test leaves
 * (the set the solve's first round factorises; the test runs in the scratch, no heap): the larger
 * of the two, since a smaller pattern, ordered afresh, can fill more.  Not included: what runs only on
 * some graphs, the full method's second start (the seed's QR, when the polished objective stays
 * above 3x its degrees of freedom + 100) and the certificate's escape (after a refusal); those are
 * predicted and checked against config.max_solve_bytes when they run.  The QR polish's damped
 * pattern is in it even when no step of the solve needs damping.  So the solve's own
 * solve_bytes_predicted equals this when §6 rejects nothing, neither of those ran and no QR
 * polish left its damping unused, and §6's chi2 test after the solve changed no verdict (a
 * second round on another edge set is not predicted here); below it otherwise.  The query only
 * reports: it does not check config.max_solve_bytes.
 * Errors: INVALID_ARGUMENT (NULL, not a handle), EMPTY (as vfslam_solve), OUT_OF_MEMORY (CSparse's
 * analyses), SCRATCH.  Memory: the systems (and §6's test) are built in the arena's solve scratch;
 * the analyses' own heap (CSparse's, libc) is freed before returning; poses and verdicts are
 * untouched.  Time: the symbolic analyses and §6's cycle test, a fraction of a solve.
 */
int vfslam_solve_bytes(vfslam_t *slam, size_t *bytes);

/** The certificate of the last successful solve (vfslam_solve or vfslam_update): what a robot logs
 *  as "map certified globally optimal at keyframe k".  NOT_RUN before a solve or when
 *  config.certify is off.  Errors: INVALID_ARGUMENT (NULL, not a handle).  Memory: none. */
int vfslam_get_certificate(const vfslam_t *slam, vfslam_certificate *certificate);

/** chi2 = sum e' Omega e over the edges at the current poses (g2o convention, angle wrapped):
 *  every edge between keyframes that have a pose (a keyframe without one has edges only to
 *  others without one).  Errors: INVALID_ARGUMENT, NO_SOLUTION (no keyframe).  Memory: none;
 *  O(edges). */
int vfslam_chi2(const vfslam_t *slam, double *chi2);

/**
 * Streaming: 1 when config.policy asks for a solve now (new keyframes or loop closures since the
 * last solve), 0 otherwise (always 0 under VFSLAM_POLICY_ON_DEMAND).
 * Errors: none (0 for an invalid handle).  Memory: none.
 */
int vfslam_solve_due(const vfslam_t *slam);

/**
 * Streaming: solve if vfslam_solve_due(), reusing the previous solution as a warm start when it
 * can (DESIGN.md "Streaming").  *solved (may be NULL) says whether it did.  Errors as vfslam_solve.
 * When the chi2 test rejects a new edge on carried-over verdicts it solves a second time with the
 * whole-graph cycle test: if that second solve fails, the first one's result stays committed and
 * the error is returned with *solved = 0.
 * Memory: as vfslam_solve when it solves; none otherwise.
 */
int vfslam_update(vfslam_t *slam, int *solved, vfslam_solve_stats *stats);

/* --- read-back -------------------------------------------------------------------------- */

/** What a handle holds, and what its arena was sized for (vfslam_get_counts). */
typedef struct vfslam_counts {
    /**@{*/
    uint32_t nodes, edges, gps_fixes;             /**< added so far */
    uint32_t max_nodes, max_edges, max_gps_fixes; /**< the arena's limits */
    /**@}*/
} vfslam_counts;

/** The counts and limits of a handle; unlike the three functions below it tells an invalid
 *  handle from an empty one.  Errors: INVALID_ARGUMENT (NULL, not a handle).  Memory: none. */
int vfslam_get_counts(const vfslam_t *slam, vfslam_counts *counts);

/** Keyframes added.  Errors: none: 0 for an invalid handle too (vfslam_get_counts tells them
 *  apart).  Memory: none. */
uint32_t vfslam_node_count(const vfslam_t *slam);
/** Edges added.  Errors: none (0 for an invalid handle, as vfslam_node_count).  Memory: none. */
uint32_t vfslam_edge_count(const vfslam_t *slam);
/** GPS fixes added.  Errors: none (0 for an invalid handle, as vfslam_node_count).  Memory: none. */
uint32_t vfslam_gps_count(const vfslam_t *slam);

/** The caller's id of the node at dense index `index` (0 .. node_count-1, in order added).
 *  Errors: INVALID_ARGUMENT (NULL, index out of range).  Memory: none. */
int vfslam_node_id(const vfslam_t *slam, uint32_t index, int64_t *id);

/** Dense index of a caller id.  Errors: INVALID_ARGUMENT (NULL), UNKNOWN_NODE.
 *  Memory: none (one hash look-up). */
int vfslam_node_index(const vfslam_t *slam, int64_t id, uint32_t *index);

/** Timestamp given with the keyframe.  Errors: INVALID_ARGUMENT (NULL), UNKNOWN_NODE.
 *  Memory: none. */
int vfslam_node_timestamp(const vfslam_t *slam, int64_t id, double *timestamp);

/**
 * Current pose of a node and where it came from (`source` may be NULL).  Errors: UNKNOWN_NODE,
 * NO_SOLUTION (the node has no pose yet: not solved and not reachable by propagation), and
 * INVALID_ARGUMENT (NULL `pose`).  Memory: none.
 */
int vfslam_get_pose(const vfslam_t *slam, int64_t id, vfslam_pose *pose,
                    vfslam_pose_source *source);

/** Edge number `index` (0 .. edge_count-1, in order added), as it was given.
 *  Errors: INVALID_ARGUMENT (NULL, index out of range).  Memory: none. */
int vfslam_get_edge(const vfslam_t *slam, uint32_t index, vfslam_edge *edge);

/** A GPS fix as it was given (geodetic, or local east/north metres when `is_local`). */
typedef struct vfslam_gps_fix {
    int64_t node_id;         /**< the keyframe it was taken at */
    int is_local;            /**< 1: given by vfslam_add_gps_local (east/north valid only) */
    /**@{*/
    /** WGS84, degrees, as given (NAN for a local fix) */
    double latitude_deg, longitude_deg;
    /**@}*/
    /**@{*/
    double east_m, north_m;  /**< geodetic fixes: about the first one; local fixes: as given */
    /**@}*/
    double std_m;            /**< horizontal standard deviation, metres */
} vfslam_gps_fix;

/** GPS fix number `index` (0 .. gps_count-1).  Errors: INVALID_ARGUMENT (NULL, index out of
 *  range).  Memory: none. */
int vfslam_get_gps(const vfslam_t *slam, uint32_t index, vfslam_gps_fix *fix);

/** §6: the last solve's verdict on edge `index`.  Errors: INVALID_ARGUMENT (NULL, index out of
 *  range).  Memory: none (the reason is formatted into `status`). */
int vfslam_get_edge_status(const vfslam_t *slam, uint32_t index, vfslam_edge_status *status);

/**
 * §5: the similarity from the local map frame (gauge node at the origin) to GPS east/north metres,
 * fitted after the last solve.  Errors: NO_SOLUTION (no solve yet, or one without GPS and no
 * fix since), GPS_DEGENERATE (the last solve found no usable fixes, or the fixes came after it),
 * INVALID_ARGUMENT (NULL).  Memory: none.
 */
int vfslam_get_georef(const vfslam_t *slam, vfslam_georef *georef);

/** A node's pose in east/north metres (heading from east, CCW): about the first geodetic fix, or
 *  in the caller's frame of local fixes.  Errors: INVALID_ARGUMENT, UNKNOWN_NODE, NO_SOLUTION and
 *  GPS_DEGENERATE as vfslam_get_georef.  Memory: none. */
int vfslam_get_pose_enu(const vfslam_t *slam, int64_t id, vfslam_pose *pose);

/** A node's WGS84 latitude/longitude and heading (from east, CCW); `heading_rad` may be NULL.
 *  Errors: those of vfslam_get_pose_enu, and NOT_AVAILABLE (built without GeographicLib, or the
 *  fixes were local east/north).  Memory: none (GeographicLib converts on the stack). */
int vfslam_get_pose_geodetic(const vfslam_t *slam, int64_t id, double *latitude_deg,
                             double *longitude_deg, double *heading_rad);

/* --- errors ----------------------------------------------------------------------------- */

/** A fixed English name for an error code ("unknown node id", ...); never NULL.
 *  Errors: none ("unknown error code" for a value that is not one).  Memory: a static string. */
const char *vfslam_strerror(int code);

/** The detailed message of the last failure on this handle ("" after success); never NULL.  It
 *  starts with vfslam_strerror() of the failure's code, then ": " and what the code does not say
 *  (ids, the field, the value, file and line), with the code's text once: print it alone, not
 *  after vfslam_strerror().
 *  Errors: none ("invalid handle" for a pointer that is not one).  Memory: the text lives in the
 *  handle (256 bytes) and is overwritten by the next vfslam_add_*, vfslam_set_config,
 *  vfslam_solve, vfslam_update or file load, and by a read-back call that refuses its arguments
 *  (an unknown id, a NULL output, an index out of range).  A read-back that succeeds, or answers
 *  "not yet" (NO_SOLUTION, GPS_DEGENERATE, NOT_AVAILABLE), leaves it as it was, so the message
 *  of a failed solve survives reading the poses it kept. */
const char *vfslam_last_error(const vfslam_t *slam);

#ifdef __cplusplus
}
#endif

#endif /* VFSLAM_VFSLAM_H */
