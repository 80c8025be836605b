/* Compiled inner loops of pitch.py and intensity.py: per-frame steps that are a few scalar operations each,
 * where Python's and numpy's per-call overhead costs more than the arithmetic (candidate picking from
 * r_x, the Viterbi steps and decisions of the pitch path, the intensity windows).
 *
 * Each function computes what its Python counterpart in pitch.py or intensity.py does; the candidate
 * picking and the path in the same order of operations (IEEE double, no fast-math), the transforms and
 * the intensity sums with their own rounding (~1e-7 relative in single precision, ~1e-15 in double; see
 * there), so the pure-Python/numpy path stays the reference and the fallback when this module is not
 * built (test_kernels.py compares the two).  Plain C99 and the CPython API only (buffers, lists, floats).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* ---------------------------------------------------------------------------------------------- */
/* candidate picking (AutocorrelationPitch.candidates / candidate_lists, steps 3 of pitch.py)      */

typedef struct {
    double score;  /* strength - octave_cost * log2(lag * floor / fs): the ranking */
    double lag;    /* parabolic maximum (fractional lag) */
} Peak;

typedef struct {
    int lo, hi;             /* candidate lags i with lo <= i < hi */
    float threshold;        /* 0.5 * voicing threshold, compared in single precision as numpy does */
    double octave_cost;
    double floor_lag_ratio; /* pitch floor / sample rate */
    int slots;              /* voiced candidates kept per frame */
    const double *sinc;     /* (steps + 1) x 2 depth weights */
    int sinc_steps, sinc_depth;
    int max_lag;            /* last lag of r_x (Praat's brent_ixmax): the interpolation stops there */
    double sample_rate, ceiling;
} PickParams;

/* Voiced candidates of one frame's r_x (row of length n_lags), strongest (by score) first.  Returns
 * how many were written to freq/strength (at most slots).  `peaks` has room for hi - lo entries. */
static int pick_row(const float *r, Py_ssize_t n_lags, const PickParams *p, Peak *peaks, double *freq,
                    double *strength) {
    int n_peaks = 0;
    for (int i = p->lo; i < p->hi; i++) {
        float c = r[i];
        if (!(c > p->threshold && c > r[i - 1] && c >= r[i + 1])) continue;
        double y0 = (double)r[i - 1], y1 = (double)c, y2 = (double)r[i + 1];
        double dr = 0.5 * (y2 - y0);
        double d2r = 2.0 * y1 - y0 - y2;
        if (d2r <= 0) d2r = INFINITY; /* no curvature: keep the integer lag */
        double lag = i + dr / d2r;
        double first = y1 + 0.5 * dr * dr / d2r;
        if (first > 1.0) first = 1.0 / first;
        double score = first - p->octave_cost * log2(lag * p->floor_lag_ratio);
        /* insertion into the kept top `slots`, stable: equal scores keep increasing lag order */
        int pos = n_peaks < p->slots ? n_peaks : p->slots;
        while (pos > 0 && peaks[pos - 1].score < score) pos--;
        if (pos >= p->slots) continue;
        int last = n_peaks < p->slots ? n_peaks : p->slots - 1;
        memmove(peaks + pos + 1, peaks + pos, (size_t)(last - pos) * sizeof(Peak));
        peaks[pos].score = score;
        peaks[pos].lag = lag;
        if (n_peaks < p->slots) n_peaks++;
    }
    int width = 2 * p->sinc_depth;
    int n_out = 0;
    for (int k = 0; k < n_peaks; k++) {
        double lag = peaks[k].lag;
        double base = floor(lag);
        const double *w = p->sinc + (Py_ssize_t)nearbyint((lag - base) * p->sinc_steps) * width;
        long b = (long)base;
        double s = 0.0;
        for (int o = 0; o < width; o++) { /* lags base - depth + 1 ... base + depth, mirrored at 0 */
            long j = labs(b - p->sinc_depth + 1 + o);
            if (j <= p->max_lag && j < n_lags) s += w[o] * (double)r[j];
        }
        if (s > 1.0) s = 1.0 / s;
        double f = p->sample_rate / lag;
        if (f < p->ceiling && f > 0) {
            freq[n_out] = f;
            strength[n_out] = s;
            n_out++;
        }
    }
    return n_out;
}

static int parse_pick_params(PyObject *const *args, PickParams *p, Py_buffer *sinc) {
    /* args: lo, hi, threshold, octave_cost, floor_lag_ratio, slots, sinc_table, sinc_steps, sinc_depth,
     * max_lag, sample_rate, ceiling */
    p->lo = (int)PyLong_AsLong(args[0]);
    p->hi = (int)PyLong_AsLong(args[1]);
    p->threshold = (float)PyFloat_AsDouble(args[2]);
    p->octave_cost = PyFloat_AsDouble(args[3]);
    p->floor_lag_ratio = PyFloat_AsDouble(args[4]);
    p->slots = (int)PyLong_AsLong(args[5]);
    if (PyErr_Occurred()) return -1;
    if (PyObject_GetBuffer(args[6], sinc, PyBUF_C_CONTIGUOUS) < 0) return -1;
    p->sinc = (const double *)sinc->buf;
    p->sinc_steps = (int)PyLong_AsLong(args[7]);
    p->sinc_depth = (int)PyLong_AsLong(args[8]);
    p->max_lag = (int)PyLong_AsLong(args[9]);
    p->sample_rate = PyFloat_AsDouble(args[10]);
    p->ceiling = PyFloat_AsDouble(args[11]);
    if (PyErr_Occurred()) {
        PyBuffer_Release(sinc);
        return -1;
    }
    if (p->lo < 1 || p->hi <= p->lo || p->slots < 1 || p->sinc_depth < 1 || p->sinc_steps < 1 ||
        sinc->len < (Py_ssize_t)sizeof(double) * (p->sinc_steps + 1) * 2 * p->sinc_depth) {
        PyBuffer_Release(sinc);
        PyErr_SetString(PyExc_ValueError, "pick parameters: bad lag range, slots or sinc table size");
        return -1;
    }
    return 0;
}

/* pick_candidates(r, n_lags, freq_out, strength_out, rows, *params): for each frame row of the float32
 * matrix r (n x n_lags), write its voiced candidates to row rows[k] of the float64 matrices freq_out and
 * strength_out (n_out x slots, zero where empty). */
static PyObject *pick_candidates(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 17) {
        PyErr_SetString(PyExc_TypeError, "pick_candidates: expected 17 arguments");
        return NULL;
    }
    Py_buffer r, fo, so, rows, sinc;
    PickParams p;
    Py_ssize_t n_lags = PyLong_AsSsize_t(args[1]);
    if (n_lags == -1 && PyErr_Occurred()) return NULL;
    if (PyObject_GetBuffer(args[0], &r, PyBUF_C_CONTIGUOUS) < 0) return NULL;
    if (PyObject_GetBuffer(args[2], &fo, PyBUF_C_CONTIGUOUS | PyBUF_WRITABLE) < 0) goto fail_r;
    if (PyObject_GetBuffer(args[3], &so, PyBUF_C_CONTIGUOUS | PyBUF_WRITABLE) < 0) goto fail_fo;
    if (PyObject_GetBuffer(args[4], &rows, PyBUF_C_CONTIGUOUS) < 0) goto fail_so;
    if (parse_pick_params(args + 5, &p, &sinc) < 0) goto fail_rows;
    Py_ssize_t n = n_lags > 0 ? r.len / (Py_ssize_t)sizeof(float) / n_lags : 0;
    Py_ssize_t n_out = fo.len / (Py_ssize_t)sizeof(double) / p.slots;
    if (r.itemsize != sizeof(float) || rows.itemsize != sizeof(long long) || fo.len != so.len ||
        rows.len / (Py_ssize_t)sizeof(long long) != n || n_lags <= p.hi) {
        PyErr_SetString(PyExc_ValueError, "pick_candidates: expected float32 r (n x n_lags > hi), int64 rows (n), "
                                          "float64 outputs of equal size");
        goto fail_all;
    }
    Peak *peaks = PyMem_Malloc(sizeof(Peak) * (size_t)(p.slots + 1));
    if (!peaks) {
        PyErr_NoMemory();
        goto fail_all;
    }
    const float *rm = (const float *)r.buf;
    const long long *row_index = (const long long *)rows.buf;
    double *fm = (double *)fo.buf, *sm = (double *)so.buf;
    for (Py_ssize_t k = 0; k < n; k++) {
        long long out_row = row_index[k];
        if (out_row < 0 || out_row >= n_out) continue;
        pick_row(rm + k * n_lags, n_lags, &p, peaks, fm + out_row * p.slots, sm + out_row * p.slots);
    }
    PyMem_Free(peaks);
    PyBuffer_Release(&sinc);
    PyBuffer_Release(&rows);
    PyBuffer_Release(&so);
    PyBuffer_Release(&fo);
    PyBuffer_Release(&r);
    Py_RETURN_NONE;
fail_all:
    PyBuffer_Release(&sinc);
fail_rows:
    PyBuffer_Release(&rows);
fail_so:
    PyBuffer_Release(&so);
fail_fo:
    PyBuffer_Release(&fo);
fail_r:
    PyBuffer_Release(&r);
    return NULL;
}

static PyObject *list_from(const double *values, int n) {
    PyObject *list = PyList_New(n);
    if (!list) return NULL;
    for (int i = 0; i < n; i++) {
        PyObject *v = PyFloat_FromDouble(values[i]);
        if (!v) {
            Py_DECREF(list);
            return NULL;
        }
        PyList_SET_ITEM(list, i, v);
    }
    return list;
}

/* frame_states(freqs, strengths, relative_peak, voicing_threshold, silence_threshold, octave_cost, log2_ceiling)
 * -> (deltas, log2 F, F): pitch.frame_states for one frame's candidate lists (state 0 unvoiced), the same
 * arithmetic in the same order. */
static PyObject *frame_states(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 7 || !PyList_Check(args[0]) || !PyList_Check(args[1]) ||
        PyList_GET_SIZE(args[0]) != PyList_GET_SIZE(args[1])) {
        PyErr_SetString(PyExc_TypeError, "frame_states: expected two lists of one length and 5 numbers");
        return NULL;
    }
    double relative = PyFloat_AsDouble(args[2]), v = PyFloat_AsDouble(args[3]), s = PyFloat_AsDouble(args[4]);
    double octave_cost = PyFloat_AsDouble(args[5]), log_ceiling = PyFloat_AsDouble(args[6]);
    if (PyErr_Occurred()) return NULL;
    Py_ssize_t n = PyList_GET_SIZE(args[0]);
    PyObject *deltas = PyList_New(n + 1), *logs = PyList_New(n + 1), *freqs = PyList_New(n + 1);
    if (!deltas || !logs || !freqs) goto fail;
    double unvoiced = v;
    if (s > 0) {
        double excess = 2.0 - relative / (s / (1.0 + v));
        unvoiced = v + (excess > 0.0 ? excess : 0.0);
    }
    PyList_SET_ITEM(deltas, 0, PyFloat_FromDouble(unvoiced));
    PyList_SET_ITEM(logs, 0, PyFloat_FromDouble(0.0));
    PyList_SET_ITEM(freqs, 0, PyFloat_FromDouble(0.0));
    for (Py_ssize_t i = 0; i < n; i++) {
        double f = PyFloat_AsDouble(PyList_GET_ITEM(args[0], i)), st = PyFloat_AsDouble(PyList_GET_ITEM(args[1], i));
        if (PyErr_Occurred()) goto fail;
        double lf = log2(f);
        PyList_SET_ITEM(deltas, i + 1, PyFloat_FromDouble(st - octave_cost * (log_ceiling - lf)));
        PyList_SET_ITEM(logs, i + 1, PyFloat_FromDouble(lf));
        PyList_SET_ITEM(freqs, i + 1, PyFloat_FromDouble(f));
    }
    for (Py_ssize_t i = 0; i <= n; i++)
        if (!PyList_GET_ITEM(deltas, i) || !PyList_GET_ITEM(logs, i) || !PyList_GET_ITEM(freqs, i)) goto fail;
    PyObject *result = PyTuple_Pack(3, deltas, logs, freqs);
    Py_DECREF(deltas), Py_DECREF(logs), Py_DECREF(freqs);
    return result;
