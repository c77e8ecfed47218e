/* _vfslam.Handle: one caller-owned arena (malloc'd here, sized by vfslam_required_bytes) and the
 * vfslam_t laid out in it; a method per call of vfslam.h and io.h.  Solves and file loads run
 * without the GIL; a handle is then marked busy, and any other call on it raises instead of
 * touching the arena from a second thread. */
#include "pyvfslam.h"

#include "vfslam/io.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

typedef struct handle {
    PyObject_HEAD
    void *arena;
    size_t bytes;
    vfslam_t *slam;
    vfslam_limits limits;
    int busy; /* a call runs without the GIL */
} handle;

/* The handle is ready for a call: initialised and not busy on another thread. */
static int ready(handle *h)
{
    if (h->slam == NULL) {
        pv_raise(VFSLAM_ERR_INVALID_ARGUMENT, "handle not initialised");
        return 0;
    }
    if (h->busy) {
        PyErr_SetString(PyExc_RuntimeError,
                        "vfslam: this graph is busy in another thread (a solve or a load); "
                        "use one graph per thread");
        return 0;
    }
    return 1;
}

/* Raise the handle's last failure (code rc, vfslam_last_error's message). */
static PyObject *fail(handle *h, int rc)
{
    return pv_raise(rc, vfslam_last_error(h->slam));
}

/* As fail(), naming the item of a bulk call that failed in the exception's `index`. */
static PyObject *fail_at(handle *h, int rc, Py_ssize_t index)
{
    PyObject *type, *value, *tb, *i;
    fail(h, rc);
    PyErr_Fetch(&type, &value, &tb);
    PyErr_NormalizeException(&type, &value, &tb);
    i = PyLong_FromSsize_t(index);
    if (value != NULL && i != NULL) (void)PyObject_SetAttrString(value, "index", i);
    Py_XDECREF(i);
    PyErr_Restore(type, value, tb);
    return NULL;
}

static void handle_dealloc(handle *h)
{
    if (h->slam) (void)vfslam_deinit(h->slam);
    free(h->arena);
    Py_TYPE(h)->tp_free((PyObject *)h);
}

