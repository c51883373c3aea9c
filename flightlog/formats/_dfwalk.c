/* Compiled kernels over a DataFlash buffer: flightlog.formats._dfwalk.
 *
 * The same kernels, with the same arguments and results, as the numba ones of df_walk.py
 * (whose docstrings are the specification): the FMT pre-scan pymavlink's indexer makes, the
 * sequential record walk, the copy of every record's bytes into its group's row-major run, the
 * time inheritance of records without a time column, the dedupe of fixed-width strings and the
 * counting sort by type. flightlog.formats.df_walk_native wraps them with the numba kernels'
 * signatures. */
#include "_native_buffers.h"

#include <math.h>
#include <stdlib.h>

#define HEAD1 0xA3
#define HEAD2 0x95
#define FMT_TYPE 0x80
#define FMT_LENGTH 89
#define FMT_TYPE_AT 3
#define FMT_LENGTH_AT 4
#define FMT_FORMAT_AT 9
#define FMT_FORMAT_SIZE 16
#define END_CLEAN 0
#define END_TRUNCATED 1

#define K_I32 "i"

/* record length FMT record at off defines, or 0 when the definition is unusable */
static inline int64_t
format_length(const uint8_t *buf, Py_ssize_t off, const int64_t *char_sizes)
{
    int64_t declared = buf[off + FMT_LENGTH_AT], size = 0;
    for (int k = 0; k < FMT_FORMAT_SIZE; k++) {
        uint8_t ch = buf[off + FMT_FORMAT_AT + k];
        if (ch == 0) {
            break;
        }
        int64_t s = char_sizes[ch];
        if (s == 0) {
            return 0;
        }
        size += s;
    }
    return size + 3 == declared ? declared : 0;
}

/* ------------------------------------------------------------------ _prescan */
static PyObject *
prescan(PyObject *self, PyObject *args)
{
    PyObject *o_buf, *o_out;
    int store;
    if (!PyArg_ParseTuple(args, "OOp", &o_buf, &o_out, &store)) {
        return NULL;
    }
    Py_buffer v[2];
    fl_arg spec[] = {{o_buf, K_U8, 1, 0, "buf"}, {o_out, K_I64, 8, 1, "out"}};
    if (fl_borrow(spec, 2, v) < 0) {
        return NULL;
    }
    const uint8_t *buf = v[0].buf;
    int64_t *out = v[1].buf;
    Py_ssize_t n = fl_len(&v[0]), cap = fl_len(&v[1]), count = 0, i = 0;
    int64_t lengths[256] = {0};
    lengths[FMT_TYPE] = FMT_LENGTH;
    Py_BEGIN_ALLOW_THREADS
    while (i + 3 < n) {
        if (buf[i] != HEAD1 || buf[i + 1] != HEAD2) {
            i++;
            continue;
        }
        uint8_t mtype = buf[i + 2];
        if (mtype == FMT_TYPE) {
            if (i + FMT_LENGTH_AT >= n) {
                break;
            }
            uint8_t declared = buf[i + FMT_LENGTH_AT];
            if (declared < 3) {
                i++;
                continue;
            }
            if (buf[i + FMT_TYPE_AT] != FMT_TYPE) {  /* FMT keeps its 89 bytes (as in the walk) */
                lengths[buf[i + FMT_TYPE_AT]] = declared;
            }
        }
        int64_t mlen = lengths[mtype];
        if (mlen == 0) {
            i++;
            continue;
        }
        if (mtype == FMT_TYPE) {
            if (store && count < cap) {
                out[count] = i;
            }
            count++;
        }
        i += mlen;
    }
    Py_END_ALLOW_THREADS
    fl_release(v, 2);
    return PyLong_FromSsize_t(count);
}

