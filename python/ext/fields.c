/* vfslam_config and vfslam_sim_config <-> keyword arguments and dicts, by one table per struct;
 * vfslam_solve_stats and vfslam_certificate -> dicts. */
#include "pyvfslam.h"

#include <math.h>
#include <stddef.h>
#include <string.h>

/* The enum fields are stored as int: every vfslam enum has int's size on the ABIs CPython runs on. */
typedef char pv_enum_is_int[(sizeof(vfslam_method) == sizeof(int) &&
                             sizeof(vfslam_certify_mode) == sizeof(int)) ? 1 : -1];

typedef enum kind { K_ENUM, K_DOUBLE, K_INT, K_U32, K_U64, K_I64 } kind;

typedef struct field {
    const char *name;
    kind type;
    size_t offset;
    const char *const *names; /* K_ENUM: names by value */
    int count;
} field;

static const char *const k_method[] = {"seed", "decoupled", "full"};
static const char *const k_weighting[] = {"scalar", "covariance"};
static const char *const k_linear[] = {"qr", "cholesky"};
static const char *const k_outliers[] = {"keep", "reject"};
static const char *const k_policy[] = {"on_demand", "every_n_keyframes", "loop_closure",
                                       "time_budget"};
static const char *const k_certify[] = {"off", "check", "restart"};
static const char *const k_verdict[] = {"not_run", "certified", "refused", "undecided"};

#define ENUM(s, f, names) {#f, K_ENUM, offsetof(s, f), names, (int)(sizeof names / sizeof *names)}
#define NUM(s, f, t) {#f, t, offsetof(s, f), NULL, 0}

static const field k_config[] = {
    ENUM(vfslam_config, method, k_method),
    ENUM(vfslam_config, weighting, k_weighting),
    ENUM(vfslam_config, linear_solver, k_linear),
    NUM(vfslam_config, eps_thres, K_DOUBLE),
    NUM(vfslam_config, gn_max_iterations, K_INT),
    NUM(vfslam_config, gn_relative_tolerance, K_DOUBLE),
    ENUM(vfslam_config, outliers, k_outliers),
    NUM(vfslam_config, outlier_sigma2_low, K_DOUBLE),
    NUM(vfslam_config, outlier_sigma2_high, K_DOUBLE),
    NUM(vfslam_config, outlier_iqr_k, K_DOUBLE),
    NUM(vfslam_config, outlier_chi2_reject, K_DOUBLE),
    NUM(vfslam_config, outlier_max_paths, K_U32),
    NUM(vfslam_config, outlier_max_path_edges, K_U32),
    NUM(vfslam_config, gps_eps_m, K_DOUBLE),
    NUM(vfslam_config, gps_ratio_max, K_DOUBLE),
    NUM(vfslam_config, gps_cross_draws, K_U32),
    NUM(vfslam_config, gps_cross_triangles, K_U32),
    NUM(vfslam_config, gps_seed, K_U64),
    ENUM(vfslam_config, policy, k_policy),
    NUM(vfslam_config, policy_every_n, K_U32),
    NUM(vfslam_config, policy_budget_ms, K_DOUBLE),
    ENUM(vfslam_config, certify, k_certify),
    NUM(vfslam_config, certify_eta, K_DOUBLE),
    NUM(vfslam_config, certify_escapes, K_U32),
};