/* Handle(max_nodes, max_edges, max_gps_fixes, config=None) */
static int handle_init(handle *h, PyObject *args, PyObject *kwargs)
{
    static char *names[] = {"max_nodes", "max_edges", "max_gps_fixes", "config", NULL};
    PyObject *config = NULL;
    vfslam_limits lim = {0, 0, 0, 0, 0};
    vfslam_config cfg;
    unsigned long long v[3];
    PyObject *o[3];
    int rc, k;
    if (h->slam != NULL) {
        pv_raise(VFSLAM_ERR_INVALID_ARGUMENT, "handle already initialised");
        return -1;
    }
    if (!PyArg_ParseTupleAndKeywords(args, kwargs, "OOO|O", names, &o[0], &o[1], &o[2], &config))
        return -1;
    for (k = 0; k < 3; ++k) {
        int overflow = 0;
        long long s = PyLong_Check(o[k]) ? PyLong_AsLongLongAndOverflow(o[k], &overflow) : -1;
        if (!PyLong_Check(o[k]) || overflow || s < 0 || s > (long long)UINT32_MAX) {
            PyErr_Clear();
            pv_raisef(VFSLAM_ERR_BAD_LIMITS, "limit %s must be an int in [0, %lu]", names[k],
                      (unsigned long)UINT32_MAX);
            return -1;
        }
        v[k] = (unsigned long long)s;
    }
    lim.max_nodes = (uint32_t)v[0];
    lim.max_edges = (uint32_t)v[1];
    lim.max_gps_fixes = (uint32_t)v[2];
    vfslam_config_default(&cfg);
    if (config != NULL && config != Py_None) {
        if (!PyDict_Check(config)) {
            pv_raise(VFSLAM_ERR_INVALID_ARGUMENT, "config must be a dict");
            return -1;
        }
        if (pv_apply_fields(PV_CONFIG, &cfg, config) != 0) return -1;
    }
    /* the arena's §6 scratch sized for the constructor's path settings when they are wider than
     * the defaults (out-of-range values are left to vfslam_set_config's refusal below) */
    if (cfg.outlier_max_paths > 12 && cfg.outlier_max_paths <= 1000) lim.max_outlier_paths = cfg.outlier_max_paths;
    if (cfg.outlier_max_path_edges > 64 && cfg.outlier_max_path_edges <= 100000)
        lim.max_outlier_path_edges = cfg.outlier_max_path_edges;
    h->bytes = vfslam_required_bytes(&lim);
    if (h->bytes == 0) {
        pv_raisef(VFSLAM_ERR_BAD_LIMITS,
                  "%s: max_nodes %u, max_edges %u, max_gps_fixes %u (nodes and edges >= 1, "
                  "each <= INT32_MAX / 8)", vfslam_strerror(VFSLAM_ERR_BAD_LIMITS),
                  lim.max_nodes, lim.max_edges, lim.max_gps_fixes);
        return -1;
    }
    h->arena = calloc(1, h->bytes); /* calloc's alignment covers vfslam_init's 8 bytes */
    if (h->arena == NULL) {
        pv_raisef(VFSLAM_ERR_OUT_OF_MEMORY, "%s: an arena of %zu bytes",
                  vfslam_strerror(VFSLAM_ERR_OUT_OF_MEMORY), h->bytes);
        return -1;
    }
    /* defaults first, then the caller's config through vfslam_set_config, whose refusal has a
     * message (vfslam_init's has only a code) */
    rc = vfslam_init(h->arena, h->bytes, &lim, NULL, &h->slam);
    if (rc == VFSLAM_OK) rc = vfslam_set_config(h->slam, &cfg);
    if (rc != VFSLAM_OK) {
        if (h->slam != NULL) fail(h, rc);
        else pv_raise(rc, vfslam_strerror(rc));
        if (h->slam != NULL) (void)vfslam_deinit(h->slam);
        free(h->arena);
        h->arena = NULL;
        h->slam = NULL;
        return -1;
    }
    h->limits = lim;
    return 0;
}

/* --- config ------------------------------------------------------------------------------- */

static PyObject *h_configure(handle *h, PyObject *config)
{
    vfslam_config cfg;
    int rc;
    if (!ready(h)) return NULL;
    if (!PyDict_Check(config)) return pv_raise(VFSLAM_ERR_INVALID_ARGUMENT, "config must be a dict");
    (void)vfslam_get_config(h->slam, &cfg);
    if (pv_apply_fields(PV_CONFIG, &cfg, config) != 0) return NULL;
    rc = vfslam_set_config(h->slam, &cfg);
    if (rc != VFSLAM_OK) return fail(h, rc);
    Py_RETURN_NONE;
}

static PyObject *h_get_config(handle *h, PyObject *unused)
{
    vfslam_config cfg;
    (void)unused;
    if (!ready(h)) return NULL;
    (void)vfslam_get_config(h->slam, &cfg);
    return pv_fields_dict(PV_CONFIG, &cfg);
}

static PyObject *h_limits(handle *h, PyObject *unused)
{
    (void)unused;
    if (!ready(h)) return NULL;
    return Py_BuildValue("IIIn", h->limits.max_nodes, h->limits.max_edges, h->limits.max_gps_fixes,
                         (Py_ssize_t)h->bytes);
}

/* --- ingestion ---------------------------------------------------------------------------- */

static PyObject *h_add_keyframe(handle *h, PyObject *args)
{
    long long id;
    double t = 0.0;
    int rc;
    if (!ready(h) || !PyArg_ParseTuple(args, "L|d", &id, &t)) return NULL;
    rc = vfslam_add_keyframe(h->slam, (int64_t)id, t);
    if (rc != VFSLAM_OK) return fail(h, rc);
    Py_RETURN_NONE;
}