/* ------------------------------------------------------------------ _walk */
static PyObject *
walk(PyObject *self, PyObject *args)
{
    PyObject *o_buf, *o_init, *o_sizes, *o_off, *o_type, *o_sstart, *o_send;
    int validate, store;
    if (!PyArg_ParseTuple(args, "OOOppOOOO", &o_buf, &o_init, &o_sizes, &validate, &store, &o_off, &o_type,
                          &o_sstart, &o_send)) {
        return NULL;
    }
    Py_buffer v[7];
    fl_arg spec[] = {
        {o_buf, K_U8, 1, 0, "buf"}, {o_init, K_I64, 8, 0, "initial_lengths"}, {o_sizes, K_I64, 8, 0, "char_sizes"},
        {o_off, K_I64, 8, 1, "rec_off"}, {o_type, K_U8, 1, 1, "rec_type"}, {o_sstart, K_I64, 8, 1, "skip_start"},
        {o_send, K_I64, 8, 1, "skip_end"},
    };
    if (fl_borrow(spec, 7, v) < 0) {
        return NULL;
    }
    if (fl_len(&v[1]) != 256 || fl_len(&v[2]) != 256 || fl_len(&v[3]) != fl_len(&v[4])
        || fl_len(&v[5]) != fl_len(&v[6])) {
        fl_release(v, 7);
        PyErr_SetString(PyExc_ValueError, "_walk: tables of 256 entries and matching output sizes needed");
        return NULL;
    }
    const uint8_t *buf = v[0].buf;
    const int64_t *initial = v[1].buf, *char_sizes = v[2].buf;
    int64_t *rec_off = v[3].buf, *skip_start = v[5].buf, *skip_end = v[6].buf;
    uint8_t *rec_type = v[4].buf;
    Py_ssize_t n = fl_len(&v[0]), rcap = fl_len(&v[3]), scap = fl_len(&v[5]);
    int64_t lengths[256];
    for (int t = 0; t < 256; t++) {
        lengths[t] = initial[t] < 0 ? 0 : initial[t];
    }
    lengths[FMT_TYPE] = FMT_LENGTH;
    Py_ssize_t count = 0, nskip = 0, span_start = 0, off = 0;
    int skipping = 0, end_state = END_CLEAN;
    Py_BEGIN_ALLOW_THREADS
    while (n - off >= 3) {
        if (buf[off] == HEAD1 && buf[off + 1] == HEAD2) {
            uint8_t mtype = buf[off + 2];
            int64_t mlen = lengths[mtype];
            if (mlen > 0) {
                if (n - off < mlen) {
                    end_state = END_TRUNCATED;
                    break;
                }
                Py_ssize_t next = off + mlen;
                if (!(skipping && validate && n - next >= 2 && (buf[next] != HEAD1 || buf[next + 1] != HEAD2))) {
                    if (skipping) {
                        if (store && nskip < scap) {
                            skip_start[nskip] = span_start;
                            skip_end[nskip] = off;
                        }
                        nskip++;
                        skipping = 0;
                    }
                    if (store && count < rcap) {
                        rec_off[count] = off;
                        rec_type[count] = mtype;
                    }
                    count++;
                    if (mtype == FMT_TYPE) {
                        uint8_t defined = buf[off + FMT_TYPE_AT];
                        if (defined != FMT_TYPE) {
                            lengths[defined] = format_length(buf, off, char_sizes);
                        }
                    }
                    off = next;
                    continue;
                }
            }
        }
        if (!skipping) {
            skipping = 1;
            span_start = off;
        }
        off++;
    }
    if (end_state == END_CLEAN && (skipping || off < n)) {
        /* ran out of bytes while skipping, or 1-2 bytes (no full header) remain: a span to the end */
        if (!skipping) {
            span_start = off;
        }
        skipping = 1;
        off = n;
    }
    if (skipping) {
        if (store && nskip < scap) {
            skip_start[nskip] = span_start;
            skip_end[nskip] = off;
        }
        nskip++;
    }
    Py_END_ALLOW_THREADS
    fl_release(v, 7);
    return Py_BuildValue("nnin", count, nskip, end_state, off);
}

