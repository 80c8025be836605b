/* Compiled inner loop of the planner's animation stream: section 7.4's velocity-based blend over a run of
 * frames (blending.blend_recursion), where each frame depends on the one before and numpy's per-call
 * overhead on (K, 4) quaternion arrays costs far more than the arithmetic (~40 numpy calls per frame).
 *
 * It computes what blending.py's numpy code does, operation for operation (the Hamilton product's terms
 * and signs in the order of its tables, IEEE double, no fast-math); only sin/cos/atan2 come from the C
 * library instead of numpy's own loops, so results agree to a few ulps (test_kernels.py compares them).
 * The numpy path stays the reference and the fallback when this module is not built.  Plain C99 and the
 * CPython buffer API.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdint.h>
#include <string.h>

/* ---- quaternions, scalar-last (x, y, z, w), as blending.py ---------------------------------------- */

/* component i of a * b is sum_k sign[i][k] a[A[i][k]] b[B[i][k]] (blending._PRODUCT_*): the terms in the
 * order of the written-out formula, summed left to right */
static const int PRODUCT_A[4][4] = {{3, 0, 1, 2}, {3, 0, 1, 2}, {3, 0, 1, 2}, {3, 0, 1, 2}};
static const int PRODUCT_B[4][4] = {{0, 3, 2, 1}, {1, 2, 3, 0}, {2, 1, 0, 3}, {3, 0, 1, 2}};
static const double PRODUCT_SIGN[4][4] = {{1, 1, 1, -1}, {1, -1, 1, 1}, {1, 1, -1, 1}, {1, -1, -1, -1}};
static const double CONJUGATE_SIGN[4] = {-1.0, -1.0, -1.0, 1.0};

typedef enum { PLAIN, CONJ_A, CONJ_B } Product;

static void signed_product(const double *a, const double *b, Product kind, double *out) {
    double result[4];
    for (int i = 0; i < 4; i++) {
        double sum = 0.0;
        for (int k = 0; k < 4; k++) {
            double sign = PRODUCT_SIGN[i][k];
            if (kind == CONJ_A) sign *= CONJUGATE_SIGN[PRODUCT_A[i][k]];
            if (kind == CONJ_B) sign *= CONJUGATE_SIGN[PRODUCT_B[i][k]];
            double term = a[PRODUCT_A[i][k]] * b[PRODUCT_B[i][k]] * sign;
            sum = k == 0 ? term : sum + term;
        }
        result[i] = sum;
    }
    memcpy(out, result, sizeof result);
}

/* rotation_angle: 2 atan2(|xyz|, |w|) */
static double rotation_angle(const double *q) {
    double norm = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2]);
    return 2.0 * atan2(norm, fabs(q[3]));
}

/* _power_at_angle: q^f along the shortest arc, for q of rotation angle `angle` */
static void power_at_angle(const double *q_in, double angle, double exponent, double *out) {
    double q[4];
    for (int i = 0; i < 4; i++) q[i] = q_in[3] < 0 ? -q_in[i] : q_in[i];
    double half = angle * 0.5;
    double sin_half = sin(half);
    double new_half = half * exponent;
    double s = sin(new_half);
    for (int i = 0; i < 3; i++) {
        double axis = sin_half > 1e-12 ? q[i] / sin_half : 0.0;
        out[i] = axis * s;
    }
    out[3] = cos(new_half);
}

/* numpy's minimum/maximum (NaN propagates), as blending.py uses them */
static double np_min(double a, double b) { return (a <= b || a != a) ? a : b; }
static double np_max(double a, double b) { return (a >= b || a != a) ? a : b; }

/* ---- the robot's view of a pose (AnimationStream._robot_local / _world_from_robot_local) ---------- */

typedef struct {
    Py_ssize_t joints;
    const int64_t *parents; /* parents[k] < k, or -1 for a root */
    Py_ssize_t heading_root; /* the root whose world rotation the robot view replaces by identity, or -1 */
} Skeleton;