fail:
    Py_XDECREF(deltas), Py_XDECREF(logs), Py_XDECREF(freqs);
    return NULL;
}

/* local_scores(freq, strength, relative_peak, voicing_threshold, silence_threshold, octave_cost, ceiling,
 * delta_out, freq_out): pitch.local_scores of a batch (float64 rows x slots in, rows x (1 + slots) out; state 0
 * unvoiced, empty slots -inf), the same formulas. */
static PyObject *local_scores(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 9) {
        PyErr_SetString(PyExc_TypeError, "local_scores: expected 9 arguments");
        return NULL;
    }
    double v = PyFloat_AsDouble(args[3]), s = PyFloat_AsDouble(args[4]);
    double octave_cost = PyFloat_AsDouble(args[5]), ceiling = PyFloat_AsDouble(args[6]);
    if (PyErr_Occurred()) return NULL;
    Py_buffer b[5];
    const int index[5] = {0, 1, 2, 7, 8};
    int got = 0;
    PyObject *result = NULL;
    for (; got < 5; got++) {
        int flags = PyBUF_C_CONTIGUOUS | (got >= 3 ? PyBUF_WRITABLE : 0);
        if (PyObject_GetBuffer(args[index[got]], &b[got], flags) < 0) goto release;
    }
    Py_ssize_t rows = b[2].len / (Py_ssize_t)sizeof(double);
    Py_ssize_t slots = rows ? b[0].len / (Py_ssize_t)sizeof(double) / rows : 0;
    int ok = 1;
    for (int i = 0; i < 5; i++) ok = ok && b[i].itemsize == sizeof(double);
    if (!ok || b[1].len != b[0].len || b[0].len != rows * slots * (Py_ssize_t)sizeof(double) ||
        b[3].len != rows * (slots + 1) * (Py_ssize_t)sizeof(double) || b[4].len != b[3].len) {
        PyErr_SetString(PyExc_ValueError, "local_scores: expected float64 freq and strength (rows x slots), "
                                          "relative_peak (rows), outputs (rows x (1 + slots))");
        goto release;
    }
    const double *freq = (const double *)b[0].buf, *strength = (const double *)b[1].buf;
    const double *relative = (const double *)b[2].buf;
    double *delta = (double *)b[3].buf, *freq_out = (double *)b[4].buf;
    for (Py_ssize_t k = 0; k < rows; k++) {
        double unvoiced = v, *d = delta + k * (slots + 1), *fo = freq_out + k * (slots + 1);
        if (s > 0) {
            double excess = 2.0 - relative[k] / (s / (1.0 + v));
            unvoiced = v + (excess > 0.0 ? excess : 0.0);
        }
        d[0] = unvoiced, fo[0] = 0.0;
        for (Py_ssize_t j = 0; j < slots; j++) {
            double f = freq[k * slots + j];
            d[j + 1] = f > 0 ? strength[k * slots + j] - octave_cost * log2(ceiling / f) : -INFINITY;
            fo[j + 1] = f;
        }
    }
    result = Py_None;
    Py_INCREF(result);
release:
    for (int i = 0; i < got; i++) PyBuffer_Release(&b[i]);
    return result;
}

/* pick_row_lists(r, *params) -> (frequencies, strengths): candidate_lists' picking for one frame. */
static PyObject *pick_row_lists(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 13) {
        PyErr_SetString(PyExc_TypeError, "pick_row_lists: expected 13 arguments");
        return NULL;
    }
    Py_buffer r, sinc;
    PickParams p;
    if (PyObject_GetBuffer(args[0], &r, PyBUF_C_CONTIGUOUS) < 0) return NULL;
    if (parse_pick_params(args + 1, &p, &sinc) < 0) {
        PyBuffer_Release(&r);
        return NULL;
    }
    Py_ssize_t n_lags = r.len / (Py_ssize_t)sizeof(float);
    PyObject *result = NULL;
    if (r.itemsize != sizeof(float) || n_lags <= p.hi) {
        PyErr_SetString(PyExc_ValueError, "pick_row_lists: expected a float32 r longer than hi");
    } else {
        Peak *peaks = PyMem_Malloc(sizeof(Peak) * (size_t)(p.slots + 1));
        double *buf = PyMem_Malloc(sizeof(double) * 2 * (size_t)p.slots);
        if (!peaks || !buf) {
            PyErr_NoMemory();
        } else {
            int m = pick_row((const float *)r.buf, n_lags, &p, peaks, buf, buf + p.slots);
            PyObject *fl = list_from(buf, m), *sl = fl ? list_from(buf + p.slots, m) : NULL;
            if (fl && sl) result = PyTuple_Pack(2, fl, sl);
            Py_XDECREF(fl);
            Py_XDECREF(sl);
        }
        PyMem_Free(peaks);
        PyMem_Free(buf);
    }
    PyBuffer_Release(&sinc);
    PyBuffer_Release(&r);
    return result;
}

/* ---------------------------------------------------------------------------------------------- */
/* Viterbi (PathCosts.step, PathCosts.live_states)                                                 */

/* Python list of floats -> malloc'ed array (caller frees); *n gets the length. */
static double *doubles_of(PyObject *list, Py_ssize_t *n) {
    if (!PyList_Check(list)) {
        PyErr_SetString(PyExc_TypeError, "expected a list of floats");
        return NULL;
    }
    *n = PyList_GET_SIZE(list);
    double *out = PyMem_Malloc(sizeof(double) * (size_t)(*n > 0 ? *n : 1));
    if (!out) {
        PyErr_NoMemory();
        return NULL;
    }
    for (Py_ssize_t i = 0; i < *n; i++) {
        out[i] = PyFloat_AsDouble(PyList_GET_ITEM(list, i));
    }
    if (PyErr_Occurred()) {
        PyMem_Free(out);
        return NULL;
    }
    return out;
}

/* One Viterbi step on arrays: new_score (kc) and back (kc) from score/log_prev (kp) and delta/log_cur (kc). */
static void step_core(const double *score, Py_ssize_t kp, const double *log_prev, const double *delta,
                      Py_ssize_t kc, const double *log_cur, double jump, double vuv, int normalize,
                      double *new_score, long *back) {
    for (Py_ssize_t j = 0; j < kc; j++) {
        double best;
        long arg = 0;
        if (j == 0) {
            best = score[0];
            for (Py_ssize_t i = 1; i < kp; i++) {
                double value = score[i] - vuv;
                if (value > best) best = value, arg = (long)i;
            }
        } else {
            best = score[0] - vuv;
            double lj = log_cur[j];
            for (Py_ssize_t i = 1; i < kp; i++) {
                double value = score[i] - jump * fabs(log_prev[i] - lj);
                if (value > best) best = value, arg = (long)i;
            }
        }
        new_score[j] = best + delta[j];
        back[j] = arg;
    }
    if (normalize) {
        double top = new_score[0];
        for (Py_ssize_t j = 1; j < kc; j++)
            if (new_score[j] > top) top = new_score[j];
        for (Py_ssize_t j = 0; j < kc; j++) new_score[j] = new_score[j] - top;
    }
}

static PyObject *longs_list(const long *values, Py_ssize_t n) {
    PyObject *list = PyList_New(n);
    if (!list) return NULL;
    for (Py_ssize_t j = 0; j < n; j++) {
        PyObject *v = PyLong_FromLong(values[j]);
        if (!v) {
            Py_DECREF(list);
            return NULL;
        }
        PyList_SET_ITEM(list, j, v);
    }
    return list;
}

/* path_forward(score, log_prev, deltas, logs, jump, vuv) -> (score, backs): path_step(..., normalize=True)
 * over consecutive frames (lists of per-frame lists), as OnlineViterbi._advance frame by frame. */
static PyObject *path_forward(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 6) {
        PyErr_SetString(PyExc_TypeError, "path_forward: expected 6 arguments");
        return NULL;
    }
    double jump = PyFloat_AsDouble(args[4]), vuv = PyFloat_AsDouble(args[5]);
    if (PyErr_Occurred()) return NULL;
    if (!PyList_Check(args[2]) || !PyList_Check(args[3]) || PyList_GET_SIZE(args[2]) != PyList_GET_SIZE(args[3])) {
        PyErr_SetString(PyExc_TypeError, "path_forward: deltas and logs must be lists of equal length");
        return NULL;
    }
    Py_ssize_t n = PyList_GET_SIZE(args[2]), kp, kl;
    double *score = NULL, *log_prev = NULL, *delta = NULL, *log_cur = NULL, *new_score = NULL;
    long *back = NULL;
    PyObject *backs = NULL, *result = NULL;
    if (!(score = doubles_of(args[0], &kp)) || !(log_prev = doubles_of(args[1], &kl))) goto done;
    if (kp < 1 || kl < kp) {
        PyErr_SetString(PyExc_ValueError, "path_forward: empty score or fewer log-frequencies than states");
        goto done;
    }
    backs = PyList_New(n);
    if (!backs) goto done;
    for (Py_ssize_t t = 0; t < n; t++) {
        Py_ssize_t kc, klc;
        if (!(delta = doubles_of(PyList_GET_ITEM(args[2], t), &kc)) ||
            !(log_cur = doubles_of(PyList_GET_ITEM(args[3], t), &klc)))
            goto done;
        if (kc < 1 || klc < kc) {
            PyErr_SetString(PyExc_ValueError, "path_forward: empty frame or fewer log-frequencies than states");
            goto done;
        }
        new_score = PyMem_Malloc(sizeof(double) * (size_t)kc);
        back = PyMem_Malloc(sizeof(long) * (size_t)kc);
        if (!new_score || !back) {
            PyErr_NoMemory();
            goto done;
        }
        step_core(score, kp, log_prev, delta, kc, log_cur, jump, vuv, 1, new_score, back);
        PyObject *bl = longs_list(back, kc);
        if (!bl) goto done;
        PyList_SET_ITEM(backs, t, bl);
        PyMem_Free(score), PyMem_Free(log_prev), PyMem_Free(delta), PyMem_Free(back);
        score = new_score, log_prev = log_cur, kp = kc;
        new_score = NULL, log_cur = NULL, delta = NULL, back = NULL;
    }
    PyObject *sl = list_from(score, (int)kp);
    if (sl) {
        result = PyTuple_Pack(2, sl, backs);
        Py_DECREF(sl);
    }
done:
    Py_XDECREF(backs);
    PyMem_Free(score);
    PyMem_Free(log_prev);
    PyMem_Free(delta);
    PyMem_Free(log_cur);
    PyMem_Free(new_score);
    PyMem_Free(back);
    return result;
}

/* path_step(score, log_prev, delta_cur, log_cur, jump, vuv, normalize) -> (new_score, back).
 * state 0 unvoiced: voiced<->unvoiced costs vuv, voiced->voiced jump * |log2 F1 - log2 F2|; the first
 * best previous state wins ties.  normalize: subtract the best new score (OnlineViterbi._advance). */
static PyObject *path_step(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 7) {
        PyErr_SetString(PyExc_TypeError, "path_step: expected 7 arguments");
        return NULL;
    }
    double jump = PyFloat_AsDouble(args[4]), vuv = PyFloat_AsDouble(args[5]);
    int normalize = PyObject_IsTrue(args[6]);
    if (PyErr_Occurred()) return NULL;
    Py_ssize_t kp, kl, kc, klc;
    double *score = NULL, *log_prev = NULL, *delta = NULL, *log_cur = NULL, *new_score = NULL;
    long *back = NULL;
    PyObject *result = NULL, *sl = NULL, *bl = NULL;
    if (!(score = doubles_of(args[0], &kp)) || !(log_prev = doubles_of(args[1], &kl)) ||
        !(delta = doubles_of(args[2], &kc)) || !(log_cur = doubles_of(args[3], &klc)))
        goto done;
    if (kp < 1 || kc < 1 || kl < kp || klc < kc) {
        PyErr_SetString(PyExc_ValueError, "path_step: empty frame or fewer log-frequencies than states");
        goto done;
    }
    new_score = PyMem_Malloc(sizeof(double) * (size_t)kc);
    back = PyMem_Malloc(sizeof(long) * (size_t)kc);
    if (!new_score || !back) {
        PyErr_NoMemory();
        goto done;
    }
    step_core(score, kp, log_prev, delta, kc, log_cur, jump, vuv, normalize, new_score, back);
    sl = list_from(new_score, (int)kc);
    bl = sl ? longs_list(back, kc) : NULL;
    if (!bl) goto done;
    result = PyTuple_Pack(2, sl, bl);