/* ------------------------------------------------------------------ _copy_records */
static PyObject *
copy_records(PyObject *self, PyObject *args)
{
    PyObject *o_buf, *o_off, *o_group, *o_src, *o_len, *o_base, *o_out;
    if (!PyArg_ParseTuple(args, "OOOOOOO", &o_buf, &o_off, &o_group, &o_src, &o_len, &o_base, &o_out)) {
        return NULL;
    }
    Py_buffer v[7];
    fl_arg spec[] = {
        {o_buf, K_U8, 1, 0, "buf"}, {o_off, K_I64, 8, 0, "rec_off"}, {o_group, K_I32, 4, 0, "rec_group"},
        {o_src, K_I64, 8, 0, "group_src"}, {o_len, K_I64, 8, 0, "group_len"}, {o_base, K_I64, 8, 0, "group_base"},
        {o_out, K_U8, 1, 1, "out"},
    };
    if (fl_borrow(spec, 7, v) < 0) {
        return NULL;
    }
    Py_ssize_t n = fl_len(&v[0]), records = fl_len(&v[1]), groups = fl_len(&v[3]), nout = fl_len(&v[6]);
    if (fl_len(&v[2]) != records || fl_len(&v[4]) != groups || fl_len(&v[5]) != groups) {
        fl_release(v, 7);
        PyErr_SetString(PyExc_ValueError, "_copy_records: inconsistent sizes");
        return NULL;
    }
    int64_t *pos = malloc((groups > 0 ? (size_t)groups : 1) * sizeof(int64_t));
    if (pos == NULL) {
        fl_release(v, 7);
        return PyErr_NoMemory();
    }
    const uint8_t *buf = v[0].buf;
    const int64_t *rec_off = v[1].buf, *src = v[3].buf, *len = v[4].buf, *base = v[5].buf;
    const int32_t *rec_group = v[2].buf;
    uint8_t *out = v[6].buf;
    memcpy(pos, base, (size_t)groups * sizeof(int64_t));
    int bad = 0;
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t i = 0; i < records; i++) {
        int32_t g = rec_group[i];
        if (g < 0) {
            continue;
        }
        if (g >= groups) {
            bad = 1;
            break;
        }
        int64_t size = len[g], from = rec_off[i] + 3 + src[g], to = pos[g];
        if (size < 0 || from < 0 || from + size > n || to < 0 || to + size > nout) {
            bad = 1;
            break;
        }
        memcpy(out + to, buf + from, (size_t)size);
        pos[g] = to + size;
    }
    Py_END_ALLOW_THREADS
    free(pos);
    fl_release(v, 7);
    if (bad) {
        PyErr_SetString(PyExc_ValueError, "_copy_records: a record or row outside its buffer");
        return NULL;
    }
    Py_RETURN_NONE;
}

