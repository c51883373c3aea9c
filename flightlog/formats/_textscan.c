/* Compiled kernels of the text DataFlash reader: flightlog.formats._textscan.
 *
 * flightlog.formats.text_kernels wraps these kernels (its docstrings are the specification) and
 * allocates the arrays. Numbers are converted only where the
 * result is provably the double (or integer) Python's float() / int() gives:
 *
 *  - a float field [+-]digits[.digits][(e|E)[+-]digits] when its digits form an integer
 *    m <= 2**53 and its decimal exponent k lies in [-22, 22]: then m and 10**k are exact doubles
 *    and m * 10**k (or m / 10**-k) is one correctly rounded IEEE operation (Clinger's fast path).
 *    Zero with any exponent is taken too, signed;
 *  - an integer field [+-]digits with at most 17 significant digits (it fits in int64).
 *
 * Everything else is flagged, and Python converts those few fields itself. Build flags keep
 * IEEE semantics (no fast-math, no contraction into fused multiply-adds). */
#include "_native_buffers.h"

#include <stdlib.h>

#define MAX_EXACT (((int64_t)1) << 53)
#define MAX_DIGITS 17

static const double POW10[23] = {
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11,
    1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
};

/* what bytes.rstrip() strips: ASCII space, tab, LF, VT, FF, CR */
static inline int
is_space(uint8_t c)
{
    return c == 32 || (c >= 9 && c <= 13);
}

/* ------------------------------------------------------------------ scan_lines */
/* The high bit of each byte of w that is a comma (0x2C), and no other bit: exact per byte (no
 * borrow between bytes), so the set bits give the commas' positions. Bytes are in memory order
 * on a little-endian machine; on a big-endian one the word is byte-swapped first. */
static inline uint64_t
comma_bytes(uint64_t w)
{
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ == __ORDER_BIG_ENDIAN__
    w = __builtin_bswap64(w);
#endif
    const uint64_t low7 = 0x7F7F7F7F7F7F7F7FULL;
    uint64_t x = w ^ 0x2C2C2C2C2C2C2C2CULL;  /* comma bytes become zero */
    uint64_t t = (x & low7) + low7;          /* high bit set where the low 7 bits are not zero */
    return ~(t | x | low7);                  /* high bit set where the whole byte is zero */
}

static Py_ssize_t
scan(const uint8_t *buf, Py_ssize_t n, Py_ssize_t start, int comma_space, Py_ssize_t nlines, int64_t *table,
     uint64_t *keys, uint8_t *high, uint8_t *lone, int64_t *dpos, Py_ssize_t dcap)
{
    int64_t *t_start = table, *t_end = table + nlines, *t_strip = table + 2 * nlines;
    int64_t *t_first = table + 3 * nlines, *t_count = table + 4 * nlines, *t_name = table + 5 * nlines;
    const int64_t dlen = comma_space ? 2 : 1;
    Py_ssize_t d = 0, s = start;
    for (Py_ssize_t line = 0; line < nlines; line++) {
        Py_ssize_t first = d, e = s;
        uint8_t hi = 0;
        const uint8_t *nl = s < n ? memchr(buf + s, '\n', (size_t)(n - s)) : NULL;
        Py_ssize_t stop = nl ? (Py_ssize_t)(nl - buf) : n;
        /* high bytes and delimiters (some may lie in the tail), eight bytes at a time: most
         * bytes are no comma, and a word tells at once where its commas are */
        uint64_t high_bits = 0;
        for (e = s; e + 8 <= stop; e += 8) {
            uint64_t w;
            memcpy(&w, buf + e, 8);
            high_bits |= w;
            uint64_t commas = comma_bytes(w);
            while (commas) {
                Py_ssize_t at = e + (__builtin_ctzll(commas) >> 3);
                commas &= commas - 1;
                if ((!comma_space || (at + 1 < n && buf[at + 1] == 32)) && d < dcap) {
                    dpos[d++] = at;
                }
            }
        }
        hi = (high_bits & 0x8080808080808080ULL) ? 0x80 : 0;
        for (; e < stop; e++) {
            uint8_t c = buf[e];
            hi |= c;
            if (c == 44 && (!comma_space || (e + 1 < n && buf[e + 1] == 32)) && d < dcap) {
                dpos[d++] = e;
            }
        }
        Py_ssize_t t = e;
        while (t > s && is_space(buf[t - 1])) {
            t--;
        }
        while (d > first && dpos[d - 1] + dlen > t) {  /* delimiters in the stripped tail */
            d--;
        }
        t_start[line] = s;
        t_end[line] = e;
        t_strip[line] = t;
        t_first[line] = first;
        Py_ssize_t count = d - first;
        t_count[line] = count;
        high[line] = (hi & 0x80) != 0;
        t_name[line] = 0;  /* every entry is written: the outputs need no zeroing */
        keys[line] = 0;
        if (count > 0) {
            int64_t name_len = dpos[first] - s;
            t_name[line] = name_len;
            uint64_t key = 0;
            for (int k = 0; k < 8; k++) {
                key = (key << 8) | (k < name_len ? (uint64_t)buf[s + k] : 0);
            }
            keys[line] = key;
        }
        lone[line] = comma_space && count == 4 && t - s >= 3 && buf[t - 3] == 44 && buf[t - 2] == 32
                     && buf[t - 1] == 44;
        s = e + 1;
    }
    return d;
}