/* add_keyframes(ids int64[n], timestamps float64[n] or None: the index) */
static PyObject *h_add_keyframes(handle *h, PyObject *args)
{
    PyObject *ids_o, *ts_o;
    Py_buffer ids, ts;
    Py_ssize_t n, k;
    int rc = VFSLAM_OK, have_ts;
    if (!ready(h) || !PyArg_ParseTuple(args, "OO", &ids_o, &ts_o)) return NULL;
    if (pv_buffer(ids_o, 'q', -1, 0, &ids, &n, "ids") != 0) return NULL;
    have_ts = ts_o != Py_None;
    if (have_ts && pv_buffer(ts_o, 'd', n, 0, &ts, NULL, "timestamps") != 0) {
        PyBuffer_Release(&ids);
        return NULL;
    }
    for (k = 0; k < n && rc == VFSLAM_OK; ++k)
        rc = vfslam_add_keyframe(h->slam, ((const int64_t *)ids.buf)[k],
                                 have_ts ? ((const double *)ts.buf)[k] : (double)k);
    PyBuffer_Release(&ids);
    if (have_ts) PyBuffer_Release(&ts);
    if (rc != VFSLAM_OK) return fail_at(h, rc, k - 1);
    Py_RETURN_NONE;
}

/* io.h's rule for files without a sensor field: consecutive ids are odometry */
static vfslam_sensor default_sensor(int64_t a, int64_t b)
{
    int consecutive = (a > INT64_MIN && a - 1 == b) || (b > INT64_MIN && b - 1 == a);
    return consecutive ? VFSLAM_SENSOR_ODOMETRY : VFSLAM_SENSOR_LOOP_CLOSURE;
}

/* add_edge(from_id, to_id, dx, dy, dtheta, (I11, I12, I13, I22, I23, I33), sensor or -1) */
static PyObject *h_add_edge(handle *h, PyObject *args)
{
    long long a, b;
    int sensor, rc;
    vfslam_edge e;
    double *I = e.information;
    if (!ready(h) || !PyArg_ParseTuple(args, "LLddd(dddddd)i", &a, &b, &e.dx, &e.dy, &e.dtheta,
                                       &I[0], &I[1], &I[2], &I[3], &I[4], &I[5], &sensor))
        return NULL;
    e.from_id = (int64_t)a;
    e.to_id = (int64_t)b;
    e.sensor = sensor < 0 ? default_sensor(e.from_id, e.to_id) : (vfslam_sensor)sensor;
    rc = vfslam_add_edge(h->slam, &e);
    if (rc != VFSLAM_OK) return fail(h, rc);
    Py_RETURN_NONE;
}

/* add_edges(ids int64[m,2], measurements float64[m,3], information float64[m,6],
 *           sensors int32[m] or None) */
static PyObject *h_add_edges(handle *h, PyObject *args)
{
    PyObject *o[4];
    Py_buffer ij, z, info, sen;
    Py_ssize_t m2, m, k;
    int rc = VFSLAM_OK, have_sen, held = 0;
    if (!ready(h) || !PyArg_ParseTuple(args, "OOOO", &o[0], &o[1], &o[2], &o[3])) return NULL;
    have_sen = o[3] != Py_None;
    if (pv_buffer(o[0], 'q', -1, 0, &ij, &m2, "edges") != 0) return NULL;
    held = 1;
    m = m2 / 2;
    if (m2 % 2 != 0) {
        pv_raise(VFSLAM_ERR_INVALID_ARGUMENT, "edges: an odd number of ids");
        goto out;
    }
    if (pv_buffer(o[1], 'd', 3 * m, 0, &z, NULL, "measurements") != 0) goto out;
    held = 2;
    if (pv_buffer(o[2], 'd', 6 * m, 0, &info, NULL, "information") != 0) goto out;
    held = 3;
    if (have_sen) {
        if (pv_buffer(o[3], 'i', m, 0, &sen, NULL, "sensors") != 0) goto out;
        held = 4;
    }
    for (k = 0; k < m; ++k) {
        const int64_t *p = (const int64_t *)ij.buf + 2 * k;
        vfslam_edge e;
        const double *zk = (const double *)z.buf + 3 * k;
        e.from_id = p[0];
        e.to_id = p[1];
        e.dx = zk[0];
        e.dy = zk[1];
        e.dtheta = zk[2];
        memcpy(e.information, (const double *)info.buf + 6 * k, sizeof e.information);
        e.sensor = have_sen ? (vfslam_sensor)((const int32_t *)sen.buf)[k]
                            : default_sensor(e.from_id, e.to_id);
        rc = vfslam_add_edge(h->slam, &e);
        if (rc != VFSLAM_OK) break;
    }
    if (rc != VFSLAM_OK) fail_at(h, rc, k);
out:
    if (held >= 1) PyBuffer_Release(&ij);
    if (held >= 2) PyBuffer_Release(&z);
    if (held >= 3) PyBuffer_Release(&info);
    if (held >= 4) PyBuffer_Release(&sen);
    if (PyErr_Occurred()) return NULL;
    Py_RETURN_NONE;
}

