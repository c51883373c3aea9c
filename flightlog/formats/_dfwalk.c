/* Compiled kernels over a DataFlash buffer: flightlog.formats._dfwalk.
 *
 * flightlog.formats.df_walk wraps them (its docstrings are the specification): the FMT
 * pre-scan pymavlink's indexer makes, the sequential record walk, the copy of every record's
 * bytes into its group's row-major run, byte ranges taken out of the buffer, the time
 * inheritance of records without a time column, the timed records in file order, the dedupe of
 * fixed-width strings and the counting sort by type.
 *
 * The buffer may be a memory map of the user's file. A file truncated while it is mapped makes
 * a read of a page past its new end raise SIGBUS, which would kill the process. Every kernel
 * that reads the buffer therefore runs under fl_guarded(): a SIGBUS handler is installed for
 * the duration (reference-counted across threads), and a fault inside a guarded kernel jumps
 * back out of it (siglongjmp) so the kernel fails with a Python exception instead. A SIGBUS
 * outside any guarded kernel goes to the handler that was there before. */
#include "_native_buffers.h"

#include <math.h>
#include <pthread.h>
#include <setjmp.h>
#include <signal.h>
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

/* ------------------------------------------------------------------ SIGBUS guard */
static PyObject *BytesVanished = NULL;  /* _dfwalk.BytesVanished, an OSError */
static pthread_mutex_t guard_lock = PTHREAD_MUTEX_INITIALIZER;
static int guard_users = 0;
static struct sigaction guard_previous;
static __thread sigjmp_buf *guard_env = NULL;

static void
on_sigbus(int sig, siginfo_t *info, void *context)
{
    sigjmp_buf *env = guard_env;
    if (env != NULL) {
        siglongjmp(*env, 1);
    }
    /* not inside a guarded kernel of this thread: the previous disposition handles the fault
     * when the faulting instruction runs again */
    (void)sig;
    (void)info;
    (void)context;
    sigaction(SIGBUS, &guard_previous, NULL);
}

static int
guard_install(void)
{
    int rc = 0;
    pthread_mutex_lock(&guard_lock);
    if (guard_users == 0) {
        struct sigaction action;
        memset(&action, 0, sizeof(action));
        action.sa_sigaction = on_sigbus;
        action.sa_flags = SA_SIGINFO | SA_NODEFER;
        sigemptyset(&action.sa_mask);
        rc = sigaction(SIGBUS, &action, &guard_previous);
    }
    if (rc == 0) {
        guard_users++;
    }
    pthread_mutex_unlock(&guard_lock);
    return rc;
}

static void
guard_remove(void)
{
    pthread_mutex_lock(&guard_lock);
    if (--guard_users == 0) {
        sigaction(SIGBUS, &guard_previous, NULL);
    }
    pthread_mutex_unlock(&guard_lock);
}

/* Run body(arg) without the GIL under the SIGBUS guard. 0: it ran to its end; -1 with a Python
 * exception set: the buffer's memory vanished under it (OSError) or the handler could not be
 * installed. body must not allocate (a fault leaves it at once) nor call Python. */
static int
fl_guarded(void (*body)(void *), void *arg)
{
    if (guard_install() != 0) {
        PyErr_SetFromErrno(PyExc_OSError);
        return -1;
    }
    volatile int faulted = 0;
    sigjmp_buf env;
    Py_BEGIN_ALLOW_THREADS
    guard_env = &env;
    if (sigsetjmp(env, 1) == 0) {
        body(arg);
    } else {
        faulted = 1;
    }
    guard_env = NULL;
    Py_END_ALLOW_THREADS
    guard_remove();
    if (faulted) {
        PyErr_SetString(BytesVanished, "the log's memory-mapped bytes vanished while they were read "
                                       "(the file was truncated)");
        return -1;
    }
    return 0;
}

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
typedef struct {
    const uint8_t *buf;
    int64_t *out;
    Py_ssize_t n, cap, count;
    int store;
} prescan_job;

static void
prescan_body(void *arg)
{
    prescan_job *job = arg;
    const uint8_t *buf = job->buf;
    Py_ssize_t n = job->n, count = 0, i = 0;
    int64_t lengths[256] = {0};
    lengths[FMT_TYPE] = FMT_LENGTH;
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
            if (job->store && count < job->cap) {
                job->out[count] = i;
            }
            count++;
        }
        i += mlen;
    }
    job->count = count;
}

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
    prescan_job job = {v[0].buf, v[1].buf, fl_len(&v[0]), fl_len(&v[1]), 0, store};
    int rc = fl_guarded(prescan_body, &job);
    fl_release(v, 2);
    return rc < 0 ? NULL : PyLong_FromSsize_t(job.count);
}