static PyObject *
scan_lines(PyObject *self, PyObject *args)
{
    PyObject *o_buf, *o_table, *o_keys, *o_high, *o_lone, *o_dpos;
    Py_ssize_t start;
    int comma_space;
    if (!PyArg_ParseTuple(args, "OnpOOOOO", &o_buf, &start, &comma_space, &o_table, &o_keys, &o_high, &o_lone,
                          &o_dpos)) {
        return NULL;
    }
    Py_buffer v[6];
    int got = 0;
    Py_ssize_t d = -1;
    {
        fl_arg spec[] = {
            {o_buf, K_U8, 1, 0, "buf"},
            {o_table, K_I64, 8, 1, "table"},
            {o_keys, K_U64, 8, 1, "keys"},
            {o_high, K_BOOL, 1, 1, "high"},
            {o_lone, K_BOOL, 1, 1, "lone"},
            {o_dpos, K_I64, 8, 1, "dpos"},
        };
        if (fl_borrow(spec, 6, v + got) < 0) {
            goto done;
        }
        got += 6;
    }
    Py_ssize_t n = fl_len(&v[0]), nlines = fl_len(&v[2]);
    if (fl_len(&v[1]) != 6 * nlines || fl_len(&v[3]) != nlines || fl_len(&v[4]) != nlines || start < 0
        || start > n) {
        PyErr_SetString(PyExc_ValueError, "scan_lines: inconsistent array sizes");
        goto done;
    }
    Py_BEGIN_ALLOW_THREADS
    d = scan(v[0].buf, n, start, comma_space, nlines, v[1].buf, v[2].buf, v[3].buf, v[4].buf, v[5].buf,
             fl_len(&v[5]));
    Py_END_ALLOW_THREADS
done:
    fl_release(v, (size_t)got);
    return d < 0 ? NULL : PyLong_FromSsize_t(d);
}

/* newline and comma bytes of buf[start:], in one pass (sizes the outputs of scan_lines) */
static PyObject *
count_bytes(PyObject *self, PyObject *args)
{
    PyObject *o_buf;
    Py_ssize_t start;
    if (!PyArg_ParseTuple(args, "On", &o_buf, &start)) {
        return NULL;
    }
    Py_buffer v;
    if (fl_get_buffer(o_buf, &v, K_U8, 1, 0, "buf") < 0) {
        return NULL;
    }
    const uint8_t *buf = v.buf;
    Py_ssize_t n = v.len;
    uint64_t newlines = 0, commas = 0;
    if (start < 0) {
        start = 0;
    }
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t i = start; i < n; i++) {  /* branch-free: the compiler vectorises it */
        newlines += buf[i] == 10;
        commas += buf[i] == 44;
    }
    Py_END_ALLOW_THREADS
    PyBuffer_Release(&v);
    return Py_BuildValue("KK", (unsigned long long)newlines, (unsigned long long)commas);
}

