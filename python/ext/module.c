/* The _vfslam module: its functions, the registry of error classes, buffer checks. */
#include "pyvfslam.h"

#include "vfslam/io.h"

#include <stdarg.h>
#include <stdio.h>
#include <string.h>

/* code (int) -> exception class, registered by vfslam/_errors.py through _register_errors() */
static PyObject *g_errors = NULL;

PyObject *pv_raise(int code, const char *message)
{
    PyObject *key = PyLong_FromLong(code), *cls = NULL, *exc;
    if (key == NULL) return NULL;
    if (g_errors != NULL) cls = PyDict_GetItemWithError(g_errors, key);
    Py_DECREF(key);
    if (cls == NULL) {
        if (!PyErr_Occurred())
            PyErr_Format(PyExc_RuntimeError, "vfslam error %d: %s", code, message);
        return NULL;
    }
    exc = PyObject_CallFunction(cls, "is", code, message);
    if (exc != NULL) {
        PyErr_SetObject(cls, exc);
        Py_DECREF(exc);
    }
    return NULL;
}

PyObject *pv_raisef(int code, const char *format, ...)
{
    char text[512];
    va_list ap;
    va_start(ap, format);
    vsnprintf(text, sizeof text, format, ap);
    va_end(ap);
    return pv_raise(code, text);
}

/* Item size of a type letter, 0 if unknown. */
static Py_ssize_t item_size(char type)
{
    switch (type) {
    case 'd': case 'q': return 8;
    case 'i': case 'I': return 4;
    case 'b': case 'B': return 1;
    default: return 0;
    }
}

/* Whether a struct-module format string names `type` in native byte order ('q' also as 'l'
 * where long is 64 bits, as numpy writes int64 on LP64). */
static int format_is(const char *format, char type)
{
    char c;
    if (format == NULL) return type == 'B';
    if (*format == '@' || *format == '=' || *format == '<') ++format; /* little-endian hosts */
    if (format[0] == '\0' || format[1] != '\0') return 0;
    c = format[0];
    if (c == type) return 1;
    if (type == 'q' && c == 'l' && sizeof(long) == 8) return 1;
    return 0;
}

int pv_buffer(PyObject *obj, char type, Py_ssize_t count, int writable, Py_buffer *view,
              Py_ssize_t *got, const char *what)
{
    Py_ssize_t size = item_size(type), n;
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, view, flags) != 0) {
        PyErr_Clear();
        pv_raisef(VFSLAM_ERR_INVALID_ARGUMENT, "%s: not a C-contiguous%s array", what,
                  writable ? " writable" : "");
        return -1;
    }
    if (view->itemsize != size || !format_is(view->format, type)) {
        pv_raisef(VFSLAM_ERR_INVALID_ARGUMENT, "%s: items of format '%s' (%zd bytes), expected '%c'",
                  what, view->format ? view->format : "B", view->itemsize, type);
        PyBuffer_Release(view);
        return -1;
    }
    n = view->len / size;
    if (count >= 0 && n != count) {
        pv_raisef(VFSLAM_ERR_INVALID_ARGUMENT, "%s: %zd items, expected %zd", what, n, count);
        PyBuffer_Release(view);
        return -1;
    }
    if (got) *got = n;
    return 0;
}

static PyObject *register_errors(PyObject *self, PyObject *mapping)
{
    (void)self;
    if (!PyDict_Check(mapping)) {
        PyErr_SetString(PyExc_TypeError, "_register_errors needs a dict {code: class}");
        return NULL;
    }
    Py_INCREF(mapping);
    Py_XSETREF(g_errors, mapping);
    Py_RETURN_NONE;
}

static PyObject *strerror_(PyObject *self, PyObject *arg)
{
    long code = PyLong_AsLong(arg);
    (void)self;
    if (code == -1 && PyErr_Occurred()) return NULL;
    if (code < INT32_MIN || code > INT32_MAX) code = INT32_MIN;
    return PyUnicode_FromString(vfslam_strerror((int)code));
}

