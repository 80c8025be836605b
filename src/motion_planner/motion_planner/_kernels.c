/* Compiled inner loops of the planner's animation stream: section 7.4's velocity-based blend over a run of
 * frames (blending.blend_recursion), where each frame depends on the one before and numpy's per-call
 * overhead on (K, 4) quaternion arrays costs far more than the arithmetic (~40 numpy calls per frame); and
 * the joint map's angles of a block's frames (joint_map.JointMap.to_joint_positions, ~30 numpy calls).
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

/* ---- robot joint angles of a block's frames (joint_map.JointMap.to_joint_positions) ---------------- */

/* entry (row, column) of the rotation matrix of unit quaternion q (joint_map._rotation_entry's formulas) */
static double rotation_entry(const double *q, int row, int column) {
    double x = q[0], y = q[1], z = q[2], w = q[3];
    if (row == column) {
        double a = row == 0 ? y : x, b = row == 2 ? y : z;
        return 1 - 2 * (a * a + b * b);
    }
    const double xyz[3] = {x, y, z};
    double u = xyz[row < column ? row : column], v = xyz[row < column ? column : row], t = xyz[3 - row - column];
    int cyclic = (row == 1 && column == 0) || (row == 0 && column == 2) || (row == 2 && column == 1);
    return cyclic ? 2 * (u * v + t * w) : 2 * (u * v - t * w);
}

/* numpy's float remainder (the sign of the divisor) */
static double np_remainder(double a, double b) {
    double mod = fmod(a, b);
    if (mod != 0 && ((b < 0) != (mod < 0))) mod += b;
    return mod;
}

/* joint_angles(local, columns, axes_order, axes_signs, rules, twist_axes, signs, offsets, out)
 *
 * local: (N, K, 4) report-joint local rotations; columns: int64 (S,) the K index of each source joint;
 * axes_order (4,) int64 and axes_signs (4,): the robot-axes conjugation as a signed permutation; rules: int64
 * (R, 6) per robot joint [source, kind (0 Euler, 1 twist), i, j, k (the Euler sequence's axes), angle];
 * twist_axes (R, 3); signs, offsets (R,); out: (N, R) joint angles. */