static const double IDENTITY[4] = {0.0, 0.0, 0.0, 1.0};

/* world_to_local of the world pose, the heading root's rotation taken as identity */
static void robot_local(const Skeleton *s, const double *world, double *local) {
    for (Py_ssize_t k = 0; k < s->joints; k++) {
        const double *own = k == s->heading_root ? IDENTITY : world + 4 * k;
        int64_t p = s->parents[k];
        if (p < 0) {
            memcpy(local + 4 * k, own, 4 * sizeof(double));
        } else {
            const double *parent = p == s->heading_root ? IDENTITY : world + 4 * p;
            signed_product(parent, own, CONJ_A, local + 4 * k);
        }
    }
}

/* local_to_world of a robot-view pose; the heading root keeps `root_world` */
static void world_from_robot_local(const Skeleton *s, const double *local, const double *root_world,
                                   double *world) {
    for (Py_ssize_t k = 0; k < s->joints; k++) {
        int64_t p = s->parents[k];
        if (p < 0) memcpy(world + 4 * k, local + 4 * k, 4 * sizeof(double));
        else signed_product(world + 4 * p, local + 4 * k, PLAIN, world + 4 * k);
    }
    if (s->heading_root >= 0) memcpy(world + 4 * s->heading_root, root_world, 4 * sizeof(double));
}

/* blend_recursion(world, local, desired, step_angles, local_limits, parents, heading_root, blended_locals)
 *
 * world, local: (K, 4) the last streamed pose (world / robot view), updated in place to the run's last;
 * desired: (n, K, 4); step_angles: (n, K) angle(Δd_t); local_limits: (n,) the local step cap per frame or
 * None (no cap); parents: int64 (K,); heading_root: int (-1: none); blended_locals: (n, K, 4) output. */