static int add_fix(handle *h, int local, int64_t id, double a, double b, double std)
{
    return local ? vfslam_add_gps_local(h->slam, id, a, b, std)
                 : vfslam_add_gps(h->slam, id, a, b, std);
}

/* add_gps(node_id, lat_or_east, lon_or_north, std_m, local) */
static PyObject *h_add_gps(handle *h, PyObject *args)
{
    long long id;
    double a, b, s;
    int local, rc;
    if (!ready(h) || !PyArg_ParseTuple(args, "Ldddp", &id, &a, &b, &s, &local)) return NULL;
    rc = add_fix(h, local, (int64_t)id, a, b, s);
    if (rc != VFSLAM_OK) return fail(h, rc);
    Py_RETURN_NONE;
}

/* add_gps_fixes(ids int64[k], positions float64[k,2], std_m float64[k], local) */
static PyObject *h_add_gps_fixes(handle *h, PyObject *args)
{
    PyObject *o[3];
    Py_buffer ids, pos, sd;
    Py_ssize_t n, k;
    int local, rc = VFSLAM_OK;
    if (!ready(h) || !PyArg_ParseTuple(args, "OOOp", &o[0], &o[1], &o[2], &local)) return NULL;
    if (pv_buffer(o[0], 'q', -1, 0, &ids, &n, "gps ids") != 0) return NULL;
    if (pv_buffer(o[1], 'd', 2 * n, 0, &pos, NULL, "gps positions") != 0) {
        PyBuffer_Release(&ids);
        return NULL;
    }
    if (pv_buffer(o[2], 'd', n, 0, &sd, NULL, "gps std_m") != 0) {
        PyBuffer_Release(&ids);
        PyBuffer_Release(&pos);
        return NULL;
    }
    for (k = 0; k < n && rc == VFSLAM_OK; ++k) {
        const double *p = (const double *)pos.buf + 2 * k;
        rc = add_fix(h, local, ((const int64_t *)ids.buf)[k], p[0], p[1], ((const double *)sd.buf)[k]);
    }
    PyBuffer_Release(&ids);
    PyBuffer_Release(&pos);
    PyBuffer_Release(&sd);
    if (rc != VFSLAM_OK) return fail_at(h, rc, k - 1);
    Py_RETURN_NONE;
}

/* load_file(path) -> report dict; the load runs without the GIL */
static PyObject *h_load_file(handle *h, PyObject *args)
{
    PyObject *path_o;
    vfslam_file_report rep;
    const char *path;
    int rc;
    if (!ready(h) || !PyArg_ParseTuple(args, "O&", PyUnicode_FSConverter, &path_o)) return NULL;
    path = PyBytes_AS_STRING(path_o);
    h->busy = 1;
    Py_BEGIN_ALLOW_THREADS
    rc = vfslam_file_load(h->slam, path, &rep);
    Py_END_ALLOW_THREADS
    h->busy = 0;
    Py_DECREF(path_o);
    if (rc != VFSLAM_OK) return fail(h, rc);
    return Py_BuildValue("{sIsIsIsIsI}", "nodes", rep.nodes, "vertices", rep.vertices, "edges",
                         rep.edges, "gps_fixes", rep.gps_fixes, "skipped_lines", rep.skipped_lines);
}