/* ------------------------------------------------------------------ values */
typedef struct {
    const int64_t *dpos, *table;
    const uint8_t *lone;
    Py_ssize_t nlines, ndpos;
    int64_t dlen;
} Lines;

/* (start, stop) of value j of line number `line` */
static inline void
bounds(const Lines *L, Py_ssize_t line, int64_t j, int64_t *start, int64_t *stop)
{
    const int64_t *table = L->table;
    int64_t end = table[2 * L->nlines + line];
    if (L->lone[line] && j >= 3) {  /* pymavlink's "empty structure" fix-up: two empty values */
        *start = end;
        *stop = end;
        return;
    }
    int64_t first = table[3 * L->nlines + line];
    *stop = j + 1 < table[4 * L->nlines + line] ? L->dpos[first + j + 1] : end;
    *start = L->dpos[first + j] + L->dlen;
}

/* position after an optional sign; *negative set when it is '-' */
static inline int64_t
sign(const uint8_t *buf, int64_t pos, int64_t stop, int *negative)
{
    *negative = 0;
    if (pos < stop && (buf[pos] == 43 || buf[pos] == 45)) {
        *negative = buf[pos] == 45;
        return pos + 1;
    }
    return pos;
}

/* the exponent digits [+-]digits filling buf[pos:stop]; 0 when not that */
static inline int
exponent_of(const uint8_t *buf, int64_t pos, int64_t stop, int64_t *out)
{
    int negative;
    pos = sign(buf, pos, stop, &negative);
    if (pos == stop) {
        return 0;
    }
    int64_t value = 0;
    for (; pos < stop; pos++) {
        uint8_t c = buf[pos];
        if (c < 48 || c > 57 || value > 9999) {
            return 0;
        }
        value = value * 10 + (c - 48);
    }
    *out = negative ? -value : value;
    return 1;
}

static inline int
is_digit(uint8_t c)
{
    return (uint8_t)(c - 48) < 10;
}

/* The value of the float field buf[pos:stop]; *exact 0 when Python must convert it.
 * In separate loops for the leading zeros, the
 * whole digits and the fraction digits (the one-loop form tests more per byte). */
static inline double
one_float(const uint8_t *buf, int64_t pos, int64_t stop, int *exact)
{
    int negative;
    pos = sign(buf, pos, stop, &negative);
    const int64_t digits_from = pos;
    uint64_t whole = 0;
    int64_t exponent = 0, significant = 0;
    *exact = 0;
    while (pos < stop && buf[pos] == 48) {  /* leading zeros: no significant digit yet */
        pos++;
    }
    int64_t sig_from = pos;
    while (pos < stop && is_digit(buf[pos])) {
        whole = whole * 10 + (uint64_t)(buf[pos] - 48);
        pos++;
    }
    significant = pos - sig_from;
    int64_t seen = pos - digits_from;
    if (pos < stop && buf[pos] == 46) {  /* "." */
        pos++;
        const int64_t frac_from = pos;
        if (significant == 0) {
            while (pos < stop && buf[pos] == 48) {
                pos++;
            }
        }
        sig_from = pos;
        while (pos < stop && is_digit(buf[pos])) {
            whole = whole * 10 + (uint64_t)(buf[pos] - 48);
            pos++;
        }
        significant += pos - sig_from;
        exponent = -(pos - frac_from);
        seen += pos - frac_from;
    }
    if (significant > MAX_DIGITS || seen == 0) {
        return 0.0;
    }
    if (pos < stop) {
        int64_t power;
        if ((buf[pos] != 101 && buf[pos] != 69) || !exponent_of(buf, pos + 1, stop, &power)) {
            return 0.0;
        }
        exponent += power;
    }
    *exact = 1;
    if (whole == 0) {
        return negative ? -0.0 : 0.0;
    }
    if (whole > (uint64_t)MAX_EXACT || exponent < -22 || exponent > 22) {
        *exact = 0;
        return 0.0;
    }
    double value = exponent >= 0 ? (double)whole * POW10[exponent] : (double)whole / POW10[-exponent];
    return negative ? -value : value;
}