/* ------------------------------------------------------------------ inherit_time */
static PyObject *
inherit_time(PyObject *self, PyObject *args)
{
    PyObject *o_group, *o_has, *o_base, *o_times;
    if (!PyArg_ParseTuple(args, "OOOO", &o_group, &o_has, &o_base, &o_times)) {
        return NULL;
    }
    Py_buffer v[4];
    fl_arg spec[] = {
        {o_group, K_I32, 4, 0, "rec_group"}, {o_has, K_BOOL, 1, 0, "has_time"}, {o_base, K_I64, 8, 0, "time_base"},
        {o_times, K_F64, 8, 1, "times"},
    };
    if (fl_borrow(spec, 4, v) < 0) {
        return NULL;
    }
    const int32_t *rec_group = v[0].buf;
    const uint8_t *has_time = v[1].buf;
    const int64_t *time_base = v[2].buf;
    double *times = v[3].buf;
    Py_ssize_t records = fl_len(&v[0]), groups = fl_len(&v[1]), ntimes = fl_len(&v[3]);
    int64_t *row = malloc((groups > 0 ? (size_t)groups : 1) * sizeof(int64_t));
    if (fl_len(&v[2]) != groups || row == NULL) {
        free(row);
        fl_release(v, 4);
        return row == NULL ? PyErr_NoMemory() : (PyErr_SetString(PyExc_ValueError, "inherit_time: sizes"), NULL);
    }
    /* every row index the passes use, checked once: each group's rows stay inside times */
    memcpy(row, time_base, (size_t)groups * sizeof(int64_t));
    int bad = 0;
    for (Py_ssize_t i = 0; i < records && !bad; i++) {
        int32_t g = rec_group[i];
        if (g < 0) {
            continue;
        }
        if (g >= groups || row[g] < 0 || row[g] >= ntimes) {
            bad = 1;
        } else {
            row[g]++;
        }
    }
    if (bad) {
        free(row);
        fl_release(v, 4);
        PyErr_SetString(PyExc_ValueError, "inherit_time: a record's row outside times");
        return NULL;
    }
    double last = NAN;
    Py_ssize_t first = -1;
    memcpy(row, time_base, (size_t)groups * sizeof(int64_t));
    for (Py_ssize_t i = 0; i < records; i++) {
        int32_t g = rec_group[i];
        if (g < 0) {
            continue;
        }
        if (has_time[g]) {
            double t = times[row[g]];
            if (!isnan(t)) {
                if (first < 0) {
                    first = i;
                }
                last = t;
            }
        } else {
            times[row[g]] = last;
        }
        row[g]++;
    }
    if (first > 0) {  /* the records before the first time: NaN so far, now that first time */
        double value = NAN;
        memcpy(row, time_base, (size_t)groups * sizeof(int64_t));
        for (Py_ssize_t i = 0; i <= first; i++) {
            int32_t g = rec_group[i];
            if (g < 0) {
                continue;
            }
            if (i == first) {
                value = times[row[g]];
            }
            row[g]++;
        }
        memcpy(row, time_base, (size_t)groups * sizeof(int64_t));
        for (Py_ssize_t i = 0; i < first; i++) {
            int32_t g = rec_group[i];
            if (g < 0) {
                continue;
            }
            if (!has_time[g]) {
                times[row[g]] = value;
            }
            row[g]++;
        }
    }
    free(row);
    fl_release(v, 4);
    return PyBool_FromLong(first >= 0);
}

/* ------------------------------------------------------------------ distinct_rows */
static PyObject *
distinct_rows(PyObject *self, PyObject *args)
{
    PyObject *o_rows, *o_codes, *o_firsts;
    if (!PyArg_ParseTuple(args, "OOO", &o_rows, &o_codes, &o_firsts)) {
        return NULL;
    }
    Py_buffer rows;  /* 2-D uint8, possibly strided (a column of a row-major run) */
    if (PyObject_GetBuffer(o_rows, &rows, PyBUF_STRIDES | PyBUF_FORMAT) < 0) {
        return NULL;
    }
    if (rows.ndim != 2 || rows.itemsize != 1 || (rows.format && strcmp(rows.format, "B") != 0)) {
        PyBuffer_Release(&rows);
        PyErr_SetString(PyExc_TypeError, "distinct_rows: a 2-D uint8 array needed");
        return NULL;
    }
    Py_buffer v[2];
    fl_arg spec[] = {{o_codes, K_I32, 4, 1, "codes"}, {o_firsts, K_I64, 8, 1, "firsts"}};
    if (fl_borrow(spec, 2, v) < 0) {
        PyBuffer_Release(&rows);
        return NULL;
    }
    Py_ssize_t n = rows.shape[0], width = rows.shape[1], s0 = rows.strides[0], s1 = rows.strides[1];
    if (fl_len(&v[0]) != n || fl_len(&v[1]) != n) {
        fl_release(v, 2);
        PyBuffer_Release(&rows);
        PyErr_SetString(PyExc_ValueError, "distinct_rows: one code and first per row needed");
        return NULL;
    }
    size_t slots = 16;
    while (slots < 2 * (size_t)n) {
        slots *= 2;
    }
    int64_t *table = malloc(slots * sizeof(int64_t));
    if (table == NULL) {
        fl_release(v, 2);
        PyBuffer_Release(&rows);
        return PyErr_NoMemory();
    }
    const char *data = rows.buf;
    int32_t *codes = v[0].buf;
    int64_t *firsts = v[1].buf;
    Py_ssize_t count = 0;
    Py_BEGIN_ALLOW_THREADS
    for (size_t k = 0; k < slots; k++) {
        table[k] = -1;
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        const char *row = data + i * s0;
        uint64_t h = 14695981039346656037ULL;  /* FNV-1a */
        for (Py_ssize_t j = 0; j < width; j++) {
            h = (h ^ (uint8_t)row[j * s1]) * 1099511628211ULL;
        }
        size_t slot = (size_t)h & (slots - 1);
        for (;;) {
            int64_t k = table[slot];
            if (k < 0) {
                table[slot] = count;
                firsts[count] = i;
                codes[i] = (int32_t)count;
                count++;
                break;
            }
            const char *other = data + firsts[k] * s0;
            int same = 1;
            for (Py_ssize_t j = 0; j < width; j++) {
                if (other[j * s1] != row[j * s1]) {
                    same = 0;
                    break;
                }
            }
            if (same) {
                codes[i] = (int32_t)k;
                break;
            }
            slot = (slot + 1) & (slots - 1);
        }
    }
    Py_END_ALLOW_THREADS
    free(table);
    fl_release(v, 2);
    PyBuffer_Release(&rows);
    return PyLong_FromSsize_t(count);
}