/* --- solving ------------------------------------------------------------------------------ */

static PyObject *h_solve(handle *h, PyObject *unused)
{
    vfslam_solve_stats st;
    int rc;
    (void)unused;
    if (!ready(h)) return NULL;
    h->busy = 1;
    Py_BEGIN_ALLOW_THREADS
    rc = vfslam_solve(h->slam, &st);
    Py_END_ALLOW_THREADS
    h->busy = 0;
    if (rc != VFSLAM_OK) return fail(h, rc);
    return pv_stats_dict(&st);
}

/* update() -> stats dict when it solved, None when the policy did not ask for a solve */
static PyObject *h_update(handle *h, PyObject *unused)
{
    vfslam_solve_stats st;
    int rc, solved = 0;
    (void)unused;
    if (!ready(h)) return NULL;
    h->busy = 1;
    Py_BEGIN_ALLOW_THREADS
    rc = vfslam_update(h->slam, &solved, &st);
    Py_END_ALLOW_THREADS
    h->busy = 0;
    if (rc != VFSLAM_OK) return fail(h, rc);
    if (!solved) Py_RETURN_NONE;
    return pv_stats_dict(&st);
}

static PyObject *h_solve_due(handle *h, PyObject *unused)
{
    (void)unused;
    if (!ready(h)) return NULL;
    return PyBool_FromLong(vfslam_solve_due(h->slam));
}

static PyObject *h_chi2(handle *h, PyObject *unused)
{
    double c;
    int rc;
    (void)unused;
    if (!ready(h)) return NULL;
    rc = vfslam_chi2(h->slam, &c);
    if (rc != VFSLAM_OK) return pv_raise(rc, "chi2: a node has no pose yet");
    return PyFloat_FromDouble(c);
}

static PyObject *h_certificate(handle *h, PyObject *unused)
{
    vfslam_certificate c;
    int rc;
    (void)unused;
    if (!ready(h)) return NULL;
    rc = vfslam_get_certificate(h->slam, &c);
    if (rc != VFSLAM_OK) return pv_raise(rc, vfslam_strerror(rc));
    return pv_certificate_dict(&c);
}

static PyObject *h_georef(handle *h, PyObject *unused)
{
    vfslam_georef g;
    int rc;
    (void)unused;
    if (!ready(h)) return NULL;
    rc = vfslam_get_georef(h->slam, &g);
    if (rc != VFSLAM_OK) return pv_raise(rc, vfslam_strerror(rc));
    return Py_BuildValue("{sdsdsdsdsdsd}", "scale", g.scale, "rotation", g.rotation, "east", g.east,
                         "north", g.north, "origin_lat_deg", g.origin_lat_deg, "origin_lon_deg",
                         g.origin_lon_deg);
}

/* --- read-back ---------------------------------------------------------------------------- */

static PyObject *h_counts(handle *h, PyObject *unused)
{
    (void)unused;
    if (!ready(h)) return NULL;
    return Py_BuildValue("III", vfslam_node_count(h->slam), vfslam_edge_count(h->slam),
                         vfslam_gps_count(h->slam));
}

/* read_nodes(ids int64[n] out, timestamps float64[n] out) */
static PyObject *h_read_nodes(handle *h, PyObject *args)
{
    PyObject *o[2];
    Py_buffer ids, ts;
    uint32_t n, k;
    if (!ready(h) || !PyArg_ParseTuple(args, "OO", &o[0], &o[1])) return NULL;
    n = vfslam_node_count(h->slam);
    if (pv_buffer(o[0], 'q', n, 1, &ids, NULL, "ids out") != 0) return NULL;
    if (pv_buffer(o[1], 'd', n, 1, &ts, NULL, "timestamps out") != 0) {
        PyBuffer_Release(&ids);
        return NULL;
    }
    for (k = 0; k < n; ++k) {
        int64_t *id = (int64_t *)ids.buf + k;
        (void)vfslam_node_id(h->slam, k, id);
        (void)vfslam_node_timestamp(h->slam, *id, (double *)ts.buf + k);
    }
    PyBuffer_Release(&ids);
    PyBuffer_Release(&ts);
    Py_RETURN_NONE;
}