/* ------------------------------------------------------------------ _walk */
typedef struct {
    const uint8_t *buf;
    const int64_t *char_sizes;
    int64_t *rec_off, *skip_start, *skip_end;
    uint8_t *rec_type;
    int64_t lengths[256];
    Py_ssize_t n, rcap, scap;
    int validate, store;
    Py_ssize_t count, nskip, off;
    int end_state;
} walk_job;

static void
walk_body(void *arg)
{
    walk_job *job = arg;
    const uint8_t *buf = job->buf;
    int64_t *lengths = job->lengths;
    const int store = job->store, validate = job->validate;
    Py_ssize_t n = job->n, count = 0, nskip = 0, span_start = 0, off = 0;
    int skipping = 0, end_state = END_CLEAN;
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
                        if (store && nskip < job->scap) {
                            job->skip_start[nskip] = span_start;
                            job->skip_end[nskip] = off;
                        }
                        nskip++;
                        skipping = 0;
                    }
                    if (store && count < job->rcap) {
                        job->rec_off[count] = off;
                        job->rec_type[count] = mtype;
                    }
                    count++;
                    if (mtype == FMT_TYPE) {
                        uint8_t defined = buf[off + FMT_TYPE_AT];
                        if (defined != FMT_TYPE) {
                            lengths[defined] = format_length(buf, off, job->char_sizes);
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
        if (store && nskip < job->scap) {
            job->skip_start[nskip] = span_start;
            job->skip_end[nskip] = off;
        }
        nskip++;
    }
    job->count = count;
    job->nskip = nskip;
    job->off = off;
    job->end_state = end_state;
}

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
    walk_job job;
    memset(&job, 0, sizeof(job));
    job.buf = v[0].buf;
    job.char_sizes = v[2].buf;
    job.rec_off = v[3].buf;
    job.rec_type = v[4].buf;
    job.skip_start = v[5].buf;
    job.skip_end = v[6].buf;
    job.n = fl_len(&v[0]);
    job.rcap = fl_len(&v[3]);
    job.scap = fl_len(&v[5]);
    job.validate = validate;
    job.store = store;
    const int64_t *initial = v[1].buf;
    for (int t = 0; t < 256; t++) {
        job.lengths[t] = initial[t] < 0 ? 0 : initial[t];
    }
    job.lengths[FMT_TYPE] = FMT_LENGTH;
    int rc = fl_guarded(walk_body, &job);
    fl_release(v, 7);
    if (rc < 0) {
        return NULL;
    }
    return Py_BuildValue("nnin", job.count, job.nskip, job.end_state, job.off);
}

/* ------------------------------------------------------------------ _copy_records */
typedef struct {
    const uint8_t *buf;
    const int64_t *rec_off, *src, *len;
    const int32_t *rec_group;
    int64_t *pos;
    uint8_t *out;
    Py_ssize_t n, records, groups, nout;
    int bad;
} copy_job;

static void
copy_body(void *arg)
{
    copy_job *job = arg;
    int64_t *pos = job->pos;
    for (Py_ssize_t i = 0; i < job->records; i++) {
        int32_t g = job->rec_group[i];
        if (g < 0) {
            continue;
        }
        if (g >= job->groups) {
            job->bad = 1;
            return;
        }
        int64_t size = job->len[g], from = job->rec_off[i] + 3 + job->src[g], to = pos[g];
        if (size < 0 || from < 0 || from + size > job->n || to < 0 || to + size > job->nout) {
            job->bad = 1;
            return;
        }
        memcpy(job->out + to, job->buf + from, (size_t)size);
        pos[g] = to + size;
    }
}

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
    copy_job job = {v[0].buf, v[1].buf, v[3].buf, v[4].buf, v[2].buf, NULL, v[6].buf,
                    fl_len(&v[0]), fl_len(&v[1]), fl_len(&v[3]), fl_len(&v[6]), 0};
    if (fl_len(&v[2]) != job.records || fl_len(&v[4]) != job.groups || fl_len(&v[5]) != job.groups) {
        fl_release(v, 7);
        PyErr_SetString(PyExc_ValueError, "_copy_records: inconsistent sizes");
        return NULL;
    }
    job.pos = malloc((job.groups > 0 ? (size_t)job.groups : 1) * sizeof(int64_t));
    if (job.pos == NULL) {
        fl_release(v, 7);
        return PyErr_NoMemory();
    }
    memcpy(job.pos, v[5].buf, (size_t)job.groups * sizeof(int64_t));
    int rc = fl_guarded(copy_body, &job);
    free(job.pos);
    fl_release(v, 7);
    if (rc < 0) {
        return NULL;
    }
    if (job.bad) {
        PyErr_SetString(PyExc_ValueError, "_copy_records: a record or row outside its buffer");
        return NULL;
    }
    Py_RETURN_NONE;
}