static const field k_sim[] = {
    NUM(vfslam_sim_config, seed, K_U64),
    NUM(vfslam_sim_config, keyframes, K_U32),
    NUM(vfslam_sim_config, grid_blocks, K_U32),
    NUM(vfslam_sim_config, block_m, K_DOUBLE),
    NUM(vfslam_sim_config, step_m, K_DOUBLE),
    NUM(vfslam_sim_config, sigma_xy_m, K_DOUBLE),
    NUM(vfslam_sim_config, sigma_theta_rad, K_DOUBLE),
    NUM(vfslam_sim_config, loop_radius_m, K_DOUBLE),
    NUM(vfslam_sim_config, loop_min_gap, K_U32),
    NUM(vfslam_sim_config, loop_probability, K_DOUBLE),
    NUM(vfslam_sim_config, loop_sigma_xy_m, K_DOUBLE),
    NUM(vfslam_sim_config, loop_sigma_theta_rad, K_DOUBLE),
    NUM(vfslam_sim_config, gps_every, K_U32),
    NUM(vfslam_sim_config, gps_sigma_m, K_DOUBLE),
    NUM(vfslam_sim_config, origin_lat_deg, K_DOUBLE),
    NUM(vfslam_sim_config, origin_lon_deg, K_DOUBLE),
    NUM(vfslam_sim_config, false_loop_fraction, K_DOUBLE),
    NUM(vfslam_sim_config, noise_free, K_INT),
    NUM(vfslam_sim_config, first_id, K_I64),
    NUM(vfslam_sim_config, id_stride, K_I64),
};

static const field *table(pv_struct which, size_t *n)
{
    if (which == PV_CONFIG) {
        *n = sizeof k_config / sizeof *k_config;
        return k_config;
    }
    *n = sizeof k_sim / sizeof *k_sim;
    return k_sim;
}

const char *pv_enum_name(const char *name, int value)
{
    size_t n, k;
    const field *f = table(PV_CONFIG, &n);
    for (k = 0; k < n; ++k)
        if (f[k].type == K_ENUM && strcmp(f[k].name, name) == 0)
            return value >= 0 && value < f[k].count ? f[k].names[value] : NULL;
    return NULL;
}

/* An integer keyword in [lo, hi]; -1 with InvalidArgument set otherwise. */
static int int_in(PyObject *v, const char *name, long long lo, unsigned long long hi,
                  unsigned long long *out)
{
    int overflow = 0;
    long long s;
    if (!PyLong_Check(v) || PyBool_Check(v)) {
        pv_raisef(VFSLAM_ERR_INVALID_ARGUMENT, "%s: an int is needed, not %s", name,
                  Py_TYPE(v)->tp_name);
        return -1;
    }
    s = PyLong_AsLongLongAndOverflow(v, &overflow);
    if (overflow > 0 && hi > (unsigned long long)INT64_MAX) {
        unsigned long long u = PyLong_AsUnsignedLongLong(v);
        if (!PyErr_Occurred()) {
            *out = u;
            return 0;
        }
        PyErr_Clear();
    }
    if (overflow != 0 || (s == -1 && PyErr_Occurred()) || s < lo ||
        (s >= 0 && (unsigned long long)s > hi)) {
        PyErr_Clear();
        pv_raisef(VFSLAM_ERR_INVALID_ARGUMENT, "%s: out of range [%lld, %llu]", name, lo, hi);
        return -1;
    }
    *out = (unsigned long long)s;
    return 0;
}

/* Store u (in range for the kind: int_in checked it) as the field's integer type. */
static void store_int(unsigned char *p, kind type, unsigned long long u)
{
    int i = (int)(long long)u;
    uint32_t w = (uint32_t)u;
    int64_t s = (int64_t)u;
    if (type == K_INT) memcpy(p, &i, sizeof i);
    else if (type == K_U32) memcpy(p, &w, sizeof w);
    else if (type == K_I64) memcpy(p, &s, sizeof s);
    else memcpy(p, &u, sizeof(uint64_t));
}