done:
    Py_XDECREF(sl);
    Py_XDECREF(bl);
    PyMem_Free(score);
    PyMem_Free(log_prev);
    PyMem_Free(delta);
    PyMem_Free(log_cur);
    PyMem_Free(new_score);
    PyMem_Free(back);
    return result;
}

typedef struct {
    double log_f, value;
} Tent;

static int tent_order(const void *a, const void *b) { /* as Python's sort of (log_f, value) tuples */
    const Tent *x = a, *y = b;
    if (x->log_f != y->log_f) return x->log_f < y->log_f ? -1 : 1;
    if (x->value != y->value) return x->value < y->value ? -1 : 1;
    return 0;
}

/* The live states of a frame (live[s] set to 1, live zeroed by the caller): PathCosts.live_states, which
 * documents the reasoning.  voiced and tents are work space for n entries. */
static void live_core(const double *score, const double *log_f, Py_ssize_t n, double vuv, double jump,
                      double max_transition, double log_lo, double log_hi, char *live, Py_ssize_t *voiced,
                      Tent *tents) {
    if (n == 1) {
        live[0] = 1;
    } else {
        double v0 = score[0], best_voiced = score[1];
        for (Py_ssize_t s = 2; s < n; s++)
            if (score[s] > best_voiced) best_voiced = score[s];
        double floor_ = (v0 > best_voiced ? v0 : best_voiced) - max_transition;
        Py_ssize_t nv = 0;
        for (Py_ssize_t s = 1; s < n; s++)
            if (score[s] >= floor_) voiced[nv++] = s;
        if (v0 >= best_voiced - vuv) {
            live[0] = 1;
        } else if (v0 >= floor_) {
            for (Py_ssize_t k = 0; k < nv; k++) tents[k].log_f = log_f[voiced[k]], tents[k].value = score[voiced[k]];
            qsort(tents, (size_t)nv, sizeof(Tent), tent_order);
            double lower = -INFINITY, upper_end = -INFINITY;
            for (Py_ssize_t k = 0; k < nv; k++) {
                double a = tents[k].value - jump * (tents[k].log_f - log_lo);
                double b = tents[k].value - jump * (log_hi - tents[k].log_f);
                if (k == 0 || a > lower) lower = a;
                if (k == 0 || b > upper_end) upper_end = b;
            }
            if (upper_end < lower) lower = upper_end;
            for (Py_ssize_t k = 0; k + 1 < nv; k++) {
                double la = tents[k].log_f, va = tents[k].value, lb = tents[k + 1].log_f, vb = tents[k + 1].value;
                double gap = jump * (lb - la);
                double m = 0.5 * (va + vb - gap);
                if (va - gap > m) m = va - gap;
                if (vb - gap > m) m = vb - gap;
                if (m < lower) lower = m;
            }
            if (v0 - vuv >= lower) live[0] = 1;
        }
        double from_unvoiced = v0 - vuv;
        for (Py_ssize_t k = 0; k < nv; k++) {
            Py_ssize_t s = voiced[k];
            double vs = score[s];
            if (vs < from_unvoiced) continue;
            double ls = log_f[s];
            int beaten = 0;
            for (Py_ssize_t q = 0; q < nv; q++) {
                double vb = score[voiced[q]];
                if (vb > vs && vs < vb - jump * fabs(log_f[voiced[q]] - ls)) {
                    beaten = 1;
                    break;
                }
            }
            if (!beaten) live[s] = 1;
        }
    }
}

/* live_states(score, log_f, vuv, jump, max_transition, log_lo, log_hi) -> list of live states,
 * increasing (PathCosts.live_states, which documents the reasoning). */
static PyObject *live_states(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 7) {
        PyErr_SetString(PyExc_TypeError, "live_states: expected 7 arguments");
        return NULL;
    }
    double vuv = PyFloat_AsDouble(args[2]), jump = PyFloat_AsDouble(args[3]);
    double max_transition = PyFloat_AsDouble(args[4]), log_lo = PyFloat_AsDouble(args[5]),
           log_hi = PyFloat_AsDouble(args[6]);
    if (PyErr_Occurred()) return NULL;
    Py_ssize_t n, nl;
    double *score = NULL, *log_f = NULL;
    Py_ssize_t *voiced = NULL;
    Tent *tents = NULL;
    char *live = NULL;
    PyObject *result = NULL;
    if (!(score = doubles_of(args[0], &n)) || !(log_f = doubles_of(args[1], &nl))) goto done;
    if (n < 1 || nl < n) {
        PyErr_SetString(PyExc_ValueError, "live_states: no states or fewer log-frequencies than states");
        goto done;
    }
    live = PyMem_Calloc((size_t)n, 1);
    voiced = PyMem_Malloc(sizeof(Py_ssize_t) * (size_t)n);
    tents = PyMem_Malloc(sizeof(Tent) * (size_t)n);
    if (!live || !voiced || !tents) {
        PyErr_NoMemory();
        goto done;
    }
    live_core(score, log_f, n, vuv, jump, max_transition, log_lo, log_hi, live, voiced, tents);
    Py_ssize_t count = 0;
    for (Py_ssize_t s = 0; s < n; s++) count += live[s];
    result = PyList_New(count);
    if (!result) goto done;
    for (Py_ssize_t s = 0, k = 0; s < n; s++) {
        if (!live[s]) continue;
        PyObject *v = PyLong_FromSsize_t(s);
        if (!v) {
            Py_CLEAR(result);
            goto done;
        }
        PyList_SET_ITEM(result, k++, v);
    }
done:
    PyMem_Free(score);
    PyMem_Free(log_f);
    PyMem_Free(voiced);
    PyMem_Free(tents);
    PyMem_Free(live);
    return result;
}


/* ---------------------------------------------------------------------------------------------- */
/* The exact pitch path of a whole signal on arrays (pitch.BatchViterbi, offline): the steps of        */
/* path_forward and the decisions of OnlineViterbi._decide without per-frame Python lists.  A frame's  */
/* states are the finite prefix of its row of local scores (state 0 unvoiced, empty slots -inf).       */

static Py_ssize_t finite_prefix(const double *row, Py_ssize_t k) {
    Py_ssize_t c = 0;
    while (c < k && isfinite(row[c])) c++;
    return c;
}

/* path_batch(score, log_prev, deltas, logs, jump, vuv, score_out, backs_out) -> states of the last frame:
 * normalised Viterbi steps from score (float64, the previous frame's states, log2 F in log_prev) over the
 * rows of deltas and logs (float64, n x K); back pointers to backs_out (int32, n x K; 0 past a frame's
 * states), the last frame's scores to score_out (float64, K). */
static PyObject *path_batch(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 8) {
        PyErr_SetString(PyExc_TypeError, "path_batch: expected 8 arguments");
        return NULL;
    }
    double jump = PyFloat_AsDouble(args[4]), vuv = PyFloat_AsDouble(args[5]);
    if (PyErr_Occurred()) return NULL;
    static const int index[6] = {0, 1, 2, 3, 6, 7};
    Py_buffer b[6];
    int got = 0;
    PyObject *result = NULL;
    double *work = NULL;
    long *back = NULL;
    for (; got < 6; got++)
        if (PyObject_GetBuffer(args[index[got]], &b[got], PyBUF_C_CONTIGUOUS | (got >= 4 ? PyBUF_WRITABLE : 0)) < 0)
            goto done;
    Py_ssize_t kp = b[0].len / (Py_ssize_t)sizeof(double), k = b[4].len / (Py_ssize_t)sizeof(double);
    Py_ssize_t n = k > 0 ? b[2].len / (Py_ssize_t)sizeof(double) / k : 0;
    if (b[0].itemsize != sizeof(double) || b[1].itemsize != sizeof(double) || b[2].itemsize != sizeof(double) ||
        b[3].itemsize != sizeof(double) || b[4].itemsize != sizeof(double) || b[5].itemsize != sizeof(int) ||
        kp < 1 || kp > k || b[1].len < b[0].len || b[2].len != n * k * (Py_ssize_t)sizeof(double) ||
        b[3].len != b[2].len || b[5].len != n * k * (Py_ssize_t)sizeof(int)) {
        PyErr_SetString(PyExc_ValueError, "path_batch: expected float64 score (1..K), log_prev, deltas and logs "
                                          "(n x K), score_out (K) and int32 backs_out (n x K)");
        goto done;
    }
    work = PyMem_Malloc(sizeof(double) * 3 * (size_t)k);
    back = PyMem_Malloc(sizeof(long) * (size_t)k);
    if (!work || !back) {
        PyErr_NoMemory();
        goto done;
    }
    double *score = work, *next = work + k;
    memcpy(score, b[0].buf, sizeof(double) * (size_t)kp);
    const double *log_prev = (const double *)b[1].buf, *deltas = (const double *)b[2].buf;
    const double *logs = (const double *)b[3].buf;
    int *backs = (int *)b[5].buf;
    double *prev_logs = work + 2 * k; /* the first log_prev is the caller's: copy, rows of logs after it */
    memcpy(prev_logs, log_prev, sizeof(double) * (size_t)kp);
    const double *lp = prev_logs;
    for (Py_ssize_t t = 0; t < n; t++) {
        const double *d = deltas + t * k, *l = logs + t * k;
        Py_ssize_t kc = finite_prefix(d, k);
        if (kc < 1) {
            PyErr_SetString(PyExc_ValueError, "path_batch: a frame without states (its unvoiced score is not finite)");
            goto done;
        }
        step_core(score, kp, lp, d, kc, l, jump, vuv, 1, next, back);
        for (Py_ssize_t j = 0; j < k; j++) backs[t * k + j] = j < kc ? (int)back[j] : 0;
        double *swap = score;
        score = next, next = swap, kp = kc, lp = l;
    }
    memcpy(b[4].buf, score, sizeof(double) * (size_t)kp);
    result = PyLong_FromSsize_t(kp);
done:
    for (int i = 0; i < got; i++) PyBuffer_Release(&b[i]);
    PyMem_Free(work);
    PyMem_Free(back);
    return result;
}

/* path_decide(score, log_f, backs, vuv, jump, max_transition, log_lo, log_hi, final, states_out) -> count:
 * the undecided frames (back pointers in backs, int32 m x K, oldest first) whose state is settled, traced
 * from the newest frame where the paths into all live current states (score, log_f: the newest frame's)
 * have merged (final: from the best current state, the first of equal ones); their states go to
 * states_out (int64, m), and their count (0 .. m) is returned. */
