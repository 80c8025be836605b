/* Compiled inner loop of the limits filter (limits.LimitsFilter): the per-step recursion of step_block, step
 * and stop_step, where each step depends on the one before and numpy's per-call overhead on arrays of ~20
 * joints costs far more than the arithmetic (~30 numpy calls per step).
 *
 * It computes exactly what limits.py's numpy code does, operation for operation (IEEE double, no fast-math;
 * only + - * / sqrt floor and comparisons, each correctly rounded), so the two give the same floats
 * (test_kernels.py compares them bit for bit) and the numpy path stays the reference and the fallback
 * when this module is not built.  Plain C99 and the CPython buffer API.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <string.h>

/* numpy's elementwise semantics for floats (NaN propagates as numpy does) */
static double np_maximum(double a, double b) { return (a >= b || a != a) ? a : b; }
static double np_minimum(double a, double b) { return (a <= b || a != a) ? a : b; }
static double np_clip(double x, double lo, double hi) {
    double low = (x != x) ? x : (x > lo ? x : lo);
    return (low != low) ? low : (low < hi ? low : hi);
}
static double np_sign(double x) { return x > 0 ? 1.0 : x < 0 ? -1.0 : x; /* 0 stays 0, NaN stays NaN */ }

typedef struct {
    Py_ssize_t joints;
    const double *lower, *upper, *velocity, *acceleration;
    double dt;
} Limits;

/* braking_speed(distance, acceleration, dt) for joint j: the largest next-step speed from which the joint
 * stops within `distance`, in limits.py's order of operations */
static double braking_speed(const Limits *lim, Py_ssize_t j, double distance) {
    double acceleration = lim->acceleration[j];
    double h = acceleration * lim->dt * lim->dt;
    double d = np_maximum(distance, 0.0) / h;
    double n = floor((sqrt(1.0 + 8.0 * d) - 1.0) / 2.0);
    double x = (d + n * (n + 1.0) / 2.0) / (n + 1.0);
    return x * acceleration * lim->dt;
}

/* LimitsFilter._bounded_velocity then _advance for joint j: the desired velocity clipped to the velocity
 * limit (`speed`), the braking speeds toward both position limits and the acceleration window; an empty
 * window brakes at the acceleration limit. Updates q[j], v[j]. */
static void advance(const Limits *lim, Py_ssize_t j, double desired, double speed, double *q, double *v) {
    double acc_step = lim->acceleration[j] * lim->dt;
    double qj = q[j], vj = v[j];
    double upper_bound = np_minimum(np_minimum(speed, braking_speed(lim, j, lim->upper[j] - qj)), vj + acc_step);
    double lower_bound = np_maximum(-np_minimum(speed, braking_speed(lim, j, qj - lim->lower[j])), vj - acc_step);
    double chosen = np_clip(desired, lower_bound, upper_bound);
    if (lower_bound > upper_bound) {
        chosen = vj > 0 ? np_maximum(vj - acc_step, -lim->velocity[j]) : np_minimum(vj + acc_step, lim->velocity[j]);
    }
    double q_new = np_clip(qj + chosen * lim->dt, lim->lower[j], lim->upper[j]);
    v[j] = (q_new - qj) / lim->dt;
    q[j] = q_new;
}

static int is_doubles(const Py_buffer *b, Py_ssize_t count) {
    return b->itemsize == sizeof(double) && b->format && strcmp(b->format, "d") == 0 &&
           b->len == count * (Py_ssize_t)sizeof(double);
}

/* Buffers args[first .. first + count) as C-contiguous float64 (writable where asked). Returns how many
 * were taken (all on success; release that many on failure). */
static int take_buffers(PyObject *const *args, int first, int count, const int *writable, Py_buffer *bufs) {
    for (int b = 0; b < count; b++) {
        int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable[b] ? PyBUF_WRITABLE : 0);
        if (PyObject_GetBuffer(args[first + b], &bufs[b], flags) < 0) return b;
    }
    return count;
}

static void release_buffers(Py_buffer *bufs, int count) {
    for (int b = 0; b < count; b++) PyBuffer_Release(&bufs[b]);
}

/* track(targets, feed_forward, speeds, lower, upper, velocity, acceleration, dt, q, v, positions, velocities)
 *
 * LimitsFilter.step for each row of the clamped `targets` (n, J), with its feed-forward velocities
 * `feed_forward` (n, J) and velocity bounds `speeds` (n, J): the state q, v (J,) is updated in place and
 * every step's state written to positions, velocities (n, J). */
