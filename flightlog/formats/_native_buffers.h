/* Buffer-protocol helpers shared by flightlog's compiled kernels (no numpy headers needed).
 *
 * The Python wrappers allocate every array with numpy and pass it in; a kernel only borrows
 * the memory through the buffer protocol, after checking that each argument is C-contiguous
 * and has the element kind and size it expects. */
#ifndef FLIGHTLOG_NATIVE_BUFFERS_H
#define FLIGHTLOG_NATIVE_BUFFERS_H

#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stdint.h>
#include <string.h>

/* element kinds: the struct-module format characters numpy may report for each */
#define K_U8 "B"
#define K_I8 "b"
#define K_BOOL "?"
#define K_I64 "lq"
#define K_U64 "LQ"
#define K_F64 "d"

/* Borrow ``obj``'s memory as a C-contiguous array of ``itemsize``-byte elements whose format
 * character is one of ``kinds``; ``writable`` asks for write access. 0 on success, -1 with a
 * Python exception set (nothing to release) on failure. */
static int
fl_get_buffer(PyObject *obj, Py_buffer *view, const char *kinds, Py_ssize_t itemsize, int writable,
              const char *name)
{
    int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable ? PyBUF_WRITABLE : 0);
    if (PyObject_GetBuffer(obj, view, flags) < 0) {
        PyErr_Format(PyExc_TypeError, "%s: expected a %scontiguous array", name, writable ? "writable " : "");
        return -1;
    }
    const char *fmt = view->format ? view->format : "B";
    if (fmt[0] == '<' || fmt[0] == '=' || fmt[0] == '@') {
        fmt++;
    }
    if (view->itemsize != itemsize || fmt[0] == '\0' || fmt[1] != '\0' || strchr(kinds, fmt[0]) == NULL) {
        PyErr_Format(PyExc_TypeError, "%s: expected %zd-byte elements of kind %s, got format %s (%zd bytes)",
                     name, itemsize, kinds, view->format ? view->format : "B", view->itemsize);
        PyBuffer_Release(view);
        return -1;
    }
    return 0;
}

/* one array argument of a kernel: the object, its element kinds and size, write access, name */
typedef struct {
    PyObject *o;
    const char *kinds;
    Py_ssize_t size;
    int writable;
    const char *name;
} fl_arg;

static void
fl_release(Py_buffer *v, size_t count)
{
    while (count > 0) {
        PyBuffer_Release(&v[--count]);
    }
}

/* Borrow every array of args[] into v[], all or nothing: 0, or -1 with an exception set and
 * nothing left to release. */
static int
fl_borrow(const fl_arg *args, size_t count, Py_buffer *v)
{
    for (size_t k = 0; k < count; k++) {
        if (fl_get_buffer(args[k].o, &v[k], args[k].kinds, args[k].size, args[k].writable, args[k].name) < 0) {
            fl_release(v, k);
            return -1;
        }
    }
    return 0;
}

/* number of elements of a borrowed buffer */
static inline Py_ssize_t
fl_len(const Py_buffer *view)
{
    return view->itemsize ? view->len / view->itemsize : 0;
}

#endif