static PyObject *path_decide(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 10) {
        PyErr_SetString(PyExc_TypeError, "path_decide: expected 10 arguments");
        return NULL;
    }
    double vuv = PyFloat_AsDouble(args[3]), jump = PyFloat_AsDouble(args[4]);
    double max_transition = PyFloat_AsDouble(args[5]), log_lo = PyFloat_AsDouble(args[6]);
    double log_hi = PyFloat_AsDouble(args[7]);
    int final = PyObject_IsTrue(args[8]);
    if (PyErr_Occurred() || final < 0) return NULL;
    static const int index[4] = {0, 1, 2, 9};
    Py_buffer b[4];
    int got = 0;
    PyObject *result = NULL;
    char *live = NULL;
    Py_ssize_t *voiced = NULL;
    Tent *tents = NULL;
    for (; got < 4; got++)
        if (PyObject_GetBuffer(args[index[got]], &b[got], PyBUF_C_CONTIGUOUS | (got == 3 ? PyBUF_WRITABLE : 0)) < 0)
            goto done;
    Py_ssize_t n = b[0].len / (Py_ssize_t)sizeof(double), m = b[3].len / (Py_ssize_t)sizeof(long long);
    Py_ssize_t k = m > 0 ? b[2].len / (Py_ssize_t)sizeof(int) / m : 0;
    if (b[0].itemsize != sizeof(double) || b[1].itemsize != sizeof(double) || b[2].itemsize != sizeof(int) ||
        b[3].itemsize != sizeof(long long) || n < 1 || b[1].len < b[0].len || m < 1 || n > k ||
        b[2].len != m * k * (Py_ssize_t)sizeof(int)) {
        PyErr_SetString(PyExc_ValueError, "path_decide: expected float64 score (n >= 1) and log_f (>= n), int32 "
                                          "backs (m x K, K >= n, m >= 1) and int64 states_out (m)");
        goto done;
    }
    const double *score = (const double *)b[0].buf;
    const int *backs = (const int *)b[2].buf;
    long long *states = (long long *)b[3].buf;
    live = PyMem_Calloc((size_t)(2 * k), 1);
    voiced = PyMem_Malloc(sizeof(Py_ssize_t) * (size_t)n);
    tents = PyMem_Malloc(sizeof(Tent) * (size_t)n);
    if (!live || !voiced || !tents) {
        PyErr_NoMemory();
        goto done;
    }
    Py_ssize_t merged_at = -1, merged_state = -1;
    if (final) {
        merged_at = m - 1, merged_state = 0;
        for (Py_ssize_t s = 1; s < n; s++)
            if (score[s] > score[merged_state]) merged_state = s;
    } else {
        live_core(score, (const double *)b[1].buf, n, vuv, jump, max_transition, log_lo, log_hi, live, voiced, tents);
        char *cur = live, *prev = live + k;
        for (Py_ssize_t t = m - 1; t >= 0; t--) {
            Py_ssize_t count = 0, only = -1;
            for (Py_ssize_t s = 0; s < k; s++)
                if (cur[s]) count++, only = s;
            if (count == 1) {
                merged_at = t, merged_state = only;
                break;
            }
            if (t == 0) break;
            memset(prev, 0, (size_t)k);
            for (Py_ssize_t s = 0; s < k; s++)
                if (cur[s]) prev[backs[t * k + s]] = 1;
            char *swap = cur;
            cur = prev, prev = swap;
        }
    }
    if (merged_at >= 0) {
        states[merged_at] = merged_state;
        for (Py_ssize_t t = merged_at; t > 0; t--) states[t - 1] = backs[t * k + states[t]];
    }
    result = PyLong_FromSsize_t(merged_at + 1);
done:
    for (int i = 0; i < got; i++) PyBuffer_Release(&b[i]);
    PyMem_Free(live);
    PyMem_Free(voiced);
    PyMem_Free(tents);
    return result;
}

/* ---------------------------------------------------------------------------------------------- */
/* autocorrelation through a power-of-two FFT with cached tables (numpy.fft rebuilds its plan on every  */
/* single-frame call, which costs ten times the transform of one frame).                              */
/*                                                                                                    */
/* Two real frames share one complex transform, z = x1 + i x2 (Z[k] and conj Z[n-k] separate them):   */
/* the forward transform is decimation in frequency (natural order in, bit-reversed out), the power    */
/* spectra P1 + i P2 are formed in that order, and the inverse is decimation in time (bit-reversed in,  */
/* natural out), so no bit-reversal pass is needed; since P1 and P2 are real and even, the inverse      */
/* transform's real part is r1 and its imaginary part r2.  A single frame is paired with zeros.         */
/* In bit-reversed order bins k and n - k lie in the same block [2^j, 2^(j+1)), mirrored: position p    */
/* pairs with 3 * 2^j - 1 - p (positions 0 and 1 hold bins 0 and n/2, their own partners).             */
/* The transforms run in single precision (r_x needs ~1e-4 relative accuracy, as the numpy path's      */
/* float32 FFTs); about half the time of the former half-size real transform with its bit reversal.    */

typedef float fft_real;

typedef struct {
    int n;                    /* complex transform length: m or 3 m */
    int m;                    /* power of two >= 4: the radix-2 part */
    fft_real *tw_re, *tw_im;  /* per butterfly span s, contiguous: [s + k] = e^(2 pi i k / (2 s)), k < s */
    fft_real *tw3;            /* n = 3 m: cos, sin of 2 pi j / n and of 4 pi j / n, j < m (4 m values) */
    fft_real *re, *im;        /* work buffers, n each */
} Plan;

#define MAX_PLANS 8
static Plan plans[MAX_PLANS];
static int n_plans = 0;

static const Plan *plan_for(int n) {
    for (int i = 0; i < n_plans; i++)
        if (plans[i].n == n) return &plans[i];
    if (n_plans == MAX_PLANS) {
        PyErr_SetString(PyExc_RuntimeError, "autocorrelation: too many different FFT lengths");
        return NULL;
    }
    Plan *p = &plans[n_plans];
    int m = n % 3 == 0 ? n / 3 : n;
    p->tw_re = PyMem_RawMalloc(sizeof(fft_real) * (size_t)m);
    p->tw_im = PyMem_RawMalloc(sizeof(fft_real) * (size_t)m);
    p->tw3 = PyMem_RawMalloc(sizeof(fft_real) * 4 * (size_t)m);
    p->re = PyMem_RawMalloc(sizeof(fft_real) * (size_t)n);
    p->im = PyMem_RawMalloc(sizeof(fft_real) * (size_t)n);
    if (!p->tw_re || !p->tw_im || !p->tw3 || !p->re || !p->im) {
        PyMem_RawFree(p->tw_re), PyMem_RawFree(p->tw_im), PyMem_RawFree(p->tw3);
        PyMem_RawFree(p->re), PyMem_RawFree(p->im);
        PyErr_NoMemory();
        return NULL;
    }
    const double two_pi = 6.283185307179586476925287;
    for (int j = 0; j < m; j++) {
        p->tw3[j] = (fft_real)cos(two_pi * j / n), p->tw3[m + j] = (fft_real)sin(two_pi * j / n);
        p->tw3[2 * m + j] = (fft_real)cos(2 * two_pi * j / n), p->tw3[3 * m + j] = (fft_real)sin(2 * two_pi * j / n);
    }
    for (int span = 1; span < m; span <<= 1) {
        for (int k = 0; k < span; k++) {
            p->tw_re[span + k] = (fft_real)cos(two_pi * k / (2.0 * span));
            p->tw_im[span + k] = (fft_real)sin(two_pi * k / (2.0 * span));
        }
    }
    p->n = n, p->m = m;
    n_plans++;
    return p;
}

/* forward (e^(-2 pi i jk / n)) of n = p->m points (or fewer, a power of two), in place, natural order in,
 * bit-reversed order out */
static void fft_forward_dif(const Plan *p, fft_real *restrict re, fft_real *restrict im, int n) {
    for (int span = n / 2; span >= 4; span >>= 1) {
        const fft_real *wr = p->tw_re + span, *wi = p->tw_im + span;
        for (int i = 0; i < n; i += 2 * span) {
            fft_real *ar = re + i, *ai = im + i, *br = re + i + span, *bi = im + i + span;
            for (int k = 0; k < span; k++) { /* contiguous: the compiler vectorises this loop */
                fft_real dr = ar[k] - br[k], di = ai[k] - bi[k];
                ar[k] += br[k], ai[k] += bi[k];
                br[k] = dr * wr[k] + di * wi[k], bi[k] = di * wr[k] - dr * wi[k]; /* (dr + i di) conj(w) */
            }
        }
    }
    for (int i = 0; i < n; i += 4) { /* spans 2 and 1 as one radix-4 step: twiddles 1 and -i */
        fft_real x0r = re[i], x0i = im[i], x1r = re[i + 1], x1i = im[i + 1];
        fft_real x2r = re[i + 2], x2i = im[i + 2], x3r = re[i + 3], x3i = im[i + 3];
        fft_real a0r = x0r + x2r, a0i = x0i + x2i, a1r = x1r + x3r, a1i = x1i + x3i;
        fft_real b0r = x0r - x2r, b0i = x0i - x2i, b1r = x1i - x3i, b1i = x3r - x1r; /* (x1 - x3)(-i) */
        re[i] = a0r + a1r, im[i] = a0i + a1i, re[i + 1] = a0r - a1r, im[i + 1] = a0i - a1i;
        re[i + 2] = b0r + b1r, im[i + 2] = b0i + b1i, re[i + 3] = b0r - b1r, im[i + 3] = b0i - b1i;
    }
}

/* inverse (e^(+2 pi i jk / n), unscaled) of n points as fft_forward_dif, bit-reversed order in, natural out */
static void fft_inverse_dit(const Plan *p, fft_real *restrict re, fft_real *restrict im, int n) {
    for (int i = 0; i < n; i += 4) { /* spans 1 and 2 as one radix-4 step: twiddles 1 and +i */
        fft_real x0r = re[i], x0i = im[i], x1r = re[i + 1], x1i = im[i + 1];
        fft_real x2r = re[i + 2], x2i = im[i + 2], x3r = re[i + 3], x3i = im[i + 3];
        fft_real a0r = x0r + x1r, a0i = x0i + x1i, a1r = x0r - x1r, a1i = x0i - x1i;
        fft_real a2r = x2r + x3r, a2i = x2i + x3i, t3r = x3i - x2i, t3i = x2r - x3r; /* (x2 - x3)(+i) */
        re[i] = a0r + a2r, im[i] = a0i + a2i, re[i + 2] = a0r - a2r, im[i + 2] = a0i - a2i;
        re[i + 1] = a1r + t3r, im[i + 1] = a1i + t3i, re[i + 3] = a1r - t3r, im[i + 3] = a1i - t3i;
    }
    for (int span = 4; span < n; span <<= 1) {
        const fft_real *wr = p->tw_re + span, *wi = p->tw_im + span;
        for (int i = 0; i < n; i += 2 * span) {
            fft_real *ar = re + i, *ai = im + i, *br = re + i + span, *bi = im + i + span;
            for (int k = 0; k < span; k++) {
                fft_real tr = br[k] * wr[k] - bi[k] * wi[k], ti = br[k] * wi[k] + bi[k] * wr[k];
                br[k] = ar[k] - tr, bi[k] = ai[k] - ti;
                ar[k] += tr, ai[k] += ti;
            }
        }
    }
}

/* r1[t] = sum_j x1[j] x1[j + t] and the same for x2 (NULL: none, r2 not written), t < nout, for frames of
 * nx samples; nx + nout <= n keeps the circular wrap-around away from those lags. */
/* |X1|^2 and |X2|^2 of bins k (at a) and n - k (at b) of Z = X1 + i X2, into both places */
static inline void pair_power(fft_real *re, fft_real *im, int a, int b) {
    fft_real sr = re[a] + re[b], di = im[a] - im[b], si = im[a] + im[b], dr = re[a] - re[b];
    fft_real p1 = 0.25f * (sr * sr + di * di), p2 = 0.25f * (si * si + dr * dr);
    re[a] = re[b] = p1, im[a] = im[b] = p2;
}

/* the power spectra of one radix-2 block of m bins in bit-reversed order (bins 0 and m/2 their own partners) */
static void block_power(fft_real *re, fft_real *im, int m) {
    re[0] *= re[0], im[0] *= im[0]; /* bins 0 and m/2: X1 = Re Z, X2 = Im Z */
    re[1] *= re[1], im[1] *= im[1];
    for (int block = 2; block < m; block <<= 1)
        for (int a = block, b = 2 * block - 1; a < b; a++, b--) pair_power(re, im, a, b);
}

/* r1[t] = sum_j x1[j] x1[j + t] and the same for x2 (NULL: none, r2 not written), t < nout, for frames of
 * nx samples; nx + nout <= n keeps the circular wrap-around away from those lags.
 *
 * n = 3 m: one radix-3 step in front of three m-point transforms.  Forward, block r (at r m) gets
 * y_r[j] = e^(-2 pi i r j / n) (z[j] + w^r z[j + m] + w^(2 r) z[j + 2 m]), w = e^(-2 pi i / 3), whose m-point
 * transform is X[3 q + r]; bins k and n - k then lie at the same block-0 places as above, and at block 1
 * position p against block 2 position m - 1 - p.  Inverse, each block's m-point inverse Y_r gives
 * x[t] = Y_0[t] + e^(2 pi i t / n) Y_1[t] + e^(4 pi i t / n) Y_2[t], needed for t < nout <= m only. */