/* the value of the integer field buf[pos:stop]; *plain 0 when Python must convert it */
static inline int64_t
one_int(const uint8_t *buf, int64_t pos, int64_t stop, int *plain)
{
    int negative;
    pos = sign(buf, pos, stop, &negative);
    *plain = 0;
    if (pos == stop) {
        return 0;
    }
    const int64_t digits_from = pos;
    while (pos < stop && buf[pos] == 48) {
        pos++;
    }
    const int64_t sig_from = pos;
    uint64_t value = 0;
    while (pos < stop && is_digit(buf[pos])) {
        value = value * 10 + (uint64_t)(buf[pos] - 48);
        pos++;
    }
    if (pos != stop || pos - sig_from > MAX_DIGITS || pos == digits_from) {
        return 0;
    }
    *plain = 1;
    return negative ? -(int64_t)value : (int64_t)value;
}

/* borrow (dpos, table, lone) and describe them; `got` counts the buffers taken */
static int
get_lines(PyObject *o_dpos, PyObject *o_table, PyObject *o_lone, int64_t dlen, Py_buffer *v, int *got, Lines *L)
{
    fl_arg spec[] = {{o_dpos, K_I64, 8, 0, "dpos"}, {o_table, K_I64, 8, 0, "table"}, {o_lone, K_BOOL, 1, 0, "lone"}};
    if (fl_borrow(spec, 3, v + *got) < 0) {
        return -1;
    }
    *got += 3;
    L->dpos = v[*got - 3].buf;
    L->ndpos = fl_len(&v[*got - 3]);
    L->table = v[*got - 2].buf;
    L->lone = v[*got - 1].buf;
    L->nlines = fl_len(&v[*got - 1]);
    L->dlen = dlen;
    if (fl_len(&v[*got - 2]) != 6 * L->nlines) {
        PyErr_SetString(PyExc_ValueError, "table and lone disagree on the number of lines");
        return -1;
    }
    return 0;
}

/* lines[i] must be a line number whose value j exists (or a lone line) */
static int
check_lines(const Lines *L, const int64_t *lines, Py_ssize_t n, int64_t j)
{
    for (Py_ssize_t i = 0; i < n; i++) {
        int64_t line = lines[i];
        if (line < 0 || line >= L->nlines || j < 0) {
            return -1;
        }
        if (!(L->lone[line] && j >= 3) && j >= L->table[4 * L->nlines + line]) {
            return -1;
        }
    }
    return 0;
}

static PyObject *
column_bounds(PyObject *self, PyObject *args)
{
    PyObject *o_dpos, *o_table, *o_lone, *o_lines, *o_starts, *o_stops;
    int64_t dlen, j;
    if (!PyArg_ParseTuple(args, "OOOOLLOO", &o_dpos, &o_table, &o_lone, &o_lines, &dlen, &j, &o_starts,
                          &o_stops)) {
        return NULL;
    }
    Py_buffer v[6];
    int got = 0, ok = 0;
    Lines L;
    if (get_lines(o_dpos, o_table, o_lone, dlen, v, &got, &L) < 0) goto done;
    {
        fl_arg spec[] = {
            {o_lines, K_I64, 8, 0, "lines"},
            {o_starts, K_I64, 8, 1, "starts"},
            {o_stops, K_I64, 8, 1, "stops"},
        };
        if (fl_borrow(spec, 3, v + got) < 0) {
            goto done;
        }
        got += 3;
    }
    const int64_t *lines = v[3].buf;
    int64_t *starts = v[4].buf, *stops = v[5].buf;
    Py_ssize_t n = fl_len(&v[3]);
    if (fl_len(&v[4]) != n || fl_len(&v[5]) != n || check_lines(&L, lines, n, j) < 0) {
        PyErr_SetString(PyExc_ValueError, "column_bounds: a line without that value, or mismatched sizes");
        goto done;
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        bounds(&L, lines[i], j, &starts[i], &stops[i]);
    }
    ok = 1;
done:
    fl_release(v, (size_t)got);
    if (!ok) {
        return NULL;
    }
    Py_RETURN_NONE;
}