static PyObject *joint_angles(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 9) {
        PyErr_SetString(PyExc_TypeError, "joint_angles: expected 9 arguments");
        return NULL;
    }
    Py_buffer bufs[9];
    int got = 0;
    PyObject *result = NULL;
    for (; got < 9; got++) {
        int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (got == 8 ? PyBUF_WRITABLE : 0);
        if (PyObject_GetBuffer(args[got], &bufs[got], flags) < 0) goto release;
    }
    {
        Py_ssize_t sources = bufs[1].len / (Py_ssize_t)sizeof(int64_t);
        Py_ssize_t rules = bufs[6].len / (Py_ssize_t)sizeof(double);
        Py_ssize_t frames = rules ? bufs[8].len / ((Py_ssize_t)sizeof(double) * rules) : 0;
        Py_ssize_t joints = frames ? bufs[0].len / ((Py_ssize_t)sizeof(double) * 4 * frames) : 0;
        int bad = bufs[1].itemsize != 8 || bufs[2].itemsize != 8 || bufs[4].itemsize != 8 ||
                  bufs[2].len != 4 * 8 || bufs[3].len != 4 * 8 || bufs[4].len != rules * 6 * 8 ||
                  bufs[5].len != rules * 3 * 8 || bufs[7].len != rules * 8 ||
                  bufs[0].len != frames * joints * 4 * 8 || bufs[8].len != frames * rules * 8;
        const int64_t *columns = bufs[1].buf, *order = bufs[2].buf, *rule = bufs[4].buf;
        for (Py_ssize_t s = 0; s < sources && !bad; s++) bad = columns[s] < 0 || columns[s] >= joints;
        for (int c = 0; c < 4 && !bad; c++) bad = order[c] < 0 || order[c] > 3;
        for (Py_ssize_t r = 0; r < rules && !bad; r++) {
            const int64_t *e = rule + 6 * r;
            bad = e[0] < 0 || e[0] >= sources || e[1] < 0 || e[1] > 1 || e[5] < 0 || e[5] > 2;
            for (int a = 2; a < 5 && !bad; a++) bad = e[a] < 0 || e[a] > 2;
        }
        if (bad) {
            PyErr_SetString(PyExc_ValueError, "joint_angles: expected float64 local (N, K, 4) and out (N, R), int64 "
                                              "columns (S,) in [0, K), axes order (4,), rules (R, 6)");
            goto release;
        }
        const double *local = bufs[0].buf, *axes_signs = bufs[3].buf, *twist_axes = bufs[5].buf;
        const double *signs = bufs[6].buf, *offsets = bufs[7].buf;
        double *out = bufs[8].buf;
        const double pi = 3.141592653589793;
        for (Py_ssize_t n = 0; n < frames; n++) {
            for (Py_ssize_t r = 0; r < rules; r++) {
                const int64_t *e = rule + 6 * r;
                const double *source = local + (n * joints + columns[e[0]]) * 4;
                double q[4];
                for (int c = 0; c < 4; c++) q[c] = source[order[c]] * axes_signs[c];
                double angle;
                if (e[1] == 0) {
                    int i = (int)e[2], j = (int)e[3], k = (int)e[4];
                    int cyclic = (i == 0 && j == 1 && k == 2) || (i == 1 && j == 2 && k == 0) || (i == 2 && j == 0 && k == 1);
                    double s = cyclic ? 1.0 : -1.0;
                    if (e[5] == 1) {
                        double sine = s * rotation_entry(q, i, k);
                        angle = asin(sine < -1.0 ? -1.0 : sine > 1.0 ? 1.0 : sine);
                    } else if (e[5] == 0) {
                        angle = atan2(-s * rotation_entry(q, j, k), rotation_entry(q, k, k));
                    } else {
                        angle = atan2(-s * rotation_entry(q, i, j), rotation_entry(q, i, i));
                    }
                } else {
                    const double *axis = twist_axes + 3 * r;
                    double along = q[0] * axis[0] + q[1] * axis[1] + q[2] * axis[2];
                    angle = np_remainder(2.0 * atan2(along, q[3]) + pi, 2 * pi) - pi;
                }
                out[n * rules + r] = angle * signs[r] + offsets[r];
            }
        }
    }
    Py_INCREF(Py_None);
    result = Py_None;
release:
    for (int b = 0; b < got; b++) PyBuffer_Release(&bufs[b]);
    return result;
}

/* yaw_quaternions(roots, up, forward, out): planner.yaw_quaternions, the rotation about `up` that turns
 * `forward` to the heading of each orientation roots (N, 4) (identity where the heading is vertical), in its
 * order of operations. */
static PyObject *yaw_quaternions(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 4) {
        PyErr_SetString(PyExc_TypeError, "yaw_quaternions: expected 4 arguments");
        return NULL;
    }
    Py_buffer bufs[4];
    int got = 0;
    PyObject *result = NULL;
    for (; got < 4; got++) {
        int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (got == 3 ? PyBUF_WRITABLE : 0);
        if (PyObject_GetBuffer(args[got], &bufs[got], flags) < 0) goto release;
    }
    if (bufs[1].len != 3 * 8 || bufs[2].len != 3 * 8 || bufs[0].len != bufs[3].len || bufs[0].len % 32 ||
        bufs[0].itemsize != 8 || bufs[3].itemsize != 8) {
        PyErr_SetString(PyExc_ValueError, "yaw_quaternions: expected float64 roots and out (N, 4), up and forward (3,)");
        goto release;
    }
    {
        const double *roots = bufs[0].buf, *up = bufs[1].buf, *forward = bufs[2].buf;
        double *out = bufs[3].buf;
        double ux = up[0], uy = up[1], uz = up[2], fx = forward[0], fy = forward[1], fz = forward[2];
        for (Py_ssize_t n = 0; n < bufs[0].len / 32; n++) {
            double x = roots[4 * n], y = roots[4 * n + 1], z = roots[4 * n + 2], w = roots[4 * n + 3];
            /* rotate `forward` by the root: v' = v + w t + u x t with t = 2 u x v, u = (x, y, z) */
            double tx = 2.0 * (y * fz - z * fy), ty = 2.0 * (z * fx - x * fz), tz = 2.0 * (x * fy - y * fx);
            double hx = fx + w * tx + (y * tz - z * ty);
            double hy = fy + w * ty + (z * tx - x * tz);
            double hz = fz + w * tz + (x * ty - y * tx);
            double along_up = hx * ux + hy * uy + hz * uz;
            hx = hx - along_up * ux;
            hy = hy - along_up * uy;
            hz = hz - along_up * uz;
            double cross_x = fy * hz - fz * hy, cross_y = fz * hx - fx * hz, cross_z = fx * hy - fy * hx;
            double yaw = atan2(ux * cross_x + uy * cross_y + uz * cross_z, fx * hx + fy * hy + fz * hz);
            if (sqrt(hx * hx + hy * hy + hz * hz) < 1e-9) yaw = 0.0;
            double half_sin = sin(yaw / 2);
            out[4 * n] = ux * half_sin;
            out[4 * n + 1] = uy * half_sin;
            out[4 * n + 2] = uz * half_sin;
            out[4 * n + 3] = cos(yaw / 2);
        }
    }
    Py_INCREF(Py_None);
    result = Py_None;