static void autocorrelate_pair(const Plan *p, const float *x1, const float *x2, Py_ssize_t nx, float *r1, float *r2,
                               Py_ssize_t nout) {
    int n = p->n, m = p->m;
    fft_real *re = p->re, *im = p->im;
    for (Py_ssize_t i = 0; i < nx; i++) re[i] = x1[i], im[i] = x2 ? x2[i] : 0.0f;
    memset(re + nx, 0, sizeof(fft_real) * (size_t)(n - nx));
    memset(im + nx, 0, sizeof(fft_real) * (size_t)(n - nx));
    if (n == m) {
        fft_forward_dif(p, re, im, n);
        block_power(re, im, n);
        fft_inverse_dit(p, re, im, n);
    } else {
        const fft_real half_root3 = 0.8660254037844386f;
        const fft_real *c1 = p->tw3, *s1 = p->tw3 + m, *c2 = p->tw3 + 2 * m, *s2 = p->tw3 + 3 * m;
        for (int j = 0; j < m; j++) {
            fft_real ar = re[j], ai = im[j], br = re[j + m], bi = im[j + m], cr = re[j + 2 * m], ci = im[j + 2 * m];
            fft_real sr = br + cr, si = bi + ci, dr = br - cr, di = bi - ci;
            fft_real tr = ar - 0.5f * sr, ti = ai - 0.5f * si, ur = half_root3 * di, ui = -half_root3 * dr;
            fft_real y1r = tr + ur, y1i = ti + ui, y2r = tr - ur, y2i = ti - ui; /* before the twiddles */
            re[j] = ar + sr, im[j] = ai + si;
            re[j + m] = y1r * c1[j] + y1i * s1[j], im[j + m] = y1i * c1[j] - y1r * s1[j];
            re[j + 2 * m] = y2r * c2[j] + y2i * s2[j], im[j + 2 * m] = y2i * c2[j] - y2r * s2[j];
        }
        for (int r = 0; r < 3; r++) fft_forward_dif(p, re + r * m, im + r * m, m);
        block_power(re, im, m);
        for (int a = 0; a < m; a++) pair_power(re, im, m + a, 3 * m - 1 - a);
        for (int r = 0; r < 3; r++) fft_inverse_dit(p, re + r * m, im + r * m, m);
        for (Py_ssize_t t = 0; t < nout; t++) {
            fft_real y1r = re[t + m], y1i = im[t + m], y2r = re[t + 2 * m], y2i = im[t + 2 * m];
            re[t] += y1r * c1[t] - y1i * s1[t] + y2r * c2[t] - y2i * s2[t];
            im[t] += y1r * s1[t] + y1i * c1[t] + y2r * s2[t] + y2i * c2[t];
        }
    }
    fft_real scale = 1.0f / (fft_real)n;
    for (Py_ssize_t t = 0; t < nout; t++) r1[t] = re[t] * scale;
    if (x2)
        for (Py_ssize_t t = 0; t < nout; t++) r2[t] = im[t] * scale;
}

/* n a power of two >= 4, or three times one (then nout <= n / 3: the lags of the first third only) */
static int fft_length_ok(long n, Py_ssize_t nout) {
    long m = n % 3 == 0 ? n / 3 : n;
    return m >= 4 && (m & (m - 1)) == 0 && (m == n || nout <= m);
}

/* autocorrelation(x, n, out): out[tau] = sum_j x[j] x[j + tau] for tau < len(out), x (float32) zero-padded
 * to n >= len(x) + len(out) (no circular wrap-around at those lags), n as fft_length_ok. */
static PyObject *autocorrelation(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 3) {
        PyErr_SetString(PyExc_TypeError, "autocorrelation: expected 3 arguments");
        return NULL;
    }
    long n = PyLong_AsLong(args[1]);
    if (n == -1 && PyErr_Occurred()) return NULL;
    Py_buffer x, out;
    if (PyObject_GetBuffer(args[0], &x, PyBUF_C_CONTIGUOUS) < 0) return NULL;
    if (PyObject_GetBuffer(args[2], &out, PyBUF_C_CONTIGUOUS | PyBUF_WRITABLE) < 0) {
        PyBuffer_Release(&x);
        return NULL;
    }
    Py_ssize_t nx = x.len / (Py_ssize_t)sizeof(float), nout = out.len / (Py_ssize_t)sizeof(float);
    const Plan *p = NULL;
    if (x.itemsize != sizeof(float) || out.itemsize != sizeof(float) || !fft_length_ok(n, nout) ||
        nx + nout > n) {
        PyErr_SetString(PyExc_ValueError, "autocorrelation: expected float32 x and out with len(x) + len(out) "
                                          "<= n, n a power of two >= 4 or three times one (then len(out) <= n / 3)");
    } else {
        p = plan_for((int)n);
    }
    if (!p) {
        PyBuffer_Release(&x);
        PyBuffer_Release(&out);
        return NULL;
    }
    autocorrelate_pair(p, (const float *)x.buf, NULL, nx, (float *)out.buf, NULL, nout);
    PyBuffer_Release(&x);
    PyBuffer_Release(&out);
    Py_RETURN_NONE;
}

/* The candidates of one frame from r = its autocorrelation r_a at lags 0 .. top (overwritten):
 * r_x = r_a / r_w / r_a(0) through inverse_r, candidate picking; returns how many. */
static int pick_from_autocorrelation(float *r, Py_ssize_t top, float local_peak, const float *inverse_r,
                                     const PickParams *pp, Peak *peaks, double *freq, double *strength) {
    float energy = r[0];
    if (!(energy > 0.0f) || local_peak == 0.0f) return 0;
    float scale = (float)(1.0 / (double)energy);
    for (Py_ssize_t t = 0; t <= top; t++) r[t] = r[t] * inverse_r[t] * scale;
    return pick_row(r, top + 1, pp, peaks, freq, strength);
}

/* The candidates of one centred, windowed frame buf[0 .. length) (buf has room for top + 1 lags after it). */
static int search_windowed(const Plan *plan, float *buf, Py_ssize_t length, Py_ssize_t top, float local_peak,
                           const float *inverse_r, const PickParams *pp, Peak *peaks, double *freq,
                           double *strength) {
    float *r = buf + length;
    autocorrelate_pair(plan, buf, NULL, length, r, NULL, top + 1);
    return pick_from_autocorrelation(r, top, local_peak, inverse_r, pp, peaks, freq, strength);
}

/* frame_candidates(frame, local_mean, global_peak, window, peak_lo, peak_hi, always_unvoiced_below,
 * inverse_window_r, n, *pick params) -> (frequencies, strengths, relative_peak): all of
 * AutocorrelationPitch.candidate_lists for one float64 frame (window_length samples), in its order of
 * operations: centre and window in single precision, local peak over [peak_lo, peak_hi), skip frames too
 * quiet to be voiced, autocorrelation (n-point FFT), r_x = r_a / r_w / r_a(0), candidate picking. */
static PyObject *frame_candidates(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 21) {
        PyErr_SetString(PyExc_TypeError, "frame_candidates: expected 21 arguments");
        return NULL;
    }
    double local_mean = PyFloat_AsDouble(args[1]), global_peak = PyFloat_AsDouble(args[2]);
    Py_ssize_t peak_lo = PyLong_AsSsize_t(args[4]), peak_hi = PyLong_AsSsize_t(args[5]);
    double always_unvoiced_below = PyFloat_AsDouble(args[6]);
    long n = PyLong_AsLong(args[8]);
    if (PyErr_Occurred()) return NULL;
    Py_buffer frame, window, inverse_r, sinc;
    PickParams pp;
    PyObject *result = NULL;
    float *buf = NULL;
    double *out = NULL;
    Peak *peaks = NULL;
    if (PyObject_GetBuffer(args[0], &frame, PyBUF_C_CONTIGUOUS) < 0) return NULL;
    if (PyObject_GetBuffer(args[3], &window, PyBUF_C_CONTIGUOUS) < 0) goto fail_frame;
    if (PyObject_GetBuffer(args[7], &inverse_r, PyBUF_C_CONTIGUOUS) < 0) goto fail_window;
    if (parse_pick_params(args + 9, &pp, &sinc) < 0) goto fail_inverse;
    Py_ssize_t length = frame.len / (Py_ssize_t)sizeof(double);
    Py_ssize_t top = pp.max_lag < pp.hi + pp.sinc_depth ? pp.max_lag : pp.hi + pp.sinc_depth;
    if (frame.itemsize != sizeof(double) || window.itemsize != sizeof(float) || inverse_r.itemsize != sizeof(float) ||
        window.len / (Py_ssize_t)sizeof(float) != length || inverse_r.len / (Py_ssize_t)sizeof(float) <= top ||
        peak_lo < 0 || peak_hi > length || peak_hi <= peak_lo || !fft_length_ok(n, top + 1) ||
        length + top + 1 > n) {
        PyErr_SetString(PyExc_ValueError, "frame_candidates: expected a float64 frame, a float32 window of its "
                                          "length, float32 1/r_w past the last lag, n >= frame + lags a power of two or "
                                          "three times one (lags <= n / 3)");
        goto done;
    }
    const Plan *plan = plan_for((int)n);
    buf = PyMem_Malloc(sizeof(float) * (size_t)(length + top + 1));
    out = PyMem_Malloc(sizeof(double) * 2 * (size_t)pp.slots);
    peaks = PyMem_Malloc(sizeof(Peak) * (size_t)(pp.slots + 1));
    if (!plan || !buf || !out || !peaks) {
        if (!PyErr_Occurred()) PyErr_NoMemory();
        goto done;
    }
    const double *xs = (const double *)frame.buf;
    const float *ws = (const float *)window.buf;
    float mean32 = (float)local_mean, local_peak = 0.0f;
    for (Py_ssize_t j = 0; j < length; j++) {
        buf[j] = (float)(xs[j] - (double)mean32) * ws[j];
        if (j >= peak_lo && j < peak_hi && fabsf(buf[j]) > local_peak) local_peak = fabsf(buf[j]);
    }
    double peak = (double)local_peak;
    double relative_peak = global_peak > 0 ? (peak / global_peak < 1.0 ? peak / global_peak : 1.0) : 0.0;
    int m = relative_peak >= always_unvoiced_below ? search_windowed(plan, buf, length, top, local_peak,
                                                                     (const float *)inverse_r.buf, &pp, peaks, out,
                                                                     out + pp.slots) : 0;
    PyObject *fl = list_from(out, m), *sl = fl ? list_from(out + pp.slots, m) : NULL;
    if (fl && sl) result = Py_BuildValue("(OOd)", fl, sl, relative_peak);
    Py_XDECREF(fl);
    Py_XDECREF(sl);
done:
    PyMem_Free(buf);
    PyMem_Free(out);
    PyMem_Free(peaks);
    PyBuffer_Release(&sinc);
fail_inverse:
    PyBuffer_Release(&inverse_r);
fail_window:
    PyBuffer_Release(&window);
fail_frame:
    PyBuffer_Release(&frame);
    return result;
}

/* The frames of a batch candidate search: rows of a matrix with their local means (batch_candidates), or
 * windows of one signal at given starts, their local means summed from it (signal_candidates). */
typedef struct {
    const float *base;
    Py_ssize_t length;       /* window length */
    const long long *starts; /* NULL: frame k is row k of base (rows x length) */
    const double *means;     /* NULL: mean of base[start + mean_offset ..] over mean_count samples */
    Py_ssize_t mean_offset, mean_count;
} FrameSource;

/* Candidates of `rows` frames into rows of the zeroed float64 outputs (rows x slots) and relative (rows):
 * centre (single precision, as the numpy path) and window each frame, skip frames too quiet to be voiced,
 * and search the others two by two through one complex transform. */