static PyObject *blend_recursion(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 8) {
        PyErr_SetString(PyExc_TypeError, "blend_recursion: expected 8 arguments");
        return NULL;
    }
    int capped = args[4] != Py_None;
    Py_ssize_t heading_root = PyLong_AsSsize_t(args[6]);
    if (PyErr_Occurred()) return NULL;
    static const int index[7] = {0, 1, 2, 3, 4, 5, 7};
    static const int writable[7] = {1, 1, 0, 0, 0, 0, 1};
    Py_buffer bufs[7];
    int got = 0;
    PyObject *result = NULL;
    double *scratch = NULL;
    for (; got < 7; got++) {
        if (index[got] == 4 && !capped) {
            bufs[got].obj = NULL;
            continue;
        }
        int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (writable[got] ? PyBUF_WRITABLE : 0);
        if (PyObject_GetBuffer(args[index[got]], &bufs[got], flags) < 0) goto release;
    }
    Py_buffer *world = &bufs[0], *local = &bufs[1], *desired = &bufs[2], *steps = &bufs[3], *limits = &bufs[4];
    Py_buffer *parents = &bufs[5], *out = &bufs[6];
    Py_ssize_t joints = parents->len / (Py_ssize_t)sizeof(int64_t);
    Py_ssize_t frame = 4 * joints * (Py_ssize_t)sizeof(double);
    Py_ssize_t n = frame ? desired->len / frame : 0;
    int bad = parents->itemsize != sizeof(int64_t) || joints < 1 || world->len != frame || local->len != frame ||
              desired->len != n * frame || out->len != n * frame ||
              steps->len != n * joints * (Py_ssize_t)sizeof(double) ||
              (capped && limits->len != n * (Py_ssize_t)sizeof(double)) || heading_root < -1 ||
              heading_root >= joints;
    for (int b = 0; b < 7 && !bad; b++) {
        if (bufs[b].obj == NULL || b == 5) continue;
        bad = bufs[b].itemsize != sizeof(double) || !bufs[b].format || strcmp(bufs[b].format, "d") != 0;
    }
    const int64_t *parent_of = parents->buf;
    for (Py_ssize_t k = 0; k < joints && !bad; k++) bad = parent_of[k] >= k || parent_of[k] < -1;
    if (bad) {
        PyErr_SetString(PyExc_ValueError, "blend_recursion: expected float64 world and local (K, 4), desired and "
                                          "blended_locals (n, K, 4), step_angles (n, K), local_limits (n,) or None, "
                                          "int64 parents (K,) with parents[k] < k, heading_root in [-1, K)");
        goto release;
    }
    scratch = PyMem_Malloc(sizeof(double) * (size_t)(9 * joints));
    if (!scratch) {
        PyErr_NoMemory();
        goto release;
    }
    {
        Skeleton skeleton = {joints, parent_of, heading_root};
        double *w = world->buf, *l = local->buf;
        double *blended = scratch, *step = scratch + 4 * joints, *angle = scratch + 8 * joints;
        const double *d = desired->buf, *angles = steps->buf, *caps = capped ? limits->buf : NULL;
        double *result_locals = out->buf;
        for (Py_ssize_t i = 0; i < n; i++) {
            const double *d_i = d + i * 4 * joints;
            double *bl = result_locals + i * 4 * joints;
            /* blend_toward: r_t = (d_t r̄_{t-1})^f r_{t-1}, f = angle(Δd_t) / angle(d_t r̄_{t-1}) in [0, 1] */
            for (Py_ssize_t k = 0; k < joints; k++) {
                double remaining[4], power[4];
                signed_product(d_i + 4 * k, w + 4 * k, CONJ_B, remaining);
                double remaining_angle = rotation_angle(remaining);
                double fraction = remaining_angle > 1e-12 ? angles[i * joints + k] / remaining_angle : 1.0;
                fraction = np_min(np_max(fraction, 0.0), 1.0);
                power_at_angle(remaining, remaining_angle, fraction, power);
                signed_product(power, w + 4 * k, PLAIN, blended + 4 * k);
            }
            robot_local(&skeleton, blended, bl);
            if (caps) {
                /* limit_steps: each joint's robot-view step at most the cap (the desired animation's) */
                double limit = caps[i];
                int over = 0;
                for (Py_ssize_t k = 0; k < joints; k++) {
                    signed_product(bl + 4 * k, l + 4 * k, CONJ_B, step + 4 * k);
                    angle[k] = rotation_angle(step + 4 * k);
                    if (!(angle[k] <= limit)) over = 1;
                }
                if (over) {
                    for (Py_ssize_t k = 0; k < joints; k++) {
                        double a = angle[k];
                        double fraction = a > limit ? limit / np_max(a, 1e-12) : 1.0;
                        double power[4];
                        power_at_angle(step + 4 * k, a, fraction, power);
                        signed_product(power, l + 4 * k, PLAIN, bl + 4 * k);
                    }
                    double root_world[4] = {0.0, 0.0, 0.0, 1.0};
                    if (heading_root >= 0) memcpy(root_world, blended + 4 * heading_root, sizeof root_world);
                    world_from_robot_local(&skeleton, bl, root_world, blended);
                }
            }
            memcpy(w, blended, (size_t)frame);
            memcpy(l, bl, (size_t)frame);
        }
    }
    Py_INCREF(Py_None);
    result = Py_None;
release:
    PyMem_Free(scratch);
    for (int b = 0; b < got; b++) {
        if (bufs[b].obj != NULL) PyBuffer_Release(&bufs[b]);
    }
    return result;
}

static PyMethodDef methods[] = {
    {"blend_recursion", (PyCFunction)(void (*)(void))blend_recursion, METH_FASTCALL,
     "Section 7.4's blend with the local step cap over a run of frames (blending.blend_recursion)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_kernels",
                                    "Compiled inner loop of motion_planner.blending (see _kernels.c).", -1, methods,
                                    NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__kernels(void) { return PyModule_Create(&module); }