/* ------------------------------------------------------------------ take */
typedef struct {
    const uint8_t *buf;
    const int64_t *offsets;
    uint8_t *out;
    Py_ssize_t count, width;
} take_job;

static void
take_body(void *arg)
{
    take_job *job = arg;
    for (Py_ssize_t i = 0; i < job->count; i++) {
        memcpy(job->out + i * job->width, job->buf + job->offsets[i], (size_t)job->width);
    }
}

static PyObject *
take(PyObject *self, PyObject *args)
{
    PyObject *o_buf, *o_offsets, *o_out;
    Py_ssize_t width;
    if (!PyArg_ParseTuple(args, "OOnO", &o_buf, &o_offsets, &width, &o_out)) {
        return NULL;
    }
    Py_buffer v[3];
    fl_arg spec[] = {{o_buf, K_U8, 1, 0, "buf"}, {o_offsets, K_I64, 8, 0, "offsets"}, {o_out, K_U8, 1, 1, "out"}};
    if (fl_borrow(spec, 3, v) < 0) {
        return NULL;
    }
    take_job job = {v[0].buf, v[1].buf, v[2].buf, fl_len(&v[1]), width};
    Py_ssize_t n = fl_len(&v[0]);
    int bad = width < 0 || fl_len(&v[2]) != job.count * width;
    for (Py_ssize_t i = 0; i < job.count && !bad; i++) {
        bad = job.offsets[i] < 0 || job.offsets[i] > n - width;
    }
    if (bad) {
        fl_release(v, 3);
        PyErr_SetString(PyExc_ValueError, "take: a range outside the buffer, or an output of the wrong size");
        return NULL;
    }
    int rc = fl_guarded(take_body, &job);
    fl_release(v, 3);
    if (rc < 0) {
        return NULL;
    }
    Py_RETURN_NONE;
}

/* ------------------------------------------------------------------ timed_times, timed_records */
/* Check that every row rec_group / time_base give stays inside ntimes: 0 ok, -1 with an exception. */
static int
check_rows(const int32_t *rec_group, Py_ssize_t records, const int64_t *time_base, int64_t *row, Py_ssize_t groups,
           Py_ssize_t ntimes, const char *what)
{
    memcpy(row, time_base, (size_t)groups * sizeof(int64_t));
    for (Py_ssize_t i = 0; i < records; i++) {
        int32_t g = rec_group[i];
        if (g < 0) {
            continue;
        }
        if (g >= groups || row[g] < 0 || row[g] >= ntimes) {
            PyErr_Format(PyExc_ValueError, "%s: a record's row outside times", what);
            return -1;
        }
        row[g]++;
    }
    memcpy(row, time_base, (size_t)groups * sizeof(int64_t));
    return 0;
}

