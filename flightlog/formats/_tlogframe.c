/* Compiled kernels of the MAVLink telemetry-log reader: flightlog.formats._tlogframe.
 *
 * frame()  walks the entries (8-byte big-endian receive stamp + one MAVLink v1/v2 packet), checks
 *          each packet's x25 CRC with its crc_extra and resynchronises after damage ;
 * fields() reads the header fields of the entries found;
 * order_by_id() groups the entries by message id (stable counting sort);
 * gather() copies the payloads of each wanted message id into its own zero-padded row-major run
 *          (MAVLink 2 truncates trailing zero bytes), ready to be viewed with a structured dtype.
 * The Python wrappers (flightlog.formats.tlog_kernels) allocate every array; the C code fills it. */
#include "_native_buffers.h"

#define MARKER_V1 0xFE
#define MARKER_V2 0xFD

/* X25[k][b]: the CRC contribution of byte b followed by k zero bytes (slicing-by-4) */
static uint16_t X25[4][256];

static void
init_x25(void)
{
    for (int x = 0; x < 256; x++) {
        uint16_t t = (uint16_t)((x ^ (x << 4)) & 0xFF);
        X25[0][x] = (uint16_t)((t << 8) ^ (t << 3) ^ (t >> 4));
    }
    for (int k = 1; k < 4; k++) {
        for (int x = 0; x < 256; x++) {
            uint16_t prev = X25[k - 1][x];
            X25[k][x] = (uint16_t)((prev >> 8) ^ X25[0][prev & 0xFF]);
        }
    }
}

/* MAVLink's x25 CRC (CRC-16/MCRF4XX) of data[start:stop] followed by the crc_extra byte, four
 * bytes per step: the update is crc = (crc >> 8) ^ T[(byte ^ crc) & 0xFF], linear in its
 * inputs, so four bytes combine through the tables of bytes followed by zeros */
static inline uint16_t
x25(const uint8_t *data, Py_ssize_t start, Py_ssize_t stop, uint8_t extra)
{
    uint16_t crc = 0xFFFF;
    Py_ssize_t k = start;
    for (; k + 4 <= stop; k += 4) {
        uint16_t x = (uint16_t)(crc ^ (data[k] | (data[k + 1] << 8)));
        crc = (uint16_t)(X25[3][x & 0xFF] ^ X25[2][x >> 8] ^ X25[1][data[k + 2]] ^ X25[0][data[k + 3]]);
    }
    for (; k < stop; k++) {
        crc = (uint16_t)((crc >> 8) ^ X25[0][(data[k] ^ crc) & 0xFF]);
    }
    return (uint16_t)((crc >> 8) ^ X25[0][(extra ^ crc) & 0xFF]);
}

static inline uint64_t
stamp_at(const uint8_t *data, Py_ssize_t pos)
{
    uint64_t value = 0;
    for (int k = 0; k < 8; k++) {
        value = (value << 8) | data[pos + k];
    }
    return value;
}

typedef struct {
    const uint8_t *data;
    Py_ssize_t n;
    const int16_t *crc_extra;
    Py_ssize_t ncrc;
} Log;

/* Examine a possible entry at pos: code 0 good packet, 1 well-framed packet with an unknown id,
 * -1 not a packet, -2 bad CRC, -3 runs past the end; *total its length with the stamp. */