release:
    for (int b = 0; b < got; b++) PyBuffer_Release(&bufs[b]);
    return result;
}

/* library_frames(world_rotations, frame_start, frame_count, frame_time, index, offsets, out):
 * planner.library_worlds_at, each (segment index[n], offset[n] s into it) frame of the library's world
 * rotations (frames, K, 4), between stored frames the normalised linear blend on the shorter arc, in its
 * order of operations; out (N, K, 4). */
static PyObject *library_frames(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 7) {
        PyErr_SetString(PyExc_TypeError, "library_frames: expected 7 arguments");
        return NULL;
    }
    double frame_time = PyFloat_AsDouble(args[3]);
    if (PyErr_Occurred()) return NULL;
    static const int index_of[6] = {0, 1, 2, 4, 5, 6};
    Py_buffer bufs[6];
    int got = 0;
    PyObject *result = NULL;
    for (; got < 6; got++) {
        int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (got == 5 ? PyBUF_WRITABLE : 0);
        if (PyObject_GetBuffer(args[index_of[got]], &bufs[got], flags) < 0) goto release;
    }
    {
        Py_buffer *world = &bufs[0], *start = &bufs[1], *count = &bufs[2], *index = &bufs[3], *offsets = &bufs[4];
        Py_buffer *out = &bufs[5];
        Py_ssize_t segments = start->len / 8, n = index->len / 8;
        Py_ssize_t joints = n ? out->len / (n * 4 * 8) : 0;
        Py_ssize_t frames = joints ? world->len / (joints * 4 * 8) : 0;
        int bad = start->itemsize != 8 || count->itemsize != 8 || index->itemsize != 8 || count->len != start->len ||
                  offsets->len != n * 8 || out->len != n * joints * 4 * 8 || world->len != frames * joints * 4 * 8 ||
                  !(frame_time > 0);
        const int64_t *first_frame = start->buf, *frame_count = count->buf, *segment = index->buf;
        for (Py_ssize_t i = 0; i < n && !bad; i++) {
            int64_t k = segment[i];
            bad = k < 0 || k >= segments || frame_count[k] < 1 || first_frame[k] < 0 ||
                  first_frame[k] + frame_count[k] > frames;
        }
        if (bad) {
            PyErr_SetString(PyExc_ValueError, "library_frames: expected float64 world rotations (frames, K, 4) and "
                                              "out (N, K, 4), int64 frame_start, frame_count (segments,) and index "
                                              "(N,) within them, offsets (N,), frame_time > 0");
            goto release;
        }
        const double *rotations = world->buf, *offset = offsets->buf;
        double *result_frames = out->buf;
        for (Py_ssize_t i = 0; i < n; i++) {
            int64_t frames_of = frame_count[segment[i]];
            double last = (double)(frames_of - 1);
            double position = np_min(np_max(offset[i] / frame_time, 0.0), last);
            int64_t k = (int64_t)position;
            if (k > frames_of - 1) k = frames_of - 1;
            double fraction = position - (double)k;
            int64_t first = first_frame[segment[i]] + k;
            int interpolate = fraction > 0.0 && k + 1 < frames_of;
            const double *q0 = rotations + first * joints * 4;
            const double *q1 = rotations + (interpolate ? first + 1 : first) * joints * 4;
            double *o = result_frames + i * joints * 4;
            for (Py_ssize_t j = 0; j < joints; j++) {
                const double *a = q0 + 4 * j, *b = q1 + 4 * j;
                if (!interpolate) {
                    memcpy(o + 4 * j, a, 4 * sizeof(double));
                    continue;
                }
                double dot = a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3];
                double sign = dot < 0 ? -1.0 : 1.0, blended[4];
                for (int c = 0; c < 4; c++) blended[c] = (1.0 - fraction) * a[c] + fraction * sign * b[c];
                double norm = sqrt(blended[0] * blended[0] + blended[1] * blended[1] + blended[2] * blended[2] +
                                   blended[3] * blended[3]);
                for (int c = 0; c < 4; c++) o[4 * j + c] = blended[c] / norm;
            }
        }
    }
    Py_INCREF(Py_None);
    result = Py_None;