static PyObject *
timed_times(PyObject *self, PyObject *args)
{
    PyObject *o_group, *o_has, *o_base, *o_times, *o_out;
    if (!PyArg_ParseTuple(args, "OOOOO", &o_group, &o_has, &o_base, &o_times, &o_out)) {
        return NULL;
    }
    Py_buffer v[5];
    fl_arg spec[] = {
        {o_group, K_I32, 4, 0, "rec_group"}, {o_has, K_BOOL, 1, 0, "has_time"}, {o_base, K_I64, 8, 0, "time_base"},
        {o_times, K_F64, 8, 0, "times"}, {o_out, K_F64, 8, 1, "out"},
    };
    if (fl_borrow(spec, 5, v) < 0) {
        return NULL;
    }
    const int32_t *rec_group = v[0].buf;
    const uint8_t *has_time = v[1].buf;
    const double *times = v[3].buf;
    double *out = v[4].buf;
    Py_ssize_t records = fl_len(&v[0]), groups = fl_len(&v[1]), cap = fl_len(&v[4]), k = 0;
    int64_t *row = malloc((groups > 0 ? (size_t)groups : 1) * sizeof(int64_t));
    if (row == NULL || fl_len(&v[2]) != groups) {
        free(row);
        fl_release(v, 5);
        return row == NULL ? PyErr_NoMemory() : (PyErr_SetString(PyExc_ValueError, "timed_times: sizes"), NULL);
    }
    if (check_rows(rec_group, records, v[2].buf, row, groups, fl_len(&v[3]), "timed_times") < 0) {
        free(row);
        fl_release(v, 5);
        return NULL;
    }
    for (Py_ssize_t i = 0; i < records; i++) {
        int32_t g = rec_group[i];
        if (g < 0) {
            continue;
        }
        if (has_time[g]) {
            if (k < cap) {
                out[k] = times[row[g]];
            }
            k++;
        }
        row[g]++;
    }
    free(row);
    fl_release(v, 5);
    return PyLong_FromSsize_t(k);
}

static PyObject *
timed_records(PyObject *self, PyObject *args)
{
    PyObject *o_group, *o_has, *o_base, *o_pos, *o_rec, *o_slot;
    if (!PyArg_ParseTuple(args, "OOOOOO", &o_group, &o_has, &o_base, &o_pos, &o_rec, &o_slot)) {
        return NULL;
    }
    Py_buffer v[6];
    fl_arg spec[] = {
        {o_group, K_I32, 4, 0, "rec_group"}, {o_has, K_BOOL, 1, 0, "has_time"}, {o_base, K_I64, 8, 0, "time_base"},
        {o_pos, K_I64, 8, 0, "positions"}, {o_rec, K_I64, 8, 1, "rec"}, {o_slot, K_I64, 8, 1, "slot"},
    };
    if (fl_borrow(spec, 6, v) < 0) {
        return NULL;
    }
    const int32_t *rec_group = v[0].buf;
    const uint8_t *has_time = v[1].buf;
    const int64_t *positions = v[3].buf;
    int64_t *rec = v[4].buf, *slot = v[5].buf;
    Py_ssize_t records = fl_len(&v[0]), groups = fl_len(&v[1]), npos = fl_len(&v[3]), k = 0, p = 0;
    if (fl_len(&v[2]) != groups || fl_len(&v[4]) != npos || fl_len(&v[5]) != npos) {
        fl_release(v, 6);
        PyErr_SetString(PyExc_ValueError, "timed_records: sizes");
        return NULL;
    }
    int64_t *row = malloc((groups > 0 ? (size_t)groups : 1) * sizeof(int64_t));
    if (row == NULL) {
        fl_release(v, 6);
        return PyErr_NoMemory();
    }
    memcpy(row, v[2].buf, (size_t)groups * sizeof(int64_t));
    for (Py_ssize_t i = 0; i < records && p < npos; i++) {
        int32_t g = rec_group[i];
        if (g < 0) {
            continue;
        }
        if (g >= groups) {
            break;
        }
        if (has_time[g]) {
            if (k == positions[p]) {
                rec[p] = i;
                slot[p] = row[g];
                p++;
            }
            k++;
        }
        row[g]++;
    }
    free(row);
    fl_release(v, 6);
    return PyLong_FromSsize_t(p);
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
    {"take", take, METH_VARARGS, "take(buf, offsets, width, out): out[i*width:(i+1)*width] = buf[offsets[i]:][:width]"},
    {"timed_times", timed_times, METH_VARARGS,
     "timed_times(rec_group, has_time, time_base, times, out) -> timed records (out filled up to its size)"},
    {"timed_records", timed_records, METH_VARARGS,
     "timed_records(rec_group, has_time, time_base, positions, rec, slot) -> positions found"},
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
    PyObject *m = PyModule_Create(&module);
    if (m == NULL) {
        return NULL;
    }
    BytesVanished = PyErr_NewExceptionWithDoc("flightlog.formats._dfwalk.BytesVanished",
                                              "The buffer's memory-mapped bytes vanished while a kernel read them "
                                              "(the file was truncated).", PyExc_OSError, NULL);
    if (BytesVanished == NULL || PyModule_AddObjectRef(m, "BytesVanished", BytesVanished) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