/* read_poses(poses float64[n,3] out, sources int8[n] out or None, enu): the map frame (enu 0) or
 * GPS east/north (enu 1); NaN rows and source NONE for nodes without a pose */
static PyObject *h_read_poses(handle *h, PyObject *args)
{
    PyObject *o[2];
    Py_buffer P, S;
    uint32_t n, k;
    int enu, have_s, rc = VFSLAM_OK;
    if (!ready(h) || !PyArg_ParseTuple(args, "OOp", &o[0], &o[1], &enu)) return NULL;
    n = vfslam_node_count(h->slam);
    have_s = o[1] != Py_None;
    if (pv_buffer(o[0], 'd', 3 * (Py_ssize_t)n, 1, &P, NULL, "poses out") != 0) return NULL;
    if (have_s && pv_buffer(o[1], 'b', n, 1, &S, NULL, "sources out") != 0) {
        PyBuffer_Release(&P);
        return NULL;
    }
    for (k = 0; k < n; ++k) {
        int64_t id;
        vfslam_pose p;
        vfslam_pose_source src = VFSLAM_POSE_NONE;
        double *row = (double *)P.buf + 3 * (size_t)k;
        (void)vfslam_node_id(h->slam, k, &id);
        rc = enu ? vfslam_get_pose_enu(h->slam, id, &p) : vfslam_get_pose(h->slam, id, &p, &src);
        if (rc == VFSLAM_OK) {
            row[0] = p.x;
            row[1] = p.y;
            row[2] = p.theta;
        } else if (rc == VFSLAM_ERR_NO_SOLUTION && !enu) {
            row[0] = row[1] = row[2] = NAN;
            rc = VFSLAM_OK;
        } else {
            break;
        }
        if (have_s) ((int8_t *)S.buf)[k] = (int8_t)src;
    }
    PyBuffer_Release(&P);
    if (have_s) PyBuffer_Release(&S);
    if (rc != VFSLAM_OK) return pv_raise(rc, enu ? "poses_enu: no georeference (a solve with "
                                                  "GPS fixes) to map the poses into east/north"
                                                : vfslam_strerror(rc));
    Py_RETURN_NONE;
}

/* pose(id) -> (x, y, theta, source) */
static PyObject *h_pose(handle *h, PyObject *args)
{
    long long id;
    vfslam_pose p;
    vfslam_pose_source src;
    int rc;
    if (!ready(h) || !PyArg_ParseTuple(args, "L", &id)) return NULL;
    rc = vfslam_get_pose(h->slam, (int64_t)id, &p, &src);
    if (rc != VFSLAM_OK) return pv_raisef(rc, "%s: node %lld", vfslam_strerror(rc), id);
    return Py_BuildValue("dddi", p.x, p.y, p.theta, (int)src);
}

/* pose_geodetic(id) -> (latitude_deg, longitude_deg, heading_rad) */
static PyObject *h_pose_geodetic(handle *h, PyObject *args)
{
    long long id;
    double lat, lon, head;
    int rc;
    if (!ready(h) || !PyArg_ParseTuple(args, "L", &id)) return NULL;
    rc = vfslam_get_pose_geodetic(h->slam, (int64_t)id, &lat, &lon, &head);
    if (rc != VFSLAM_OK) return pv_raisef(rc, "%s: node %lld", vfslam_strerror(rc), id);
    return Py_BuildValue("ddd", lat, lon, head);
}

/* The n writable output buffers o[j], per[j] * count items of types[j] each (what[j] names them
 * in the error); 0, or -1 with every buffer taken so far released and InvalidArgument set. */
static int out_buffers(PyObject *const *o, int n, const char *types, const Py_ssize_t *per,
                       const char *const *what, Py_ssize_t count, Py_buffer *b)
{
    int j;
    for (j = 0; j < n; ++j)
        if (pv_buffer(o[j], types[j], (per ? per[j] : 1) * count, 1, &b[j], NULL, what[j]) != 0) {
            while (j-- > 0) PyBuffer_Release(&b[j]);
            return -1;
        }
    return 0;
}