static inline int
entry(const Log *L, Py_ssize_t pos, Py_ssize_t *total)
{
    const uint8_t *data = L->data;
    Py_ssize_t n = L->n, p = pos + 8, header, signature = 0;
    *total = 0;
    if (p + 1 >= n) {
        return -3;
    }
    uint8_t magic = data[p];
    if (magic == MARKER_V1) {
        header = 6;
    } else if (magic == MARKER_V2) {
        header = 10;
        if (p + 2 >= n) {
            return -3;
        }
        uint8_t flags = data[p + 2];
        if (flags & 0xFE) {
            return -1;
        }
        if (flags & 1) {
            signature = 13;
        }
    } else {
        return -1;
    }
    Py_ssize_t length = data[p + 1], size = header + length + 2 + signature;
    if (p + size > n) {
        *total = 8 + size;
        return -3;
    }
    *total = 8 + size;
    int64_t msgid = header == 6 ? (int64_t)data[p + 5]
                                : (int64_t)data[p + 7] | ((int64_t)data[p + 8] << 8) | ((int64_t)data[p + 9] << 16);
    if (msgid >= L->ncrc || L->crc_extra[msgid] < 0) {
        return 1;
    }
    uint16_t crc = x25(data, p + 1, p + header + length, (uint8_t)L->crc_extra[msgid]);
    uint16_t stored = (uint16_t)(data[p + header + length] | (data[p + header + length + 1] << 8));
    return crc == stored ? 0 : -2;
}

static inline int64_t
masked_stamp(const uint8_t *data, Py_ssize_t pos)
{
    return (int64_t)(stamp_at(data, pos) & 0x7FFFFFFFFFFFFFFFULL);
}

static inline int64_t
distance(int64_t a, int64_t b)
{
    return a > b ? a - b : b - a;
}

/* the walk; returns 0, or -1 when an output is too small (cannot happen with the documented caps) */
static int
walk(const Log *L, int64_t min_us, int64_t max_us, int64_t window_us, int64_t *starts, int8_t *status,
     Py_ssize_t cap, int64_t *span_start, int64_t *span_len, int8_t *span_kind, Py_ssize_t span_cap,
     Py_ssize_t *count_out, Py_ssize_t *spans_out)
{
    const uint8_t *data = L->data;
    Py_ssize_t n = L->n, count = 0, spans = 0, pos = 0;
    int64_t last = -1;  /* last good stamp (us); -1 = none yet */
    while (pos < n) {
        Py_ssize_t total;
        int code = entry(L, pos, &total);
        if (code == 0) {
            if (count >= cap) return -1;
            starts[count] = pos;
            status[count++] = 0;
            /* a good packet with a wild stamp must not move the resync window */
            int64_t stamp = masked_stamp(data, pos);
            if (last >= 0) {
                if (distance(stamp, last) <= window_us) {
                    last = stamp;
                }
            } else if (min_us <= stamp && stamp <= max_us) {
                last = stamp;
            }
            pos += total;
            continue;
        }
        if (code == 1) {
            /* unknown id: believe the framing only when the next entry is good (or at EOF) */
            Py_ssize_t next = pos + total, total2;
            if (next == n || entry(L, next, &total2) == 0) {
                if (count >= cap) return -1;
                starts[count] = pos;
                status[count++] = 1;
                pos = next;
                continue;
            }
        }
        int first_code = code, found = 0;
        Py_ssize_t q = pos + 1;
        for (; q < n; q++) {  /* next position holding a good packet with a believable stamp */
            if (q + 8 < n && (data[q + 8] == MARKER_V1 || data[q + 8] == MARKER_V2)) {
                int64_t stamp = masked_stamp(data, q);
                int plausible = last >= 0 ? distance(stamp, last) <= window_us : (min_us <= stamp && stamp <= max_us);
                Py_ssize_t total2;
                if (plausible && entry(L, q, &total2) == 0) {
                    found = 1;
                    break;
                }
            }
        }
        if (spans >= span_cap) return -1;
        span_start[spans] = pos;
        span_len[spans] = q - pos;
        span_kind[spans++] = (!found && first_code == -3) ? 2 : (first_code == -2 || first_code == 1) ? 1 : 0;
        pos = q;
    }
    *count_out = count;
    *spans_out = spans;
    return 0;
}