/* ------------------------------------------------------------------ _order_by_type */
static PyObject *
order_by_type(PyObject *self, PyObject *args)
{
    PyObject *o_type, *o_order, *o_counts;
    if (!PyArg_ParseTuple(args, "OOO", &o_type, &o_order, &o_counts)) {
        return NULL;
    }
    Py_buffer v[3];
    fl_arg spec[] = {{o_type, K_U8, 1, 0, "rec_type"}, {o_order, K_I64, 8, 1, "order"},
                   {o_counts, K_I64, 8, 1, "counts"}};
    if (fl_borrow(spec, 3, v) < 0) {
        return NULL;
    }
    Py_ssize_t n = fl_len(&v[0]);
    if (fl_len(&v[1]) != n || fl_len(&v[2]) != 256) {
        fl_release(v, 3);
        PyErr_SetString(PyExc_ValueError, "_order_by_type: one order entry per record and 256 counts needed");
        return NULL;
    }
    const uint8_t *rec_type = v[0].buf;
    int64_t *order = v[1].buf, *counts = v[2].buf, pos[256];
    Py_BEGIN_ALLOW_THREADS
    memset(counts, 0, 256 * sizeof(int64_t));
    for (Py_ssize_t i = 0; i < n; i++) {
        counts[rec_type[i]]++;
    }
    pos[0] = 0;
    for (int t = 1; t < 256; t++) {
        pos[t] = pos[t - 1] + counts[t - 1];
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        order[pos[rec_type[i]]++] = i;
    }
    Py_END_ALLOW_THREADS
    fl_release(v, 3);
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"prescan", prescan, METH_VARARGS, "prescan(buf, out, store) -> FMT records taken"},
    {"walk", walk, METH_VARARGS,
     "walk(buf, initial_lengths, char_sizes, validate_after_skip, store, rec_off, rec_type, skip_start, skip_end) "
     "-> (records, spans, end_state, end_offset)"},
    {"copy_records", copy_records, METH_VARARGS,
     "copy_records(buf, rec_off, rec_group, group_src, group_len, group_base, out)"},
    {"inherit_time", inherit_time, METH_VARARGS, "inherit_time(rec_group, has_time, time_base, times) -> bool"},
    {"distinct_rows", distinct_rows, METH_VARARGS, "distinct_rows(rows, codes, firsts) -> distinct values"},
    {"order_by_type", order_by_type, METH_VARARGS, "order_by_type(rec_type, order, counts)"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_dfwalk", "Compiled kernels over a DataFlash buffer.", -1, methods,
};

PyMODINIT_FUNC
PyInit__dfwalk(void)
{
    return PyModule_Create(&module);
}