static void release_all(Py_buffer *b, int n)
{
    int j;
    for (j = 0; j < n; ++j) PyBuffer_Release(&b[j]);
}

/* read_edges(ids int64[m,2], measurements float64[m,3], information float64[m,6], sensors int32[m]) */
static PyObject *h_read_edges(handle *h, PyObject *args)
{
    PyObject *o[4];
    Py_buffer b[4];
    static const char types[4] = {'q', 'd', 'd', 'i'};
    static const Py_ssize_t per[4] = {2, 3, 6, 1};
    static const char *const what[4] = {"edges out", "measurements out", "information out",
                                        "sensors out"};
    uint32_t m, k;
    if (!ready(h) || !PyArg_ParseTuple(args, "OOOO", &o[0], &o[1], &o[2], &o[3])) return NULL;
    m = vfslam_edge_count(h->slam);
    if (out_buffers(o, 4, types, per, what, m, b) != 0) return NULL;
    for (k = 0; k < m; ++k) {
        vfslam_edge e;
        double *z = (double *)b[1].buf + 3 * (size_t)k;
        (void)vfslam_get_edge(h->slam, k, &e);
        ((int64_t *)b[0].buf)[2 * (size_t)k] = e.from_id;
        ((int64_t *)b[0].buf)[2 * (size_t)k + 1] = e.to_id;
        z[0] = e.dx;
        z[1] = e.dy;
        z[2] = e.dtheta;
        memcpy((double *)b[2].buf + 6 * (size_t)k, e.information, sizeof e.information);
        ((int32_t *)b[3].buf)[k] = (int32_t)e.sensor;
    }
    release_all(b, 4);
    Py_RETURN_NONE;
}

/* read_edge_status(verdicts int8[m], chi2 float64[m], paths uint32[m], disagreeing uint32[m])
 * -> list of the reasons */
static PyObject *h_read_edge_status(handle *h, PyObject *args)
{
    PyObject *o[4], *reasons = NULL;
    Py_buffer b[4];
    static const char types[4] = {'b', 'd', 'I', 'I'};
    static const char *const what[4] = {"verdicts out", "chi2 out", "paths out",
                                        "disagreeing out"};
    uint32_t m, k;
    if (!ready(h) || !PyArg_ParseTuple(args, "OOOO", &o[0], &o[1], &o[2], &o[3])) return NULL;
    m = vfslam_edge_count(h->slam);
    if (out_buffers(o, 4, types, NULL, what, m, b) != 0) return NULL;
    reasons = PyList_New(m);
    for (k = 0; reasons != NULL && k < m; ++k) {
        vfslam_edge_status s;
        PyObject *r;
        (void)vfslam_get_edge_status(h->slam, k, &s);
        ((int8_t *)b[0].buf)[k] = (int8_t)s.verdict;
        ((double *)b[1].buf)[k] = s.chi2;
        ((uint32_t *)b[2].buf)[k] = s.paths;
        ((uint32_t *)b[3].buf)[k] = s.paths_disagreeing;
        s.reason[sizeof s.reason - 1] = '\0';
        r = PyUnicode_DecodeUTF8(s.reason, (Py_ssize_t)strlen(s.reason), "replace");
        if (r == NULL) Py_CLEAR(reasons);
        else PyList_SET_ITEM(reasons, k, r);
    }
    release_all(b, 4);
    return reasons;
}

/* read_gps(ids int64[k], is_local int8[k], latlon float64[k,2], east_north float64[k,2],
 *          std_m float64[k]) */