static int set_field(const field *f, unsigned char *base, PyObject *v)
{
    unsigned long long u = 0;
    unsigned char *p = base + f->offset;
    switch (f->type) {
    case K_ENUM: {
        int value = -1, k;
        if (PyUnicode_Check(v)) {
            const char *s = PyUnicode_AsUTF8(v);
            if (s == NULL) return -1;
            for (k = 0; k < f->count; ++k)
                if (strcmp(s, f->names[k]) == 0) value = k;
            if (value < 0) {
                char list[160] = "";
                for (k = 0; k < f->count; ++k) {
                    strncat(list, k ? ", " : "", sizeof list - strlen(list) - 1);
                    strncat(list, f->names[k], sizeof list - strlen(list) - 1);
                }
                pv_raisef(VFSLAM_ERR_INVALID_ARGUMENT, "%s: '%s' is not one of %s", f->name,
                          s, list);
                return -1;
            }
        } else {
            /* an int is passed through: vfslam_set_config judges its range */
            if (int_in(v, f->name, INT32_MIN, INT32_MAX, &u) != 0) return -1;
            value = (int)(long long)u;
        }
        memcpy(p, &value, sizeof value);
        return 0;
    }
    case K_DOUBLE: {
        double d;
        if (!(PyFloat_Check(v) || PyLong_Check(v)) || PyBool_Check(v)) {
            pv_raisef(VFSLAM_ERR_INVALID_ARGUMENT, "%s: a number is needed, not %s",
                      f->name, Py_TYPE(v)->tp_name);
            return -1;
        }
        d = PyFloat_AsDouble(v);
        if (d == -1.0 && PyErr_Occurred()) {
            PyErr_Clear();
            pv_raisef(VFSLAM_ERR_INVALID_ARGUMENT, "%s: not representable as a double",
                      f->name);
            return -1;
        }
        memcpy(p, &d, sizeof d);
        return 0;
    }
    default: { /* the integer kinds */
        long long lo = f->type == K_I64 ? INT64_MIN : f->type == K_INT ? INT32_MIN : 0;
        unsigned long long hi = f->type == K_INT ? INT32_MAX : f->type == K_U32 ? UINT32_MAX
                              : f->type == K_I64 ? (unsigned long long)INT64_MAX : UINT64_MAX;
        if (int_in(v, f->name, lo, hi, &u) != 0) return -1;
        store_int(p, f->type, u);
        return 0;
    }
    }
    return -1;
}

int pv_apply_fields(pv_struct which, void *target, PyObject *kwargs)
{
    size_t n, k;
    const field *f = table(which, &n);
    PyObject *key, *value;
    Py_ssize_t pos = 0;
    if (kwargs == NULL) return 0;
    while (PyDict_Next(kwargs, &pos, &key, &value)) {
        const char *name = PyUnicode_Check(key) ? PyUnicode_AsUTF8(key) : NULL;
        if (name == NULL) {
            PyErr_Clear();
            pv_raise(VFSLAM_ERR_INVALID_ARGUMENT, "keyword names must be strings");
            return -1;
        }
        for (k = 0; k < n && strcmp(f[k].name, name) != 0; ++k) {
        }
        if (k == n) {
            pv_raisef(VFSLAM_ERR_INVALID_ARGUMENT, "unknown %s keyword '%s'",
                      which == PV_CONFIG ? "config" : "simulator", name);
            return -1;
        }
        if (set_field(&f[k], target, value) != 0) return -1;
    }
    return 0;
}

static PyObject *field_value(const field *f, const unsigned char *base)
{
    const unsigned char *p = base + f->offset;
    int i;
    double d;
    uint32_t w;
    uint64_t u;
    int64_t s;
    switch (f->type) {
    case K_ENUM:
        memcpy(&i, p, sizeof i);
        if (i >= 0 && i < f->count) return PyUnicode_FromString(f->names[i]);
        return PyLong_FromLong(i);
    case K_DOUBLE: memcpy(&d, p, sizeof d); return PyFloat_FromDouble(d);
    case K_INT: memcpy(&i, p, sizeof i); return PyLong_FromLong(i);
    case K_U32: memcpy(&w, p, sizeof w); return PyLong_FromUnsignedLong(w);
    case K_U64: memcpy(&u, p, sizeof u); return PyLong_FromUnsignedLongLong(u);
    case K_I64: memcpy(&s, p, sizeof s); return PyLong_FromLongLong(s);
    }
    return NULL;
}

/* d[key] = value, stealing value; -1 on failure (value NULL included). */
static int put(PyObject *d, const char *key, PyObject *value)
{
    int rc;
    if (value == NULL) return -1;
    rc = PyDict_SetItemString(d, key, value);
    Py_DECREF(value);
    return rc;
}