static PyObject *
column_ok(PyObject *self, PyObject *args)
{
    PyObject *o_buf, *o_dpos, *o_table, *o_lone, *o_lines, *o_out;
    int64_t dlen, j;
    int kind;
    if (!PyArg_ParseTuple(args, "OOOOOLLiO", &o_buf, &o_dpos, &o_table, &o_lone, &o_lines, &dlen, &j, &kind,
                          &o_out)) {
        return NULL;
    }
    Py_buffer v[6];
    int got = 0, ok = 0;
    Lines L;
    {
        fl_arg spec[] = {
            {o_buf, K_U8, 1, 0, "buf"},
        };
        if (fl_borrow(spec, 1, v + got) < 0) {
            goto done;
        }
        got += 1;
    }
    if (get_lines(o_dpos, o_table, o_lone, dlen, v, &got, &L) < 0) goto done;
    {
        fl_arg spec[] = {
            {o_lines, K_I64, 8, 0, "lines"},
            {o_out, K_BOOL, 1, 1, "out"},
        };
        if (fl_borrow(spec, 2, v + got) < 0) {
            goto done;
        }
        got += 2;
    }
    const uint8_t *buf = v[0].buf;
    const int64_t *lines = v[4].buf;
    uint8_t *out = v[5].buf;
    Py_ssize_t n = fl_len(&v[4]);
    if (fl_len(&v[5]) != n || check_lines(&L, lines, n, j) < 0) {
        PyErr_SetString(PyExc_ValueError, "column_ok: a line without that value, or mismatched sizes");
        goto done;
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        int64_t a, b;
        int good;
        bounds(&L, lines[i], j, &a, &b);
        if (kind == 1) {
            (void)one_int(buf, a, b, &good);
        } else {
            (void)one_float(buf, a, b, &good);
        }
        out[i] = (uint8_t)good;
    }
    ok = 1;
done:
    fl_release(v, (size_t)got);
    if (!ok) {
        return NULL;
    }
    Py_RETURN_NONE;
}