static int candidates_core(const FrameSource *src, Py_ssize_t rows, const double *gpeak, const float *ws,
                           Py_ssize_t peak_lo, Py_ssize_t peak_hi, double always_unvoiced_below, const float *inv,
                           long n, const PickParams *pp, double *freq, double *strength, double *relative) {
    Py_ssize_t length = src->length;
    Py_ssize_t top = pp->max_lag < pp->hi + pp->sinc_depth ? pp->max_lag : pp->hi + pp->sinc_depth;
    const Plan *plan = plan_for((int)n);
    /* two slots of a windowed frame and its lags: frames to search go through the transform in pairs */
    Py_ssize_t stride = length + top + 1;
    float *buf = PyMem_Malloc(sizeof(float) * (size_t)(2 * stride));
    Peak *peaks = PyMem_Malloc(sizeof(Peak) * (size_t)(pp->slots + 1));
    if (!plan || !buf || !peaks) {
        PyMem_Free(buf);
        PyMem_Free(peaks);
        if (!PyErr_Occurred()) PyErr_NoMemory();
        return -1;
    }
    Py_ssize_t waiting = -1; /* a windowed frame in slot 0, not searched yet */
    float waiting_peak = 0.0f;
    for (Py_ssize_t k = 0; k <= rows; k++) {
        float *slot = buf + (waiting < 0 ? 0 : stride), local_peak = 0.0f;
        if (k < rows) {
            const float *xs = src->base + (src->starts ? (Py_ssize_t)src->starts[k] : k * length);
            double mean = 0.0;
            if (src->means) {
                mean = src->means[k];
            } else {
                const float *ms = xs + src->mean_offset;
                for (Py_ssize_t j = 0; j < src->mean_count; j++) mean += (double)ms[j];
                mean /= (double)src->mean_count;
            }
            float mean32 = (float)mean;
            for (Py_ssize_t j = 0; j < length; j++) slot[j] = (xs[j] - mean32) * ws[j];
            for (Py_ssize_t j = peak_lo; j < peak_hi; j++)
                if (fabsf(slot[j]) > local_peak) local_peak = fabsf(slot[j]);
            double peak = (double)local_peak, g = gpeak[k];
            relative[k] = g > 0 ? (peak / g < 1.0 ? peak / g : 1.0) : 0.0;
            if (relative[k] < always_unvoiced_below) continue;
            if (waiting < 0) {
                waiting = k, waiting_peak = local_peak;
                continue;
            }
        } else if (waiting < 0) {
            break;
        }
        float *r0 = buf + length, *r1 = buf + stride + length;
        autocorrelate_pair(plan, buf, k < rows ? buf + stride : NULL, length, r0, r1, top + 1);
        pick_from_autocorrelation(r0, top, waiting_peak, inv, pp, peaks, freq + waiting * pp->slots,
                                  strength + waiting * pp->slots);
        if (k < rows)
            pick_from_autocorrelation(r1, top, local_peak, inv, pp, peaks, freq + k * pp->slots,
                                      strength + k * pp->slots);
        waiting = -1;
    }
    PyMem_Free(buf);
    PyMem_Free(peaks);
    return 0;
}

/* batch_candidates(frames, local_means, global_peaks, window, peak_lo, peak_hi, always_unvoiced_below,
 * inverse_window_r, n, freq_out, strength_out, relative_out, *pick params) -> None: frame_candidates for each
 * row of a float32 matrix of raw frames (AutocorrelationPitch.candidates: centred in single precision as the
 * numpy path does), written to rows of the zeroed float64 outputs (frames x slots) and relative_out.
 *
 * signal_candidates(samples, starts, mean_offset, mean_count, global_peaks, window, peak_lo, peak_hi,
 * always_unvoiced_below, inverse_window_r, n, freq_out, strength_out, relative_out, *pick params) -> None: the
 * same for the windows samples[start .. start + len(window)) of a float32 signal (int64 starts), each frame's
 * local mean the mean of samples[start + mean_offset ..] over mean_count samples (summed in double precision):
 * AutocorrelationPitch.frame_samples and candidates without the frame matrix. */
static PyObject *search_batch(PyObject *const *args, Py_ssize_t nargs, int from_signal) {
    const char *name = from_signal ? "signal_candidates" : "batch_candidates";
    Py_ssize_t expected = from_signal ? 26 : 24, shift = from_signal ? 2 : 0; /* signal: 2 more leading args */
    if (nargs != expected) {
        PyErr_Format(PyExc_TypeError, "%s: expected %zd arguments", name, expected);
        return NULL;
    }
    Py_ssize_t mean_offset = 0, mean_count = 0;
    if (from_signal) {
        mean_offset = PyLong_AsSsize_t(args[2]);
        mean_count = PyLong_AsSsize_t(args[3]);
    }
    Py_ssize_t peak_lo = PyLong_AsSsize_t(args[4 + shift]), peak_hi = PyLong_AsSsize_t(args[5 + shift]);
    double always_unvoiced_below = PyFloat_AsDouble(args[6 + shift]);
    long n = PyLong_AsLong(args[8 + shift]);
    if (PyErr_Occurred()) return NULL;
    /* frames or samples, means or starts, peaks, window, 1 / r_w, freq_out, strength_out, relative_out */
    Py_buffer bufs[8], sinc;
    int got = 0;
    static const int writable[8] = {0, 0, 0, 0, 0, 1, 1, 1};
    const int index[8] = {0, 1, 2 + (int)shift, 3 + (int)shift, 7 + (int)shift, 9 + (int)shift, 10 + (int)shift,
                          11 + (int)shift};
    PyObject *result = NULL;
    for (; got < 8; got++) {
        int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable[got] ? PyBUF_WRITABLE : 0);
        if (PyObject_GetBuffer(args[index[got]], &bufs[got], flags) < 0) goto release;
    }
    PickParams pp;
    if (parse_pick_params(args + 12 + shift, &pp, &sinc) < 0) goto release;
    Py_buffer *frames = &bufs[0], *second = &bufs[1], *gpeaks = &bufs[2], *window = &bufs[3], *inverse_r = &bufs[4];
    Py_buffer *fo = &bufs[5], *so = &bufs[6], *ro = &bufs[7];
    Py_ssize_t length = window->len / (Py_ssize_t)sizeof(float);
    Py_ssize_t rows = ro->len / (Py_ssize_t)sizeof(double);
    Py_ssize_t top = pp.max_lag < pp.hi + pp.sinc_depth ? pp.max_lag : pp.hi + pp.sinc_depth;
    int ok = frames->itemsize == sizeof(float) && window->itemsize == sizeof(float) &&
             inverse_r->itemsize == sizeof(float) && second->itemsize == 8 && second->len == ro->len &&
             gpeaks->len == ro->len && fo->len == so->len && fo->len == rows * pp.slots * (Py_ssize_t)sizeof(double) &&
             inverse_r->len / (Py_ssize_t)sizeof(float) > top && peak_lo >= 0 && peak_hi <= length &&
             peak_hi > peak_lo && fft_length_ok(n, top + 1) && length + top + 1 <= n;
    FrameSource src = {(const float *)frames->buf, length, NULL, NULL, mean_offset, mean_count};
    if (ok && from_signal) { /* every window and mean span inside the samples */
        Py_ssize_t nx = frames->len / (Py_ssize_t)sizeof(float);
        const long long *starts = (const long long *)second->buf;
        ok = second->format && !strchr(second->format, 'd') && mean_count > 0; /* int64, not float64 */
        for (Py_ssize_t k = 0; ok && k < rows; k++) {
            Py_ssize_t s0 = (Py_ssize_t)starts[k];
            ok = s0 >= 0 && s0 + length <= nx && s0 + mean_offset >= 0 && s0 + mean_offset + mean_count <= nx;
        }
        src.starts = starts;
    } else if (ok) {
        ok = second->format && strchr(second->format, 'd') &&
             frames->len == rows * length * (Py_ssize_t)sizeof(float);
        src.means = (const double *)second->buf;
    }
    if (!ok) {
        PyErr_Format(PyExc_ValueError, "%s: expected float32 %s, %s, float64 peaks and relative_out (rows) and "
                     "outputs (rows x slots), n a power of two or three times one", name,
                     from_signal ? "samples holding every window and mean span" : "frames (rows x window)",
                     from_signal ? "int64 starts" : "float64 means");
        goto release_sinc;
    }
    if (candidates_core(&src, rows, (const double *)gpeaks->buf, (const float *)window->buf, peak_lo, peak_hi,
                        always_unvoiced_below, (const float *)inverse_r->buf, n, &pp, (double *)fo->buf,
                        (double *)so->buf, (double *)ro->buf) == 0) {
        result = Py_None;
        Py_INCREF(result);
    }
release_sinc:
    PyBuffer_Release(&sinc);
release:
    for (int i = 0; i < got; i++) PyBuffer_Release(&bufs[i]);
    return result;
}

static PyObject *batch_candidates(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    return search_batch(args, nargs, 0);
}

static PyObject *signal_candidates(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    return search_batch(args, nargs, 1);
}

/* ---------------------------------------------------------------------------------------------- */
/* window_sums(samples, start, window, coefficient) -> (sum w y^2, sum y, sum w y) over the window   */
/* starting at samples[start], y[j] = x[j] - coefficient * x[j - 1] (coefficient 0: y = x): one frame */
/* of intensity.py's frame_db / emphasized_frame_db (the online hot path) in one pass.               */
static PyObject *window_sums(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 4) {
        PyErr_SetString(PyExc_TypeError, "window_sums: expected 4 arguments");
        return NULL;
    }
    Py_ssize_t start = PyLong_AsSsize_t(args[1]);
    double coefficient = PyFloat_AsDouble(args[3]);
    if (PyErr_Occurred()) return NULL;
    Py_buffer x, w;
    if (PyObject_GetBuffer(args[0], &x, PyBUF_C_CONTIGUOUS) < 0) return NULL;
    if (PyObject_GetBuffer(args[2], &w, PyBUF_C_CONTIGUOUS) < 0) {
        PyBuffer_Release(&x);
        return NULL;
    }
    Py_ssize_t nx = x.len / (Py_ssize_t)sizeof(double), nw = w.len / (Py_ssize_t)sizeof(double);
    PyObject *result = NULL;
    if (x.itemsize != sizeof(double) || w.itemsize != sizeof(double) || start < (coefficient != 0.0) ||
        start + nw > nx) {
        PyErr_SetString(PyExc_ValueError, "window_sums: expected float64 samples and window, the window (and "
                                          "the sample before it when pre-emphasising) inside the samples");
    } else {
        const double *xs = (const double *)x.buf + start, *ws = (const double *)w.buf;
        double sq = 0.0, sum = 0.0, weighted = 0.0;
        for (Py_ssize_t j = 0; j < nw; j++) {
            double y = coefficient != 0.0 ? xs[j] - coefficient * xs[j - 1] : xs[j];
            double wy = ws[j] * y;
            sq += wy * y;
            sum += y;
            weighted += wy;
        }
        result = Py_BuildValue("(ddd)", sq, sum, weighted);
    }
    PyBuffer_Release(&x);
    PyBuffer_Release(&w);
    return result;
}

/* ---------------------------------------------------------------------------------------------- */
/* window_levels(samples, centres, window, coefficient, subtract_mean, valid_lo, valid_hi, out):       */
/* intensity.py's frames_db (coefficient 0) or emphasized_db for many frames, windows clipped to the   */
/* samples [valid_lo, valid_hi) (and to the array): per whole window one pass for the three sums.     */
/* Four interleaved partial sums per quantity: independent additions the compiler can pair into SIMD   */
/* lanes (it may not reorder one running sum; the rounding differs from numpy's by ~1e-15 relative).  */

static void level_sums(const double *restrict xs, const double *restrict ws, Py_ssize_t nw, double coefficient,
                       double *sq_out, double *sum_out, double *weighted_out) {
    double sq[4] = {0, 0, 0, 0}, sum[4] = {0, 0, 0, 0}, wsum[4] = {0, 0, 0, 0};
    Py_ssize_t j = 0;
    if (coefficient == 0.0) {
        for (; j + 4 <= nw; j += 4) {
            for (int l = 0; l < 4; l++) {
                double y = xs[j + l], wy = ws[j + l] * y;
                sq[l] += wy * y, sum[l] += y, wsum[l] += wy;
            }
        }
    } else {
        for (; j + 4 <= nw; j += 4) {
            for (int l = 0; l < 4; l++) {
                double y = xs[j + l] - coefficient * xs[j + l - 1], wy = ws[j + l] * y;
                sq[l] += wy * y, sum[l] += y, wsum[l] += wy;
            }
        }
    }
    for (; j < nw; j++) {
        double y = coefficient != 0.0 ? xs[j] - coefficient * xs[j - 1] : xs[j], wy = ws[j] * y;
        sq[0] += wy * y, sum[0] += y, wsum[0] += wy;
    }
    *sq_out = (sq[0] + sq[1]) + (sq[2] + sq[3]);
    *sum_out = (sum[0] + sum[1]) + (sum[2] + sum[3]);
    *weighted_out = (wsum[0] + wsum[1]) + (wsum[2] + wsum[3]);
}