static PyObject *config_default(PyObject *self, PyObject *unused)
{
    vfslam_config cfg;
    (void)self;
    (void)unused;
    vfslam_config_default(&cfg);
    return pv_fields_dict(PV_CONFIG, &cfg);
}

static PyObject *required_bytes(PyObject *self, PyObject *args)
{
    vfslam_limits lim = {0, 0, 0, 0, 0};
    (void)self;
    if (!PyArg_ParseTuple(args, "III", &lim.max_nodes, &lim.max_edges, &lim.max_gps_fixes))
        return NULL;
    return PyLong_FromSize_t(vfslam_required_bytes(&lim));
}

static PyObject *field_names(PyObject *self, PyObject *arg)
{
    (void)self;
    (void)arg;
    return pv_field_names(PV_CONFIG);
}

/* scan_file(path) -> (max_nodes, max_edges, max_gps_fixes): vfslam_file_scan's limits */
static PyObject *scan_file(PyObject *self, PyObject *args)
{
    PyObject *path_o;
    vfslam_limits lim = {0, 0, 0, 0, 0};
    vfslam_file_report rep;
    int rc;
    (void)self;
    if (!PyArg_ParseTuple(args, "O&", PyUnicode_FSConverter, &path_o)) return NULL;
    memset(&rep, 0, sizeof rep);
    Py_BEGIN_ALLOW_THREADS
    rc = vfslam_file_scan(PyBytes_AS_STRING(path_o), &lim, &rep);
    Py_END_ALLOW_THREADS
    if (rc != VFSLAM_OK) {
        rep.message[sizeof rep.message - 1] = '\0';
        if (rep.message[0]) pv_raisef(rc, "%s: %s", vfslam_strerror(rc), rep.message);
        else pv_raisef(rc, "%s: %s", vfslam_strerror(rc), PyBytes_AS_STRING(path_o));
        Py_DECREF(path_o);
        return NULL;
    }
    Py_DECREF(path_o);
    return Py_BuildValue("III", lim.max_nodes, lim.max_edges, lim.max_gps_fixes);
}

static PyMethodDef k_functions[] = {
    {"scan_file", scan_file, METH_VARARGS,
     "scan_file(path): vfslam_file_scan()'s limits (max_nodes, max_edges, max_gps_fixes)."},
    {"_register_errors", register_errors, METH_O, "Internal: the error classes by code."},
    {"strerror", strerror_, METH_O, "vfslam_strerror(code): the fixed English name of a code."},
    {"config_default", config_default, METH_NOARGS,
     "vfslam_config_default() as a dict (enum fields by name)."},
    {"config_fields", field_names, METH_NOARGS, "The names of vfslam_config's fields, in order."},
    {"required_bytes", required_bytes, METH_VARARGS,
     "required_bytes(max_nodes, max_edges, max_gps_fixes): vfslam_required_bytes()."},
    {"simulate", (PyCFunction)(void (*)(void))pv_simulate, METH_VARARGS | METH_KEYWORDS,
     "simulate(**sim_config): vfslam_sim_generate() into bytearrays (see vfslam.simulate)."},
    {NULL, NULL, 0, NULL}};

static struct PyModuleDef k_module = {
    PyModuleDef_HEAD_INIT, "_vfslam",
    "vfslam's C API (include/vfslam/vfslam.h, io.h, sim.h); use the vfslam package over it.", -1,
    k_functions, NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__vfslam(void);
PyMODINIT_FUNC PyInit__vfslam(void)
{
    PyObject *m;
    if (PyType_Ready(&pv_handle_type) < 0) return NULL;
    m = PyModule_Create(&k_module);
    if (m == NULL) return NULL;
    Py_INCREF(&pv_handle_type);
    if (PyModule_AddObject(m, "Handle", (PyObject *)&pv_handle_type) < 0 ||
        PyModule_AddStringConstant(m, "VERSION", VFSLAM_VERSION_STRING) < 0) {
        Py_DECREF(&pv_handle_type);
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