PyObject *pv_fields_dict(pv_struct which, const void *source)
{
    size_t n, k;
    const field *f = table(which, &n);
    PyObject *d = PyDict_New();
    if (d == NULL) return NULL;
    for (k = 0; k < n; ++k)
        if (put(d, f[k].name, field_value(&f[k], source)) != 0) {
            Py_DECREF(d);
            return NULL;
        }
    return d;
}

PyObject *pv_field_names(pv_struct which)
{
    size_t n, k;
    const field *f = table(which, &n);
    PyObject *t = PyTuple_New((Py_ssize_t)n);
    if (t == NULL) return NULL;
    for (k = 0; k < n; ++k) {
        PyObject *s = PyUnicode_FromString(f[k].name);
        if (s == NULL) {
            Py_DECREF(t);
            return NULL;
        }
        PyTuple_SET_ITEM(t, (Py_ssize_t)k, s);
    }
    return t;
}

#define PUT_D(d, s, f) put(d, #f, PyFloat_FromDouble((s)->f))
#define PUT_I(d, s, f) put(d, #f, PyLong_FromLong((long)(s)->f))
#define PUT_U(d, s, f) put(d, #f, PyLong_FromSize_t((size_t)(s)->f))

PyObject *pv_certificate_dict(const vfslam_certificate *c)
{
    PyObject *d = PyDict_New();
    int v = (int)c->verdict;
    if (d == NULL) return NULL;
    if (put(d, "verdict", v >= 0 && v < 4 ? PyUnicode_FromString(k_verdict[v]) : PyLong_FromLong(v)) ||
        PUT_D(d, c, objective) || PUT_D(d, c, lower_bound) || PUT_D(d, c, relative_gap) ||
        PUT_D(d, c, lambda_min) || PUT_D(d, c, eta) || PUT_D(d, c, eta_relative) ||
        PUT_D(d, c, rounding) || PUT_D(d, c, gradient_norm) || PUT_I(d, c, refine_iterations) ||
        PUT_I(d, c, escapes) || PUT_I(d, c, escaped) || PUT_D(d, c, objective_first) ||
        PUT_D(d, c, ms_refine) || PUT_D(d, c, ms_check) || PUT_D(d, c, ms_escape) ||
        PUT_D(d, c, chi2_restart)) {
        Py_DECREF(d);
        return NULL;
    }
    return d;
}

PyObject *pv_stats_dict(const vfslam_solve_stats *s)
{
    PyObject *d = PyDict_New();
    const char *method = pv_enum_name("method", (int)s->method);
    if (d == NULL) return NULL;
    if (put(d, "method", method ? PyUnicode_FromString(method) : PyLong_FromLong((long)s->method)) ||
        PUT_U(d, s, nodes) || PUT_U(d, s, edges) || PUT_U(d, s, gps_fixes) ||
        PUT_D(d, s, chi2_linear) || PUT_D(d, s, chi2_final) || PUT_D(d, s, scale) ||
        PUT_I(d, s, iterations) || PUT_D(d, s, ms_linear) || PUT_D(d, s, ms_polish) ||
        PUT_D(d, s, ms_total) || PUT_U(d, s, qr_nnz_r) || PUT_U(d, s, qr_nnz_v) ||
        PUT_U(d, s, qr_bytes) || PUT_U(d, s, solve_bytes_predicted) || PUT_U(d, s, edges_rejected) ||
        PUT_U(d, s, edges_readmitted) || PUT_U(d, s, nodes_unconnected) ||
        put(d, "warm_start", PyBool_FromLong(s->warm_start)) ||
        put(d, "georeferenced", PyBool_FromLong(s->georeferenced)) ||
        PUT_D(d, s, ms_outliers) || PUT_D(d, s, ms_certify) ||
        put(d, "certificate", pv_certificate_dict(&s->certificate))) {
        Py_DECREF(d);
        return NULL;
    }
    return d;
}