/* sum w y^2 alone (level_sums' first sum, the same partial sums): a curve without its mean subtracted */
static double level_power(const double *restrict xs, const double *restrict ws, Py_ssize_t nw, double coefficient) {
    double sq[4] = {0, 0, 0, 0};
    Py_ssize_t j = 0;
    if (coefficient == 0.0) {
        for (; j + 4 <= nw; j += 4)
            for (int l = 0; l < 4; l++) sq[l] += ws[j + l] * xs[j + l] * xs[j + l];
    } else {
        for (; j + 4 <= nw; j += 4) {
            for (int l = 0; l < 4; l++) {
                double y = xs[j + l] - coefficient * xs[j + l - 1];
                sq[l] += ws[j + l] * y * y;
            }
        }
    }
    for (; j < nw; j++) {
        double y = coefficient != 0.0 ? xs[j] - coefficient * xs[j - 1] : xs[j];
        sq[0] += ws[j] * y * y;
    }
    return (sq[0] + sq[1]) + (sq[2] + sq[3]);
}

/* dB of a window's power sum over its weights (re (2e-5 Pa)^2, -300 dB below 1e-30), as intensity.py */
static double level_db(double power, double weight) {
    double level = (power > 0.0 ? power : 0.0) / weight / 4e-10;
    return level < 1e-30 ? -300.0 : 10.0 * log10(level);
}

/* dB of the frame whose window starts at `start`, clipped to [first, valid_hi) (window_levels' per frame) */
static double frame_level(const double *xs, const double *ws, Py_ssize_t nw, double window_sum, Py_ssize_t start,
                          Py_ssize_t first, Py_ssize_t valid_hi, double coefficient, int subtract_mean) {
    Py_ssize_t lo = start > first ? start : first, hi = start + nw < valid_hi ? start + nw : valid_hi;
    if (hi <= lo) return -300.0;
    if (lo == start && hi == start + nw && !subtract_mean) /* the whole window: one sum */
        return level_db(level_power(xs + start, ws, nw, coefficient), window_sum);
    if (lo == start && hi == start + nw) { /* the whole window: one pass */
        double power, total, weighted;
        level_sums(xs + start, ws, nw, coefficient, &power, &total, &weighted);
        double mean = total / (double)nw; /* sum w (y - m)^2 with m the plain mean of the window */
        power += -2.0 * mean * weighted + mean * mean * window_sum;
        return level_db(power, window_sum);
    }
    /* clipped at the signal's ends (a few frames): the mean first, as the numpy path */
    const double *wk = ws + (lo - start);
    double mean = 0.0, power = 0.0, weight = 0.0;
    if (subtract_mean) {
        for (Py_ssize_t j = lo; j < hi; j++) mean += coefficient != 0.0 ? xs[j] - coefficient * xs[j - 1] : xs[j];
        mean /= (double)(hi - lo);
    }
    for (Py_ssize_t j = lo; j < hi; j++) {
        double y = (coefficient != 0.0 ? xs[j] - coefficient * xs[j - 1] : xs[j]) - mean;
        power += wk[j - lo] * y * y, weight += wk[j - lo];
    }
    return level_db(power, weight);
}

/* The plain curve's three sums (level_sums, coefficient 0) and the pre-emphasised curve's sum w y^2
 * (level_power) of one whole window in one pass over its samples: the same partial sums, the same values. */
static void level_pair_sums(const double *restrict xs, const double *restrict ws, Py_ssize_t nw, double coefficient,
                            double *sq_out, double *sum_out, double *weighted_out, double *emphasized_out) {
    double sq[4] = {0, 0, 0, 0}, sum[4] = {0, 0, 0, 0}, wsum[4] = {0, 0, 0, 0}, esq[4] = {0, 0, 0, 0};
    Py_ssize_t j = 0;
    for (; j + 4 <= nw; j += 4) {
        for (int l = 0; l < 4; l++) {
            double y = xs[j + l], wy = ws[j + l] * y, e = y - coefficient * xs[j + l - 1];
            sq[l] += wy * y, sum[l] += y, wsum[l] += wy;
            esq[l] += ws[j + l] * e * e;
        }
    }
    for (; j < nw; j++) {
        double y = xs[j], wy = ws[j] * y, e = y - coefficient * xs[j - 1];
        sq[0] += wy * y, sum[0] += y, wsum[0] += wy;
        esq[0] += ws[j] * e * e;
    }
    *sq_out = (sq[0] + sq[1]) + (sq[2] + sq[3]);
    *sum_out = (sum[0] + sum[1]) + (sum[2] + sum[3]);
    *weighted_out = (wsum[0] + wsum[1]) + (wsum[2] + wsum[3]);
    *emphasized_out = (esq[0] + esq[1]) + (esq[2] + esq[3]);
}

/* window_levels(samples, centres, window, coefficient, subtract_mean, valid_lo, valid_hi, out
 * [, emphasis, emphasized_out]): with the two last arguments also the pre-emphasised curve without its mean
 * (coefficient `emphasis`, as a call with those settings would give), from the same pass over each window. */
static PyObject *window_levels(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 8 && nargs != 10) {
        PyErr_SetString(PyExc_TypeError, "window_levels: expected 8 or 10 arguments");
        return NULL;
    }
    int pair = nargs == 10;
    double coefficient = PyFloat_AsDouble(args[3]), emphasis = pair ? PyFloat_AsDouble(args[8]) : 0.0;
    int subtract_mean = PyObject_IsTrue(args[4]);
    Py_ssize_t valid_lo = PyLong_AsSsize_t(args[5]), valid_hi = PyLong_AsSsize_t(args[6]);
    if (PyErr_Occurred() || subtract_mean < 0) return NULL;
    Py_buffer x, c, w, o, e;
    if (PyObject_GetBuffer(args[0], &x, PyBUF_C_CONTIGUOUS) < 0) return NULL;
    if (PyObject_GetBuffer(args[1], &c, PyBUF_C_CONTIGUOUS) < 0) goto fail_x;
    if (PyObject_GetBuffer(args[2], &w, PyBUF_C_CONTIGUOUS) < 0) goto fail_c;
    if (PyObject_GetBuffer(args[7], &o, PyBUF_C_CONTIGUOUS | PyBUF_WRITABLE) < 0) goto fail_w;
    if (PyObject_GetBuffer(pair ? args[9] : args[7], &e, PyBUF_C_CONTIGUOUS | PyBUF_WRITABLE) < 0) goto fail_o;
    Py_ssize_t nx = x.len / (Py_ssize_t)sizeof(double), nw = w.len / (Py_ssize_t)sizeof(double);
    Py_ssize_t n = c.len / (Py_ssize_t)sizeof(long long), half = (nw - 1) / 2;
    /* the valid range within the samples; pre-emphasis needs the sample before each one used */
    Py_ssize_t first = valid_lo > (coefficient != 0.0) ? valid_lo : (coefficient != 0.0);
    Py_ssize_t emphasis_first = valid_lo > (emphasis != 0.0) ? valid_lo : (emphasis != 0.0);
    if (valid_hi > nx) valid_hi = nx;
    if (x.itemsize != sizeof(double) || w.itemsize != sizeof(double) || c.itemsize != sizeof(long long) ||
        o.itemsize != sizeof(double) || o.len != n * (Py_ssize_t)sizeof(double) || nw % 2 != 1 ||
        e.itemsize != sizeof(double) || e.len != o.len) {
        PyErr_SetString(PyExc_ValueError, "window_levels: expected float64 samples, window (odd length) and outs, "
                                          "int64 centres (as many as each out)");
        PyBuffer_Release(&e);
        PyBuffer_Release(&o);
        goto fail_w;
    }
    const long long *centres = (const long long *)c.buf;
    const double *xs = (const double *)x.buf, *ws = (const double *)w.buf;
    double *out = (double *)o.buf, *emphasized = (double *)e.buf, window_sum = 0.0;
    for (Py_ssize_t j = 0; j < nw; j++) window_sum += ws[j];
    for (Py_ssize_t k = 0; k < n; k++) {
        Py_ssize_t start = (Py_ssize_t)centres[k] - half;
        if (pair && coefficient == 0.0 && start >= first && start >= emphasis_first && start >= 1 &&
            start + nw <= valid_hi) { /* both whole windows: one pass */
            double power, total, weighted, emphasized_power;
            level_pair_sums(xs + start, ws, nw, emphasis, &power, &total, &weighted, &emphasized_power);
            if (subtract_mean) {
                double mean = total / (double)nw;
                power += -2.0 * mean * weighted + mean * mean * window_sum;
            }
            out[k] = level_db(power, window_sum);
            emphasized[k] = level_db(emphasized_power, window_sum);
            continue;
        }
        out[k] = frame_level(xs, ws, nw, window_sum, start, first, valid_hi, coefficient, subtract_mean);
        if (pair) emphasized[k] = frame_level(xs, ws, nw, window_sum, start, emphasis_first, valid_hi, emphasis, 0);
    }
    PyBuffer_Release(&e);
    PyBuffer_Release(&o);
    PyBuffer_Release(&w);
    PyBuffer_Release(&c);
    PyBuffer_Release(&x);
    Py_RETURN_NONE;
fail_o:
    PyBuffer_Release(&o);
fail_w:
    PyBuffer_Release(&w);
fail_c:
    PyBuffer_Release(&c);
fail_x:
    PyBuffer_Release(&x);
    return NULL;
}

/* ---------------------------------------------------------------------------------------------- */
/* segment_frames(levels, voiced, curve, silence_threshold_db, reference_decay_db, min_frames,         */
/* shallow_min_frames, radius, min_peak_prominence_db, deep_trough_db, deep_trough_rise_db,            */
/* shallow_trough_rise_db) -> [(start, end, peak, start_at_trough, end_at_trough), ...]: the syllables */
/* of syllables.segment_offline, i.e. ProgressiveSegmenter.push_frame over every frame and finish     */
/* (offline nothing closes early), with its comparisons in the same order.                            */

typedef struct {
    Py_ssize_t min_frames, shallow_min_frames, radius;
    double prominence, deep, deep_rise, shallow_rise;
} TroughRule;

/* ProgressiveSegmenter._closes_at_trough (active frames) and _inactive_closes (active = 0: a loud        */
/* inactive frame k also closes at a qualifying trough, whatever its rise, if it is not below it and the   */
/* piece from the trough to it is a fragment)                                                             */
static int closes_at_trough(const TroughRule *rule, Py_ssize_t start, Py_ssize_t peak, double peak_db,
                            Py_ssize_t trough, double trough_db, double level, Py_ssize_t k, int active) {
    if (trough - start < rule->min_frames) return 0;
    double depth = peak_db - trough_db, rise = level - trough_db, need;
    if (depth >= (rule->prominence > rule->deep ? rule->prominence : rule->deep)) {
        need = rule->deep_rise;
    } else {
        if (trough - peak < rule->radius || trough - start < rule->shallow_min_frames || depth < rule->prominence)
            return 0;
        need = rule->shallow_rise;
    }
    return rise >= need || (!active && rise >= 0.0 && k - trough < rule->min_frames);
}

static int append_span(PyObject *spans, Py_ssize_t start, Py_ssize_t end, Py_ssize_t peak, int at_start,
                       int at_end) {
    PyObject *span = Py_BuildValue("(nnnOO)", start, end, peak, at_start ? Py_True : Py_False,
                                   at_end ? Py_True : Py_False);
    if (!span) return -1;
    int failed = PyList_Append(spans, span);
    Py_DECREF(span);
    return failed;
}