static PyObject *track(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 12) {
        PyErr_SetString(PyExc_TypeError, "track: expected 12 arguments");
        return NULL;
    }
    double dt = PyFloat_AsDouble(args[7]);
    if (PyErr_Occurred()) return NULL;
    static const int writable_a[7] = {0, 0, 0, 0, 0, 0, 0};
    static const int writable_b[4] = {1, 1, 1, 1};
    Py_buffer in[7], out[4];
    int got_in = take_buffers(args, 0, 7, writable_a, in);
    int got_out = got_in == 7 ? take_buffers(args, 8, 4, writable_b, out) : 0;
    PyObject *result = NULL;
    if (got_in < 7 || got_out < 4) goto release;
    Py_ssize_t joints = in[3].len / (Py_ssize_t)sizeof(double);
    Py_ssize_t n = joints ? in[0].len / ((Py_ssize_t)sizeof(double) * joints) : 0;
    int ok = joints > 0 && dt > 0 && isfinite(dt) && is_doubles(&in[0], n * joints) && is_doubles(&in[1], n * joints) &&
             is_doubles(&in[2], n * joints) && is_doubles(&out[0], joints) && is_doubles(&out[1], joints) &&
             is_doubles(&out[2], n * joints) && is_doubles(&out[3], n * joints);
    for (int b = 3; b < 7 && ok; b++) ok = is_doubles(&in[b], joints);
    if (!ok) {
        PyErr_SetString(PyExc_ValueError, "track: expected float64 targets, feed_forward, speeds, positions and "
                                          "velocities (n, J), limits, q and v (J,), dt > 0");
        goto release;
    }
    {
        Limits lim = {joints, in[3].buf, in[4].buf, in[5].buf, in[6].buf, dt};
        const double *targets = in[0].buf, *feed_forward = in[1].buf, *speeds = in[2].buf;
        double *q = out[0].buf, *v = out[1].buf, *positions = out[2].buf, *velocities = out[3].buf;
        for (Py_ssize_t i = 0; i < n; i++) {
            for (Py_ssize_t j = 0; j < joints; j++) {
                Py_ssize_t at = i * joints + j;
                /* the feed-forward plus the remaining error's correction, capped by its braking speed */
                double error = targets[at] - q[j] - feed_forward[at] * dt;
                double magnitude = fabs(error);
                double correction = np_sign(error) * np_minimum(magnitude / dt, braking_speed(&lim, j, magnitude));
                advance(&lim, j, feed_forward[at] + correction, speeds[at], q, v);
                positions[at] = q[j];
                velocities[at] = v[j];
            }
        }
    }
    Py_INCREF(Py_None);
    result = Py_None;
release:
    release_buffers(in, got_in);
    release_buffers(out, got_out);
    return result;
}

/* brake(lower, upper, velocity, acceleration, dt, q, v): one LimitsFilter.stop_step, every joint toward
 * zero velocity at its acceleration limit; q, v (J,) updated in place. */
static PyObject *brake(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 7) {
        PyErr_SetString(PyExc_TypeError, "brake: expected 7 arguments");
        return NULL;
    }
    double dt = PyFloat_AsDouble(args[4]);
    if (PyErr_Occurred()) return NULL;
    static const int writable_a[4] = {0, 0, 0, 0};
    static const int writable_b[2] = {1, 1};
    Py_buffer in[4], out[2];
    int got_in = take_buffers(args, 0, 4, writable_a, in);
    int got_out = got_in == 4 ? take_buffers(args, 5, 2, writable_b, out) : 0;
    PyObject *result = NULL;
    if (got_in < 4 || got_out < 2) goto release;
    Py_ssize_t joints = in[0].len / (Py_ssize_t)sizeof(double);
    int ok = joints > 0 && dt > 0 && isfinite(dt) && is_doubles(&out[0], joints) && is_doubles(&out[1], joints);
    for (int b = 0; b < 4 && ok; b++) ok = is_doubles(&in[b], joints);
    if (!ok) {
        PyErr_SetString(PyExc_ValueError, "brake: expected float64 limits, q and v (J,), dt > 0");
        goto release;
    }
    {
        Limits lim = {joints, in[0].buf, in[1].buf, in[2].buf, in[3].buf, dt};
        double *q = out[0].buf, *v = out[1].buf;
        for (Py_ssize_t j = 0; j < joints; j++) {
            double desired = np_sign(v[j]) * np_maximum(fabs(v[j]) - lim.acceleration[j] * dt, 0.0);
            advance(&lim, j, desired, lim.velocity[j], q, v);
        }
    }
    Py_INCREF(Py_None);
    result = Py_None;
release:
    release_buffers(in, got_in);
    release_buffers(out, got_out);
    return result;
}

static PyMethodDef methods[] = {
    {"track", (PyCFunction)(void (*)(void))track, METH_FASTCALL,
     "LimitsFilter.step for each row of clamped targets (the recursion of step_block)."},
    {"brake", (PyCFunction)(void (*)(void))brake, METH_FASTCALL,
     "One LimitsFilter.stop_step: every joint toward zero velocity at its acceleration limit."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_kernels",
                                    "Compiled inner loop of gesture_motion.limits (see _kernels.c).", -1, methods,
                                    NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__kernels(void) { return PyModule_Create(&module); }
