/* The buffers and arguments of the package's compiled kernels (core/_cycle_kernel.c, feasible/_zonotope_kernel.c):
 * float64 arrays taken from Python's buffer protocol (numpy arrays, no numpy headers), sizes and numbers
 * from Python objects, each refused with an error naming it. Included by each kernel (static functions:
 * one copy per module). */
#ifndef COMANIP_KERNEL_BUFFERS_H
#define COMANIP_KERNEL_BUFFERS_H

#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <string.h>

#if defined(_MSC_VER) && !defined(__clang__)
#define restrict __restrict /* MSVC's C without /std:c11 */
#endif

#define MAX_BUFFERS 20

typedef struct {
    Py_buffer views[MAX_BUFFERS];
    int count;
} Buffers;

static void release(Buffers *b)
{
    for (int t = 0; t < b->count; ++t)
        PyBuffer_Release(&b->views[t]);
    b->count = 0;
}

/* The data of a C-contiguous buffer of at least n doubles (writable when asked), or NULL with an error.
 * n is bounded by the callers' size arguments: no overflow. */
static double *doubles(Buffers *b, PyObject *object, Py_ssize_t n, int writable, const char *name)
{
    if (b->count == MAX_BUFFERS) {
        PyErr_SetString(PyExc_SystemError, "comanip_ros kernel: too many buffers for one call");
        return NULL;
    }
    Py_buffer *view = &b->views[b->count];
    if (PyObject_GetBuffer(object, view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0)) < 0)
        return NULL;
    b->count++;
    const char *format = view->format ? view->format : "B";
    if (view->itemsize != (Py_ssize_t)sizeof(double) || !(strcmp(format, "d") == 0 || strcmp(format, "<d") == 0 ||
                                                        strcmp(format, "=d") == 0 || strcmp(format, "@d") == 0)) {
        PyErr_Format(PyExc_TypeError, "%s: float64 values needed, the buffer holds '%s'", name, format);
        return NULL;
    }
    if (view->len < n * (Py_ssize_t)sizeof(double)) {
        PyErr_Format(PyExc_ValueError, "%s: %zd doubles needed, the buffer holds %zd", name, n,
                     view->len / (Py_ssize_t)sizeof(double));
        return NULL;
    }
    return (double *)view->buf;
}

/* The data of a C-contiguous buffer of at least n int64 values (numpy's int64), or NULL with an error. Static
 * inline: a kernel that takes none has no unused copy. */
static inline const long long *int64s(Buffers *b, PyObject *object, Py_ssize_t n, const char *name)
{
    if (b->count == MAX_BUFFERS) {
        PyErr_SetString(PyExc_SystemError, "comanip_ros kernel: too many buffers for one call");
        return NULL;
    }
    Py_buffer *view = &b->views[b->count];
    if (PyObject_GetBuffer(object, view, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0)
        return NULL;
    b->count++;
    const char *format = view->format ? view->format : "B";
    if (format[0] == '<' || format[0] == '=' || format[0] == '@')
        ++format;
    if (view->itemsize != (Py_ssize_t)sizeof(long long) || !(strcmp(format, "q") == 0 || strcmp(format, "l") == 0)) {
        PyErr_Format(PyExc_TypeError, "%s: int64 values needed, the buffer holds '%s'", name,
                     view->format ? view->format : "B");
        return NULL;
    }
    if (view->len < n * (Py_ssize_t)sizeof(long long)) {
        PyErr_Format(PyExc_ValueError, "%s: %zd int64 values needed, the buffer holds %zd", name, n,
                     view->len / (Py_ssize_t)sizeof(long long));
        return NULL;
    }
    return (const long long *)view->buf;
}

static int check_count(Py_ssize_t nargs, Py_ssize_t expected, const char *name)
{
    if (nargs != expected) {
        PyErr_Format(PyExc_TypeError, "%s takes %zd arguments (%zd given)", name, expected, nargs);
        return -1;
    }
    return 0;
}

/* A size in smallest .. largest (larger or smaller ones are refused). */
static int size_arg(PyObject *object, Py_ssize_t smallest, Py_ssize_t largest, const char *name, Py_ssize_t *out)
{
    Py_ssize_t value = PyLong_AsSsize_t(object);
    if (value == -1 && PyErr_Occurred())
        return -1;
    if (value < smallest || value > largest) {
        PyErr_Format(PyExc_ValueError, "%s = %zd: must be in %zd .. %zd", name, value, smallest, largest);
        return -1;
    }
    *out = value;
    return 0;
}

static int double_arg(PyObject *object, double *out)
{
    double value = PyFloat_AsDouble(object);
    if (value == -1.0 && PyErr_Occurred())
        return -1;
    *out = value;
    return 0;
}

#endif