static PyObject *h_read_gps(handle *h, PyObject *args)
{
    PyObject *o[5];
    Py_buffer b[5];
    static const char types[5] = {'q', 'b', 'd', 'd', 'd'};
    static const Py_ssize_t per[5] = {1, 1, 2, 2, 1};
    static const char *const what[5] = {"gps ids out", "is_local out", "latlon out",
                                        "east_north out", "std_m out"};
    uint32_t n, k;
    if (!ready(h) || !PyArg_ParseTuple(args, "OOOOO", &o[0], &o[1], &o[2], &o[3], &o[4])) return NULL;
    n = vfslam_gps_count(h->slam);
    if (out_buffers(o, 5, types, per, what, n, b) != 0) return NULL;
    for (k = 0; k < n; ++k) {
        vfslam_gps_fix g;
        (void)vfslam_get_gps(h->slam, k, &g);
        ((int64_t *)b[0].buf)[k] = g.node_id;
        ((int8_t *)b[1].buf)[k] = (int8_t)g.is_local;
        ((double *)b[2].buf)[2 * (size_t)k] = g.latitude_deg;
        ((double *)b[2].buf)[2 * (size_t)k + 1] = g.longitude_deg;
        ((double *)b[3].buf)[2 * (size_t)k] = g.east_m;
        ((double *)b[3].buf)[2 * (size_t)k + 1] = g.north_m;
        ((double *)b[4].buf)[k] = g.std_m;
    }
    release_all(b, 5);
    Py_RETURN_NONE;
}

/* write(path, what): 0 poses g2o, 1 graph g2o, 2 poses TUM */
static PyObject *h_write(handle *h, PyObject *args)
{
    PyObject *path_o;
    int what, rc;
    const char *path;
    if (!ready(h) || !PyArg_ParseTuple(args, "O&i", PyUnicode_FSConverter, &path_o, &what)) return NULL;
    path = PyBytes_AS_STRING(path_o);
    rc = what == 0 ? vfslam_write_poses_g2o(h->slam, path)
       : what == 1 ? vfslam_write_graph_g2o(h->slam, path)
                   : vfslam_write_poses_tum(h->slam, path);
    if (rc != VFSLAM_OK) pv_raisef(rc, "%s: %s", vfslam_strerror(rc), path);
    Py_DECREF(path_o);
    if (rc != VFSLAM_OK) return NULL;
    Py_RETURN_NONE;
}

static PyObject *h_last_error(handle *h, PyObject *unused)
{
    (void)unused;
    if (!ready(h)) return NULL;
    return PyUnicode_FromString(vfslam_last_error(h->slam));
}

#define M(name, flags) {#name, (PyCFunction)(void (*)(void))h_##name, flags, NULL}
static PyMethodDef k_methods[] = {
    M(configure, METH_O), M(get_config, METH_NOARGS), M(limits, METH_NOARGS),
    M(add_keyframe, METH_VARARGS), M(add_keyframes, METH_VARARGS), M(add_edge, METH_VARARGS),
    M(add_edges, METH_VARARGS), M(add_gps, METH_VARARGS), M(add_gps_fixes, METH_VARARGS),
    M(load_file, METH_VARARGS), M(solve, METH_NOARGS), M(update, METH_NOARGS),
    M(solve_due, METH_NOARGS), M(chi2, METH_NOARGS), M(certificate, METH_NOARGS),
    M(georef, METH_NOARGS), M(counts, METH_NOARGS), M(read_nodes, METH_VARARGS),
    M(read_poses, METH_VARARGS), M(pose, METH_VARARGS), M(pose_geodetic, METH_VARARGS),
    M(read_edges, METH_VARARGS), M(read_edge_status, METH_VARARGS), M(read_gps, METH_VARARGS),
    M(write, METH_VARARGS), M(last_error, METH_NOARGS),
    {NULL, NULL, 0, NULL}};

PyTypeObject pv_handle_type = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "vfslam._vfslam.Handle",
    .tp_basicsize = sizeof(handle),
    .tp_dealloc = (destructor)handle_dealloc,
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_doc = "Handle(max_nodes, max_edges, max_gps_fixes, config=None): one arena and its "
              "vfslam_t (use vfslam.Graph).",
    .tp_methods = k_methods,
    .tp_init = (initproc)handle_init,
    .tp_new = PyType_GenericNew,
};