/* ------------------------------------------------------------------ parse_numbers */
static PyObject *
parse_numbers(PyObject *self, PyObject *args)
{
    PyObject *o_buf, *o_dpos, *o_table, *o_lone, *o_group, *o_row, *o_layout, *o_kinds, *o_slots, *o_ints,
        *o_floats, *o_fail;
    int64_t dlen;
    if (!PyArg_ParseTuple(args, "OOOOLOOOOOOOO", &o_buf, &o_dpos, &o_table, &o_lone, &dlen, &o_group, &o_row,
                          &o_layout, &o_kinds, &o_slots, &o_ints, &o_floats, &o_fail)) {
        return NULL;
    }
    Py_buffer v[12];
    int got = 0, ok = 0;
    Lines L;
    {
        fl_arg spec[] = {
            {o_buf, K_U8, 1, 0, "buf"},
        };
        if (fl_borrow(spec, 1, v + got) < 0) {
            goto done;
        }
        got += 1;
    }
    if (get_lines(o_dpos, o_table, o_lone, dlen, v, &got, &L) < 0) goto done;
    fl_arg spec[] = {
        {o_group, K_I64, 8, 0, "group_of"}, {o_row, K_I64, 8, 0, "row_of"}, {o_layout, K_I64, 8, 0, "layout"},
        {o_kinds, K_I8, 1, 0, "kinds"}, {o_slots, K_I64, 8, 0, "slots"}, {o_ints, K_I64, 8, 1, "ints"},
        {o_floats, K_F64, 8, 1, "floats"}, {o_fail, K_I64, 8, 1, "failures"},
    };
    if (fl_borrow(spec, sizeof(spec) / sizeof(spec[0]), v + got) < 0) {
        goto done;
    }
    got += (int)(sizeof(spec) / sizeof(spec[0]));
    const uint8_t *buf = v[0].buf;
    const int64_t *group_of = v[4].buf, *row_of = v[5].buf, *layout = v[6].buf, *slots = v[8].buf;
    const int8_t *kinds = v[7].buf;
    int64_t *ints = v[9].buf, *failures = v[11].buf;
    double *floats = v[10].buf;
    Py_ssize_t nlines = fl_len(&v[4]), ngroups = fl_len(&v[6]) / 2, nvalues = fl_len(&v[7]);
    Py_ssize_t nints = fl_len(&v[9]), nfloats = fl_len(&v[10]);
    if (nlines != L.nlines || fl_len(&v[5]) != nlines || fl_len(&v[8]) != nvalues || fl_len(&v[11]) != nvalues) {
        PyErr_SetString(PyExc_ValueError, "parse_numbers: inconsistent array sizes");
        goto done;
    }
    /* every index the loop will use, checked once */
    for (Py_ssize_t line = 0; line < nlines; line++) {
        int64_t g = group_of[line];
        if (g < 0) {
            continue;
        }
        int64_t base = g < ngroups ? layout[2 * g] : -1, width = g < ngroups ? layout[2 * g + 1] : -1;
        int64_t line64 = line;
        if (base < 0 || width < 0 || base + width > nvalues || row_of[line] < 0
            || (width > 0 && check_lines(&L, &line64, 1, width - 1) < 0)) {
            PyErr_SetString(PyExc_ValueError, "parse_numbers: a line outside its group's layout");
            goto done;
        }
    }
    for (Py_ssize_t k = 0; k < nvalues; k++) {
        if (kinds[k] != 0 && slots[k] < 0) {
            PyErr_SetString(PyExc_ValueError, "parse_numbers: negative slot");
            goto done;
        }
    }
    int overflow = 0;
    Py_BEGIN_ALLOW_THREADS
    for (Py_ssize_t line = 0; line < nlines && !overflow; line++) {
        int64_t g = group_of[line];
        if (g < 0) {
            continue;
        }
        int64_t r = row_of[line], base = layout[2 * g], width = layout[2 * g + 1];
        for (int64_t j = 0; j < width; j++) {
            int8_t kind = kinds[base + j];
            if (kind == 0) {
                continue;
            }
            int64_t a, b, at = slots[base + j] + r;
            int good;
            bounds(&L, line, j, &a, &b);
            if (kind == 1) {
                if (at >= nints) { overflow = 1; break; }
                ints[at] = one_int(buf, a, b, &good);
            } else {
                if (at >= nfloats) { overflow = 1; break; }
                floats[at] = one_float(buf, a, b, &good);
            }
            if (!good) {
                failures[base + j] += 1;
            }
        }
    }
    Py_END_ALLOW_THREADS
    if (overflow) {
        PyErr_SetString(PyExc_ValueError, "parse_numbers: a value slot beyond its output array");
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

/* ------------------------------------------------------------------ group_keys */
static inline uint64_t
mix64(uint64_t x)  /* a 64-bit finaliser (splitmix64): spreads the name bytes over the table */
{
    x ^= x >> 30;
    x *= 0xbf58476d1ce4e5b9ULL;
    x ^= x >> 27;
    x *= 0x94d049bb133111ebULL;
    return x ^ (x >> 31);
}

/* Group equal keys: firsts[d] is where distinct key d first occurs (d in order of first
 * occurrence), counts[d] how often it occurs, and order lists the positions of key 0, then of
 * key 1, ..., each ascending. Returns the number of distinct keys, or -1 when out of memory. */
static Py_ssize_t
group(const uint64_t *keys, Py_ssize_t n, int64_t *order, int64_t *firsts, int64_t *counts)
{
    size_t cap = 64;
    int64_t *slots = malloc(cap * sizeof(int64_t));
    int32_t *codes = malloc((n > 0 ? (size_t)n : 1) * sizeof(int32_t));
    if (slots == NULL || codes == NULL) {
        free(slots);
        free(codes);
        return -1;
    }
    for (size_t k = 0; k < cap; k++) {
        slots[k] = -1;
    }
    Py_ssize_t distinct = 0;
    for (Py_ssize_t i = 0; i < n; i++) {
        uint64_t key = keys[i];
        size_t at = (size_t)mix64(key) & (cap - 1);
        while (slots[at] >= 0 && keys[firsts[slots[at]]] != key) {
            at = (at + 1) & (cap - 1);
        }
        if (slots[at] < 0) {
            slots[at] = distinct;
            firsts[distinct] = i;
            counts[distinct] = 0;
            distinct++;
            if ((size_t)distinct * 2 > cap) {  /* keep the table at most half full */
                size_t bigger = cap * 2;
                int64_t *grown = malloc(bigger * sizeof(int64_t));
                if (grown == NULL) {
                    free(slots);
                    free(codes);
                    return -1;
                }
                for (size_t k = 0; k < bigger; k++) {
                    grown[k] = -1;
                }
                for (Py_ssize_t d = 0; d < distinct; d++) {
                    size_t b = (size_t)mix64(keys[firsts[d]]) & (bigger - 1);
                    while (grown[b] >= 0) {
                        b = (b + 1) & (bigger - 1);
                    }
                    grown[b] = d;
                }
                free(slots);
                slots = grown;
                cap = bigger;
                at = 0;  /* not used again for this key */
                codes[i] = (int32_t)(distinct - 1);
                counts[distinct - 1]++;
                continue;
            }
        }
        codes[i] = (int32_t)slots[at];
        counts[slots[at]]++;
    }
    free(slots);
    /* counting sort by code, stable: counts become the start of each key's run */
    int64_t run = 0;
    for (Py_ssize_t d = 0; d < distinct; d++) {
        int64_t c = counts[d];
        counts[d] = run;
        run += c;
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        order[counts[codes[i]]++] = i;
    }
    /* counts[d] now ends run d: turn them back into counts */
    for (Py_ssize_t d = distinct - 1; d > 0; d--) {
        counts[d] -= counts[d - 1];
    }
    free(codes);
    return distinct;
}

static PyObject *
group_keys(PyObject *self, PyObject *args)
{
    PyObject *o_keys, *o_order, *o_firsts, *o_counts;
    if (!PyArg_ParseTuple(args, "OOOO", &o_keys, &o_order, &o_firsts, &o_counts)) {
        return NULL;
    }
    Py_buffer v[4];
    int got = 0;
    Py_ssize_t distinct = -2;
    {
        fl_arg spec[] = {
            {o_keys, K_U64, 8, 0, "keys"},
            {o_order, K_I64, 8, 1, "order"},
            {o_firsts, K_I64, 8, 1, "firsts"},
            {o_counts, K_I64, 8, 1, "counts"},
        };
        if (fl_borrow(spec, 4, v + got) < 0) {
            goto done;
        }
        got += 4;
    }
    Py_ssize_t n = fl_len(&v[0]);
    if (fl_len(&v[1]) != n || fl_len(&v[2]) < n || fl_len(&v[3]) < n) {
        PyErr_SetString(PyExc_ValueError, "group_keys: outputs must hold one entry per key");
        goto done;
    }
    Py_BEGIN_ALLOW_THREADS
    distinct = group(v[0].buf, n, v[1].buf, v[2].buf, v[3].buf);
    Py_END_ALLOW_THREADS
    if (distinct == -1) {
        PyErr_NoMemory();
    }
done:
    fl_release(v, (size_t)got);
    return distinct < 0 ? NULL : PyLong_FromSsize_t(distinct);
}

static PyMethodDef methods[] = {
    {"group_keys", group_keys, METH_VARARGS,
     "group_keys(keys, order, firsts, counts) -> distinct keys (positions grouped by key, stable)"},
    {"count_bytes", count_bytes, METH_VARARGS, "count_bytes(buf, start) -> (newlines, commas) in buf[start:]"},
    {"scan_lines", scan_lines, METH_VARARGS,
     "scan_lines(buf, start, comma_space, table, keys, high, lone, dpos) -> delimiters found"},
    {"column_bounds", column_bounds, METH_VARARGS,
     "column_bounds(dpos, table, lone, lines, dlen, j, starts, stops) fills starts/stops"},
    {"column_ok", column_ok, METH_VARARGS, "column_ok(buf, dpos, table, lone, lines, dlen, j, kind, out) fills out"},
    {"parse_numbers", parse_numbers, METH_VARARGS,
     "parse_numbers(buf, dpos, table, lone, dlen, group_of, row_of, layout, kinds, slots, ints, floats, failures)"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_textscan", "Compiled kernels of the text DataFlash reader.", -1, methods,
};

PyMODINIT_FUNC
PyInit__textscan(void)
{
    return PyModule_Create(&module);
}