static PyObject *
frame(PyObject *self, PyObject *args)
{
    PyObject *o_data, *o_crc, *o_starts, *o_status, *o_sstart, *o_slen, *o_skind;
    int64_t min_us, max_us, window_us;
    if (!PyArg_ParseTuple(args, "OOLLLOOOOO", &o_data, &o_crc, &min_us, &max_us, &window_us, &o_starts, &o_status,
                          &o_sstart, &o_slen, &o_skind)) {
        return NULL;
    }
    Py_buffer v[7];
    int got = 0, rc = -2;
    Py_ssize_t count = 0, spans = 0;
    fl_arg spec[] = {
        {o_data, K_U8, 1, 0, "data"}, {o_crc, "h", 2, 0, "crc_extra"}, {o_starts, K_I64, 8, 1, "starts"},
        {o_status, K_I8, 1, 1, "status"}, {o_sstart, K_I64, 8, 1, "span_start"}, {o_slen, K_I64, 8, 1, "span_len"},
        {o_skind, K_I8, 1, 1, "span_kind"},
    };
    if (fl_borrow(spec, sizeof(spec) / sizeof(spec[0]), v + got) < 0) {
        goto done;
    }
    got += (int)(sizeof(spec) / sizeof(spec[0]));
    Log L = {v[0].buf, fl_len(&v[0]), v[1].buf, fl_len(&v[1])};
    Py_ssize_t cap = fl_len(&v[2]), span_cap = fl_len(&v[4]);
    if (fl_len(&v[3]) != cap || fl_len(&v[5]) != span_cap || fl_len(&v[6]) != span_cap) {
        PyErr_SetString(PyExc_ValueError, "frame: inconsistent output sizes");
        goto done;
    }
    Py_BEGIN_ALLOW_THREADS
    rc = walk(&L, min_us, max_us, window_us, v[2].buf, v[3].buf, cap, v[4].buf, v[5].buf, v[6].buf, span_cap,
              &count, &spans);
    Py_END_ALLOW_THREADS
    if (rc < 0) {
        PyErr_SetString(PyExc_ValueError, "frame: outputs too small");
    }
done:
    fl_release(v, (size_t)got);
    return rc < 0 ? NULL : Py_BuildValue("nn", count, spans);
}

static PyObject *
fields(PyObject *self, PyObject *args)
{
    PyObject *o_data, *o_starts, *o_v2, *o_len, *o_sys, *o_comp, *o_id, *o_stamp;
    if (!PyArg_ParseTuple(args, "OOOOOOOO", &o_data, &o_starts, &o_v2, &o_len, &o_sys, &o_comp, &o_id, &o_stamp)) {
        return NULL;
    }
    Py_buffer v[8];
    int got = 0, ok = 0;
    fl_arg spec[] = {
        {o_data, K_U8, 1, 0, "data"}, {o_starts, K_I64, 8, 0, "starts"}, {o_v2, K_BOOL, 1, 1, "version2"},
        {o_len, K_I64, 8, 1, "length"}, {o_sys, K_U8, 1, 1, "sysid"}, {o_comp, K_U8, 1, 1, "compid"},
        {o_id, K_I64, 8, 1, "msgid"}, {o_stamp, K_U64, 8, 1, "stamp"},
    };
    if (fl_borrow(spec, sizeof(spec) / sizeof(spec[0]), v + got) < 0) {
        goto done;
    }
    got += (int)(sizeof(spec) / sizeof(spec[0]));
    const uint8_t *data = v[0].buf;
    const int64_t *starts = v[1].buf;
    Py_ssize_t n = fl_len(&v[0]), m = fl_len(&v[1]);
    for (int k = 2; k < 8; k++) {
        if (fl_len(&v[k]) != m) {
            PyErr_SetString(PyExc_ValueError, "fields: one output entry per start needed");
            goto done;
        }
    }
    for (Py_ssize_t i = 0; i < m; i++) {  /* every entry holds at least a full v1 header */
        if (starts[i] < 0 || starts[i] + 8 + 6 > n) {
            PyErr_SetString(PyExc_ValueError, "fields: a start without a packet header");
            goto done;
        }
    }
    uint8_t *v2 = v[2].buf, *sys = v[4].buf, *comp = v[5].buf;
    int64_t *len = v[3].buf, *ids = v[6].buf;
    uint64_t *stamp = v[7].buf;
    for (Py_ssize_t i = 0; i < m; i++) {
        const uint8_t *p = data + starts[i] + 8;
        int is2 = p[0] == MARKER_V2 && starts[i] + 8 + 10 <= n;
        v2[i] = (uint8_t)is2;
        len[i] = p[1];
        sys[i] = is2 ? p[5] : p[3];
        comp[i] = is2 ? p[6] : p[4];
        ids[i] = is2 ? ((int64_t)p[7] | ((int64_t)p[8] << 8) | ((int64_t)p[9] << 16)) : (int64_t)p[5];
        stamp[i] = stamp_at(data, starts[i]);
    }
    ok = 1;
done:
    fl_release(v, (size_t)got);
    if (!ok) {
        return NULL;
    }
    Py_RETURN_NONE;
}