static PyObject *segment_frames(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 12) {
        PyErr_SetString(PyExc_TypeError, "segment_frames: expected 12 arguments");
        return NULL;
    }
    double silence_db = PyFloat_AsDouble(args[3]), decay_db = PyFloat_AsDouble(args[4]);
    TroughRule rule = {PyLong_AsSsize_t(args[5]), PyLong_AsSsize_t(args[6]), PyLong_AsSsize_t(args[7]),
                       PyFloat_AsDouble(args[8]), PyFloat_AsDouble(args[9]), PyFloat_AsDouble(args[10]),
                       PyFloat_AsDouble(args[11])};
    if (PyErr_Occurred()) return NULL;
    Py_buffer lb, vb, cb;
    if (PyObject_GetBuffer(args[0], &lb, PyBUF_C_CONTIGUOUS) < 0) return NULL;
    if (PyObject_GetBuffer(args[1], &vb, PyBUF_C_CONTIGUOUS) < 0) {
        PyBuffer_Release(&lb);
        return NULL;
    }
    if (PyObject_GetBuffer(args[2], &cb, PyBUF_C_CONTIGUOUS) < 0) {
        PyBuffer_Release(&lb);
        PyBuffer_Release(&vb);
        return NULL;
    }
    Py_ssize_t n = lb.len / (Py_ssize_t)sizeof(double);
    PyObject *spans = NULL;
    if (lb.itemsize != sizeof(double) || cb.itemsize != sizeof(double) || vb.itemsize != 1 || cb.len != lb.len ||
        vb.len != n) {
        PyErr_SetString(PyExc_ValueError, "segment_frames: expected float64 levels and curve and a bool voiced "
                                          "array, all of one length");
        goto done;
    }
    spans = PyList_New(0);
    if (!spans) goto done;
    const double *levels = (const double *)lb.buf, *curve = (const double *)cb.buf;
    const unsigned char *voiced = (const unsigned char *)vb.buf;
    double reference = -INFINITY, peak_db = -INFINITY, trough_db = INFINITY;
    int in_run = 0, start_at_trough = 0;
    Py_ssize_t start = 0, peak = 0, trough = -1;
    for (Py_ssize_t k = 0; k < n; k++) {
        double level = levels[k], decayed = reference - decay_db;
        reference = level >= decayed ? level : decayed;
        int loud = level > reference - silence_db;
        double v = curve[k];
        if (!(voiced[k] && loud)) {
            if (in_run) {
                if (loud && trough >= 0 &&
                    closes_at_trough(&rule, start, peak, peak_db, trough, trough_db, v, k, 0)) {
                    if (append_span(spans, start, trough, peak, start_at_trough, 1) < 0) goto fail;
                    start_at_trough = 1, start = trough;
                }
                in_run = 0;
                if (k - start >= rule.min_frames && append_span(spans, start, k, peak, start_at_trough, 0) < 0)
                    goto fail;
            }
            continue;
        }
        if (!in_run) {
            in_run = 1, start = k, start_at_trough = 0;
            peak = k, peak_db = v, trough = -1, trough_db = INFINITY;
            continue;
        }
        if (trough >= 0 && closes_at_trough(&rule, start, peak, peak_db, trough, trough_db, v, k, 1)) {
            if (append_span(spans, start, trough, peak, start_at_trough, 1) < 0) goto fail;
            start_at_trough = 1, start = trough;
            peak = k, peak_db = v, trough = -1, trough_db = INFINITY;
        } else if (v >= peak_db) {
            peak = k, peak_db = v, trough = -1, trough_db = INFINITY;
        } else if (v < trough_db) {
            trough = k, trough_db = v;
        }
    }
    if (in_run && n - start >= rule.min_frames && append_span(spans, start, n, peak, start_at_trough, 0) < 0)
        goto fail;
    goto done;
fail:
    Py_CLEAR(spans);
done:
    PyBuffer_Release(&lb);
    PyBuffer_Release(&vb);
    PyBuffer_Release(&cb);
    return spans;
}

/* ---------------------------------------------------------------------------------------------- */
/* decimate(samples, first, count, factor, taps, out): out[m] = sum_t taps[t] samples[first + m factor - h + t] */
/* (h = (len(taps) - 1) / 2): decimation.decimate_at, the filter evaluated at the kept positions only.     */
static PyObject *decimate(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 6) {
        PyErr_SetString(PyExc_TypeError, "decimate: expected 6 arguments");
        return NULL;
    }
    Py_ssize_t first = PyLong_AsSsize_t(args[1]), count = PyLong_AsSsize_t(args[2]);
    Py_ssize_t factor = PyLong_AsSsize_t(args[3]);
    if (PyErr_Occurred()) return NULL;
    Py_buffer x, t, o;
    if (PyObject_GetBuffer(args[0], &x, PyBUF_C_CONTIGUOUS) < 0) return NULL;
    if (PyObject_GetBuffer(args[4], &t, PyBUF_C_CONTIGUOUS) < 0) {
        PyBuffer_Release(&x);
        return NULL;
    }
    if (PyObject_GetBuffer(args[5], &o, PyBUF_C_CONTIGUOUS | PyBUF_WRITABLE) < 0) {
        PyBuffer_Release(&t);
        PyBuffer_Release(&x);
        return NULL;
    }
    Py_ssize_t nx = x.len / (Py_ssize_t)sizeof(double), nt = t.len / (Py_ssize_t)sizeof(double);
    Py_ssize_t half = (nt - 1) / 2, start = first - half;
    PyObject *result = NULL;
    if (x.itemsize != sizeof(double) || t.itemsize != sizeof(double) || o.itemsize != sizeof(double) ||
        nt % 2 != 1 || count < 1 || factor < 1 || o.len != count * (Py_ssize_t)sizeof(double) || start < 0 ||
        start + (count - 1) * factor + nt > nx) {
        PyErr_SetString(PyExc_ValueError, "decimate: expected float64 samples covering every output's taps, float64 "
                                          "taps (odd length) and out (count)");
    } else {
        const double *xs = (const double *)x.buf + start, *ts = (const double *)t.buf;
        double *out = (double *)o.buf;
        for (Py_ssize_t m = 0; m < count; m++, xs += factor) {
            double acc[4] = {0, 0, 0, 0};
            Py_ssize_t j = 0;
            for (; j + 4 <= nt; j += 4)
                for (int l = 0; l < 4; l++) acc[l] += ts[j + l] * xs[j + l];
            for (; j < nt; j++) acc[0] += ts[j] * xs[j];
            out[m] = (acc[0] + acc[1]) + (acc[2] + acc[3]);
        }
        result = Py_None;
        Py_INCREF(result);
    }
    PyBuffer_Release(&o);
    PyBuffer_Release(&t);
    PyBuffer_Release(&x);
    return result;
}

/* running_peaks(samples, begin, ends, peak, decay, out) -> peak: for each frame j the running peak of       */
/* ProsodyStream._running_peak_one: peak = decay * peak, then the max with |samples| over [from, ends[j])    */
/* (from = begin, then the previous end; nothing when ends[j] <= from); returns the last peak.               */
static PyObject *running_peaks(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 6) {
        PyErr_SetString(PyExc_TypeError, "running_peaks: expected 6 arguments");
        return NULL;
    }
    Py_ssize_t from = PyLong_AsSsize_t(args[1]);
    double peak = PyFloat_AsDouble(args[3]), decay = PyFloat_AsDouble(args[4]);
    if (PyErr_Occurred()) return NULL;
    Py_buffer x, e, o;
    if (PyObject_GetBuffer(args[0], &x, PyBUF_C_CONTIGUOUS) < 0) return NULL;
    if (PyObject_GetBuffer(args[2], &e, PyBUF_C_CONTIGUOUS) < 0) {
        PyBuffer_Release(&x);
        return NULL;
    }
    if (PyObject_GetBuffer(args[5], &o, PyBUF_C_CONTIGUOUS | PyBUF_WRITABLE) < 0) {
        PyBuffer_Release(&e);
        PyBuffer_Release(&x);
        return NULL;
    }
    Py_ssize_t nx = x.len / (Py_ssize_t)sizeof(double), n = e.len / (Py_ssize_t)sizeof(long long);
    PyObject *result = NULL;
    const long long *ends = (const long long *)e.buf;
    int ok = x.itemsize == sizeof(double) && e.itemsize == sizeof(long long) && o.itemsize == sizeof(double) &&
             o.len == n * (Py_ssize_t)sizeof(double) && from >= 0;
    for (Py_ssize_t j = 0; ok && j < n; j++) ok = ends[j] <= nx;
    if (!ok) {
        PyErr_SetString(PyExc_ValueError, "running_peaks: expected float64 samples, int64 ends within them, a "
                                          "float64 out per end, begin >= 0");
    } else {
        const double *xs = (const double *)x.buf;
        double *out = (double *)o.buf;
        for (Py_ssize_t j = 0; j < n; j++) {
            peak *= decay;
            Py_ssize_t stop = (Py_ssize_t)ends[j];
            if (stop > from) {
                double m = 0.0;
                for (Py_ssize_t i = from; i < stop; i++) m = fabs(xs[i]) > m ? fabs(xs[i]) : m;
                peak = peak > m ? peak : m;
                from = stop;
            }
            out[j] = peak;
        }
        result = PyFloat_FromDouble(peak);
    }
    PyBuffer_Release(&o);
    PyBuffer_Release(&e);
    PyBuffer_Release(&x);
    return result;
}

static PyMethodDef methods[] = {
    {"local_scores", (PyCFunction)(void (*)(void))local_scores, METH_FASTCALL,
     "Local scores and state frequencies of a batch of frames' candidates (pitch.local_scores)."},
    {"frame_states", (PyCFunction)(void (*)(void))frame_states, METH_FASTCALL,
     "(deltas, log2 F, F) of one frame's states from its candidate lists (pitch.frame_states)."},
    {"decimate", (PyCFunction)(void (*)(void))decimate, METH_FASTCALL,
     "The low-pass filter evaluated at every factor-th position (decimation.decimate_at)."},
    {"running_peaks", (PyCFunction)(void (*)(void))running_peaks, METH_FASTCALL,
     "The decaying running peak of |samples| up to each frame's end (ProsodyStream's, for a batch)."},
    {"frame_candidates", (PyCFunction)(void (*)(void))frame_candidates, METH_FASTCALL,
     "All of AutocorrelationPitch.candidate_lists for one frame: (frequencies, strengths, relative_peak)."},
    {"batch_candidates", (PyCFunction)(void (*)(void))batch_candidates, METH_FASTCALL,
     "frame_candidates for each row of a float32 frame matrix, into float64 outputs (candidates)."},
    {"signal_candidates", (PyCFunction)(void (*)(void))signal_candidates, METH_FASTCALL,
     "batch_candidates for windows of one float32 signal at given starts (frame_samples + candidates)."},
    {"window_sums", (PyCFunction)(void (*)(void))window_sums, METH_FASTCALL,
     "Weighted sums of one (optionally pre-emphasised) intensity window: (sum w y^2, sum y, sum w y)."},
    {"segment_frames", (PyCFunction)(void (*)(void))segment_frames, METH_FASTCALL,
     "The syllable spans of syllables.segment_offline over whole intensity, voicing and nucleus tracks."},
    {"window_levels", (PyCFunction)(void (*)(void))window_levels, METH_FASTCALL,
     "Intensity (dB) of many (optionally pre-emphasised) frames, windows clipped to the valid samples."},
    {"autocorrelation", (PyCFunction)(void (*)(void))autocorrelation, METH_FASTCALL,
     "Autocorrelation of one float32 frame (lags 0 .. len(out) - 1) through a cached power-of-two FFT."},
    {"pick_candidates", (PyCFunction)(void (*)(void))pick_candidates, METH_FASTCALL,
     "Voiced pitch candidates of a batch of r_x rows into float64 matrices (AutocorrelationPitch.candidates)."},
    {"pick_row_lists", (PyCFunction)(void (*)(void))pick_row_lists, METH_FASTCALL,
     "Voiced pitch candidates of one r_x row as (frequencies, strengths) lists (candidate_lists)."},
    {"path_step", (PyCFunction)(void (*)(void))path_step, METH_FASTCALL,
     "One Viterbi step of the pitch path (PathCosts.step)."},
    {"path_forward", (PyCFunction)(void (*)(void))path_forward, METH_FASTCALL,
     "Normalised Viterbi steps over consecutive frames (OnlineViterbi._advance, frame by frame)."},
    {"path_batch", (PyCFunction)(void (*)(void))path_batch, METH_FASTCALL,
     "Normalised Viterbi steps over the rows of float64 score matrices, back pointers to an int32 matrix."},
    {"path_decide", (PyCFunction)(void (*)(void))path_decide, METH_FASTCALL,
     "The settled states of the undecided frames (back pointer matrix) of the exact pitch path."},
    {"live_states", (PyCFunction)(void (*)(void))live_states, METH_FASTCALL,
     "States of the newest frame that can still be on the best path (PathCosts.live_states)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_kernels",
                                    "Compiled inner loops of prosody_audio.pitch (see _kernels.c).", -1, methods,
                                    NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__kernels(void) { return PyModule_Create(&module); }