release:
    for (int b = 0; b < got; b++) PyBuffer_Release(&bufs[b]);
    return result;
}

/* quaternion_products(a, b, kind, out): blending._signed_product of (N, 4) float64 arrays of one shape,
 * kind 0 a * b, 1 conj(a) * b, 2 a * conj(b) (the products the planner runs several times per point). */
static PyObject *quaternion_products(PyObject *self, PyObject *const *args, Py_ssize_t nargs) {
    (void)self;
    if (nargs != 4) {
        PyErr_SetString(PyExc_TypeError, "quaternion_products: expected 4 arguments");
        return NULL;
    }
    long kind = PyLong_AsLong(args[2]);
    if (kind == -1 && PyErr_Occurred()) return NULL;
    Py_buffer bufs[3];
    int got = 0;
    PyObject *result = NULL;
    PyObject *buffers[3] = {args[0], args[1], args[3]};
    for (; got < 3; got++) {
        int flags = PyBUF_C_CONTIGUOUS | PyBUF_FORMAT | (got == 2 ? PyBUF_WRITABLE : 0);
        if (PyObject_GetBuffer(buffers[got], &bufs[got], flags) < 0) goto release;
    }
    if (kind < 0 || kind > 2 || bufs[0].itemsize != 8 || bufs[0].len != bufs[1].len || bufs[0].len != bufs[2].len ||
        bufs[0].len % (4 * 8) != 0) {
        PyErr_SetString(PyExc_ValueError, "quaternion_products: expected float64 a, b, out of one shape (N, 4) and "
                                          "kind 0, 1 or 2");
        goto release;
    }
    {
        static const Product kinds[3] = {PLAIN, CONJ_A, CONJ_B};
        Py_ssize_t n = bufs[0].len / (4 * 8);
        const double *a = bufs[0].buf, *b = bufs[1].buf;
        double *out = bufs[2].buf;
        for (Py_ssize_t i = 0; i < n; i++) signed_product(a + 4 * i, b + 4 * i, kinds[kind], out + 4 * i);
    }
    Py_INCREF(Py_None);
    result = Py_None;
release:
    for (int k = 0; k < got; k++) PyBuffer_Release(&bufs[k]);
    return result;
}

static PyMethodDef methods[] = {
    {"blend_recursion", (PyCFunction)(void (*)(void))blend_recursion, METH_FASTCALL,
     "Section 7.4's blend with the local step cap over a run of frames (blending.blend_recursion)."},
    {"library_frames", (PyCFunction)(void (*)(void))library_frames, METH_FASTCALL,
     "Library world rotations at (segment, offset) frames, interpolated (planner.library_worlds_at)."},
    {"yaw_quaternions", (PyCFunction)(void (*)(void))yaw_quaternions, METH_FASTCALL,
     "Rotations about `up` turning `forward` to each orientation's heading (planner.yaw_quaternions)."},
    {"quaternion_products", (PyCFunction)(void (*)(void))quaternion_products, METH_FASTCALL,
     "Hamilton products of (N, 4) quaternion arrays of one shape (blending._signed_product)."},
    {"joint_angles", (PyCFunction)(void (*)(void))joint_angles, METH_FASTCALL,
     "Robot joint angles of a block of report-joint rotations (joint_map.JointMap.to_joint_positions)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_kernels",
                                    "Compiled inner loops of motion_planner.blending and joint_map (see _kernels.c).", -1, methods,
                                    NULL, NULL, NULL, NULL};

PyMODINIT_FUNC PyInit__kernels(void) { return PyModule_Create(&module); }