/* order lists the entries with keep[i] grouped by id (ids in [0, top)), each group in file
 * order; counts[id] how many. Returns the number of entries ordered. */
static PyObject *
order_by_id(PyObject *self, PyObject *args)
{
    PyObject *o_id, *o_keep, *o_order, *o_counts;
    if (!PyArg_ParseTuple(args, "OOOO", &o_id, &o_keep, &o_order, &o_counts)) {
        return NULL;
    }
    Py_buffer v[4];
    int got = 0;
    Py_ssize_t kept = -1;
    {
        fl_arg spec[] = {
            {o_id, K_I64, 8, 0, "msgid"},
            {o_keep, K_BOOL, 1, 0, "keep"},
            {o_order, K_I64, 8, 1, "order"},
            {o_counts, K_I64, 8, 1, "counts"},
        };
        if (fl_borrow(spec, 4, v + got) < 0) {
            goto done;
        }
        got += 4;
    }
    const int64_t *ids = v[0].buf;
    const uint8_t *keep = v[1].buf;
    int64_t *order = v[2].buf, *counts = v[3].buf;
    Py_ssize_t m = fl_len(&v[0]), top = fl_len(&v[3]);
    if (fl_len(&v[1]) != m || fl_len(&v[2]) != m) {
        PyErr_SetString(PyExc_ValueError, "order_by_id: inconsistent sizes");
        goto done;
    }
    for (Py_ssize_t i = 0; i < m; i++) {
        if (keep[i] && (ids[i] < 0 || ids[i] >= top)) {
            PyErr_SetString(PyExc_ValueError, "order_by_id: an id beyond the counts array");
            goto done;
        }
    }
    int64_t *next = malloc((top > 0 ? (size_t)top : 1) * sizeof(int64_t));
    if (next == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    memset(counts, 0, (size_t)top * sizeof(int64_t));
    for (Py_ssize_t i = 0; i < m; i++) {
        if (keep[i]) {
            counts[ids[i]]++;
        }
    }
    int64_t run = 0;
    for (Py_ssize_t t = 0; t < top; t++) {
        next[t] = run;
        run += counts[t];
    }
    for (Py_ssize_t i = 0; i < m; i++) {
        if (keep[i]) {
            order[next[ids[i]]++] = i;
        }
    }
    free(next);
    kept = run;
done:
    fl_release(v, (size_t)got);
    return kept < 0 ? NULL : PyLong_FromSsize_t(kept);
}

/* Copy the payload of every entry i whose message id has a group (group_of_id[msgid[i]] >= 0) as
 * the next row of its group's run: rows of size[g] bytes (the payload's length[i] bytes, then
 * zeros) from out[base[g]] on. One pass over the entries in file order: the file is read
 * sequentially, and each group's run is written sequentially. */
static PyObject *
gather(PyObject *self, PyObject *args)
{
    PyObject *o_data, *o_payload, *o_len, *o_id, *o_group, *o_size, *o_base, *o_out;
    if (!PyArg_ParseTuple(args, "OOOOOOOO", &o_data, &o_payload, &o_len, &o_id, &o_group, &o_size, &o_base,
                          &o_out)) {
        return NULL;
    }
    Py_buffer v[8];
    int got = 0, ok = 0;
    fl_arg spec[] = {
        {o_data, K_U8, 1, 0, "data"}, {o_payload, K_I64, 8, 0, "payload"}, {o_len, K_I64, 8, 0, "length"},
        {o_id, K_I64, 8, 0, "msgid"}, {o_group, K_I64, 8, 0, "group_of_id"}, {o_size, K_I64, 8, 0, "size"},
        {o_base, K_I64, 8, 1, "base"}, {o_out, K_U8, 1, 1, "out"},
    };
    if (fl_borrow(spec, sizeof(spec) / sizeof(spec[0]), v + got) < 0) {
        goto done;
    }
    got += (int)(sizeof(spec) / sizeof(spec[0]));
    const uint8_t *data = v[0].buf;
    const int64_t *payload = v[1].buf, *length = v[2].buf, *ids = v[3].buf, *group_of = v[4].buf, *size = v[5].buf;
    int64_t *cursor = v[6].buf;  /* base[g], advanced row by row */
    uint8_t *out = v[7].buf;
    Py_ssize_t n = fl_len(&v[0]), entries = fl_len(&v[1]), top = fl_len(&v[4]), groups = fl_len(&v[5]);
    Py_ssize_t nout = fl_len(&v[7]);
    if (fl_len(&v[2]) != entries || fl_len(&v[3]) != entries || fl_len(&v[6]) != groups) {
        PyErr_SetString(PyExc_ValueError, "gather: inconsistent sizes");
        goto done;
    }
    int bad = 0;
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t i = 0; i < entries; i++) {
        int64_t id = ids[i];
        int64_t g = (id >= 0 && id < top) ? group_of[id] : -1;
        if (g < 0) {
            continue;
        }
        int64_t w = g < groups ? size[g] : -1;
        int64_t take = length[i] < w ? length[i] : w;
        if (w < 0 || take < 0 || payload[i] < 0 || payload[i] + take > n || cursor[g] < 0 || cursor[g] + w > nout) {
            bad = 1;
            break;
        }
        uint8_t *row = out + cursor[g];
        memcpy(row, data + payload[i], (size_t)take);
        memset(row + take, 0, (size_t)(w - take));
        cursor[g] += w;
    }
    Py_END_ALLOW_THREADS
    if (bad) {
        PyErr_SetString(PyExc_ValueError, "gather: an entry outside the data or its group's run");
        goto done;
    }
    ok = 1;
done:
    fl_release(v, (size_t)got);
    if (!ok) {
        return NULL;
    }
    Py_RETURN_NONE;
}

static PyMethodDef methods[] = {
    {"frame", frame, METH_VARARGS,
     "frame(data, crc_extra, min_us, max_us, window_us, starts, status, span_start, span_len, span_kind) "
     "-> (entries, spans)"},
    {"fields", fields, METH_VARARGS, "fields(data, starts, version2, length, sysid, compid, msgid, stamp)"},
    {"order_by_id", order_by_id, METH_VARARGS, "order_by_id(msgid, keep, order, counts) -> entries ordered"},
    {"gather", gather, METH_VARARGS, "gather(data, payload, length, msgid, group_of_id, size, base, out)"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_tlogframe", "Compiled kernels of the MAVLink telemetry-log reader.", -1, methods,
};

PyMODINIT_FUNC
PyInit__tlogframe(void)
{
    init_x25();
    return PyModule_Create(&module);
}
