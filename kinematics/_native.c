/* Compiled hot paths of kinematics/ (the pure-Python path stays the fallback and the
 * reference; kinematics/native.py chooses): single FK, the TCP frame, the Jacobian, batch FK,
 * the reach bound, the nearest-mode damped Newton of kinematics.ik_numeric.newton_near with
 * its geometric starts, (b) sequence and (c) scan, and the (c) root search of
 * kinematics.ik_pitch.PitchRoots (roots, has_candidate).
 *
 * The arm is data: every call takes the chain packed by kinematics/native.py (pack_chain) as
 * a bytes object of 50 doubles: the base (row-major 3x3 rotation, then position), then per
 * joint and for the tool row (scale, offset, d, a, cos twist, sin twist) with
 * theta = scale * q_deg + offset, then cos and sin of the tool row's theta. Plain CPython C API; the arrays come from numpy.empty and
 * are filled through the buffer protocol (no NumPy headers needed to build).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

#define NJ 5

typedef struct {
    double scale, offset, d, a, ca, sa;
} Link;

typedef struct {
    double base[12];
    Link link[NJ];
    Link tool;
    double tool_c, tool_s; /* cos, sin of the tool row's fixed theta */
} Chain;

/* module state: numpy.empty and the shapes it is called with */
static PyObject *np_empty, *shape44, *shape65;

static int
get_chain(PyObject *o, Chain *ch)
{
    if (!PyBytes_Check(o) || PyBytes_GET_SIZE(o) != (Py_ssize_t)sizeof(Chain)) {
        PyErr_Format(PyExc_TypeError, "chain must be bytes of %d doubles (native.pack_chain)",
                     (int)(sizeof(Chain) / sizeof(double)));
        return -1;
    }
    memcpy(ch, PyBytes_AS_STRING(o), sizeof(Chain));
    return 0;
}

/* frame f: x column (0-2), y (3-5), z (6-8), origin (9-11), as kinematics.fk.Frame */
static void
base_frame(const Chain *ch, double f[12])
{
    const double *b = ch->base;
    f[0] = b[0]; f[1] = b[3]; f[2] = b[6];
    f[3] = b[1]; f[4] = b[4]; f[5] = b[7];
    f[6] = b[2]; f[7] = b[5]; f[8] = b[8];
    f[9] = b[9]; f[10] = b[10]; f[11] = b[11];
}

/* kinematics.fk.step: post-multiply f by the row's DH transform at theta (rad), given as
 * c = cos theta, s = sin theta */
static void
step_cs(double f[12], const Link *L, double c, double s)
{
    double nx[3], u[3];
    for (int i = 0; i < 3; i++) {
        nx[i] = c * f[i] + s * f[3 + i];
        u[i] = c * f[3 + i] - s * f[i];
    }
    for (int i = 0; i < 3; i++) {
        f[9 + i] += L->a * nx[i] + L->d * f[6 + i];
    }
    for (int i = 0; i < 3; i++) {
        double z = f[6 + i];
        f[i] = nx[i];
        f[3 + i] = L->ca * u[i] + L->sa * z;
        f[6 + i] = L->ca * z - L->sa * u[i];
    }
}

static void
step(double f[12], const Link *L, double theta)
{
    step_cs(f, L, cos(theta), sin(theta));
}

static void
tcp_frame(const Chain *ch, const double q[NJ], double f[12])
{
    base_frame(ch, f);
    for (int i = 0; i < NJ; i++) {
        step(f, &ch->link[i], ch->link[i].scale * q[i] + ch->link[i].offset);
    }
    step_cs(f, &ch->tool, ch->tool_c, ch->tool_s);
}

/* the TCP frame (v[0:12]) and the (6, 5) Jacobian row-major (v[12:42]); column i is
 * k_i [z x (p - o); z] of the frame before joint i, k_i = per_degree ? scale : sense */
static void
frame_jacobian(const Chain *ch, const double q[NJ], int per_degree, double v[42])
{
    double f[12], z[NJ][3], o[NJ][3];
    base_frame(ch, f);
    for (int i = 0; i < NJ; i++) {
        memcpy(z[i], f + 6, sizeof z[i]);
        memcpy(o[i], f + 9, sizeof o[i]);
        step(f, &ch->link[i], ch->link[i].scale * q[i] + ch->link[i].offset);
    }
    step_cs(f, &ch->tool, ch->tool_c, ch->tool_s);
    memcpy(v, f, 12 * sizeof(double));
    double *J = v + 12;
    for (int i = 0; i < NJ; i++) {
        double s = ch->link[i].scale;
        double k = per_degree ? s : (s > 0.0 ? 1.0 : -1.0);
        double d0 = f[9] - o[i][0], d1 = f[10] - o[i][1], d2 = f[11] - o[i][2];
        const double *zi = z[i];
        J[0 * NJ + i] = k * (zi[1] * d2 - zi[2] * d1);
        J[1 * NJ + i] = k * (zi[2] * d0 - zi[0] * d2);
        J[2 * NJ + i] = k * (zi[0] * d1 - zi[1] * d0);
        J[3 * NJ + i] = k * zi[0];
        J[4 * NJ + i] = k * zi[1];
        J[5 * NJ + i] = k * zi[2];
    }
}

/* v[i] = float(args[i + 1]) for i < n; -1 with the error set */
static int
float_args(PyObject *const *args, int n, double *v)
{
    for (int i = 0; i < n; i++) {
        v[i] = PyFloat_AsDouble(args[i + 1]);
        if (v[i] == -1.0 && PyErr_Occurred()) {
            return -1;
        }
    }
    return 0;
}

static int
joints_from_args(PyObject *const *args, Py_ssize_t nargs, const char *what, double q[NJ])
{
    if (nargs != NJ + 1) {
        PyErr_Format(PyExc_TypeError, "%s() takes the chain and %d joint angles (%zd given)",
                     what, NJ, nargs - 1);
        return -1;
    }
    return float_args(args, NJ, q);
}

/* a new float64 array of the given shape from numpy.empty, its data in *data */
static PyObject *
new_array(PyObject *shape, Py_ssize_t count, double **data, Py_buffer *view)
{
    PyObject *arr = PyObject_CallOneArg(np_empty, shape);
    if (arr == NULL) {
        return NULL;
    }
    if (PyObject_GetBuffer(arr, view, PyBUF_WRITABLE | PyBUF_C_CONTIGUOUS) < 0) {
        Py_DECREF(arr);
        return NULL;
    }
    if (view->len != count * (Py_ssize_t)sizeof(double)) {
        PyBuffer_Release(view);
        Py_DECREF(arr);
        PyErr_SetString(PyExc_RuntimeError, "numpy.empty returned an unexpected buffer");
        return NULL;
    }
    *data = (double *)view->buf;
    return arr;
}

static void
matrix16(const double f[12], double *out)
{
    for (int r = 0; r < 3; r++) {
        out[4 * r + 0] = f[r];
        out[4 * r + 1] = f[3 + r];
        out[4 * r + 2] = f[6 + r];
        out[4 * r + 3] = f[9 + r];
    }
    out[12] = 0.0; out[13] = 0.0; out[14] = 0.0; out[15] = 1.0;
}

static PyObject *
float_tuple(const double *v, int n)
{
    PyObject *t = PyTuple_New(n);
    if (t == NULL) {
        return NULL;
    }
    for (int i = 0; i < n; i++) {
        PyObject *x = PyFloat_FromDouble(v[i]);
        if (x == NULL) {
            Py_DECREF(t);
            return NULL;
        }
        PyTuple_SET_ITEM(t, i, x);
    }
    return t;
}

/* a list of n tuples of width floats: row order[k] (order NULL: row k) of rows */
static PyObject *
tuple_list(const double *rows, int width, const int *order, int n)
{
    PyObject *out = PyList_New(n);
    for (int k = 0; out != NULL && k < n; k++) {
        PyObject *t = float_tuple(rows + (size_t)width * (order == NULL ? k : order[k]), width);
        if (t == NULL) {
            Py_CLEAR(out);
            break;
        }
        PyList_SET_ITEM(out, k, t);
    }
    return out;
}

static PyObject *
py_fk(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    Chain ch;
    double q[NJ], f[12], *out;
    Py_buffer view;
    if (nargs < 1 || get_chain(args[0], &ch) < 0 || joints_from_args(args, nargs, "fk", q) < 0) {
        return NULL;
    }
    tcp_frame(&ch, q, f);
    PyObject *arr = new_array(shape44, 16, &out, &view);
    if (arr != NULL) {
        matrix16(f, out);
        PyBuffer_Release(&view);
    }
    return arr;
}

static PyObject *
py_frame(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    Chain ch;
    double q[NJ], f[12];
    if (nargs < 1 || get_chain(args[0], &ch) < 0 ||
        joints_from_args(args, nargs, "frame", q) < 0) {
        return NULL;
    }
    tcp_frame(&ch, q, f);
    return float_tuple(f, 12);
}

static PyObject *
py_jacobian(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    Chain ch;
    double q[NJ], v[42], *out;
    Py_buffer view;
    if (nargs < 1 || get_chain(args[0], &ch) < 0 ||
        joints_from_args(args, nargs, "jacobian", q) < 0) {
        return NULL;
    }
    frame_jacobian(&ch, q, 0, v);
    PyObject *arr = new_array(shape65, 30, &out, &view);
    if (arr != NULL) {
        memcpy(out, v + 12, 30 * sizeof(double));
        PyBuffer_Release(&view);
    }
    return arr;
}

static int
f64_buffer(PyObject *o, Py_buffer *v, int flags, Py_ssize_t count)
{
    if (PyObject_GetBuffer(o, v, flags | PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) < 0) {
        return -1;
    }
    if (v->format == NULL || strcmp(v->format, "d") != 0 ||
        (count >= 0 && v->len != count * (Py_ssize_t)sizeof(double))) {
        PyBuffer_Release(v);
        PyErr_SetString(PyExc_ValueError, "fk_batch: Q must be float64 (N, 5), out (N, 4, 4)");
        return -1;
    }
    return 0;
}

/* Batch FK over LANES poses at a time, structure of arrays: every statement is a loop over
 * the lanes (vectorised by the compiler), the twist's kind chosen once per row. */
#define LANES 8

enum { KIND_0, KIND_P90, KIND_M90, KIND_GENERIC };

static int
twist_kind(const Link *L)
{
    if (L->ca == 1.0 && L->sa == 0.0) {
        return KIND_0;
    }
    if (L->ca == 0.0 && L->sa == 1.0) {
        return KIND_P90;
    }
    if (L->ca == 0.0 && L->sa == -1.0) {
        return KIND_M90;
    }
    return KIND_GENERIC;
}

typedef double lane_t[LANES];

/* inlined into each of batch_block's target clones (a call would run the default, SSE2,
 * build of it from the AVX2 clone) */
#if defined(__GNUC__)
#define LANE_INLINE static inline __attribute__((always_inline))
#else
#define LANE_INLINE static inline
#endif

LANE_INLINE void
step_lanes(lane_t f[12], const Link *L, int kind, const lane_t c, const lane_t s)
{
    lane_t nx[3], u[3];
    double a = L->a, d = L->d, ca = L->ca, sa = L->sa;
    for (int i = 0; i < 3; i++) {
        for (int l = 0; l < LANES; l++) {
            nx[i][l] = c[l] * f[i][l] + s[l] * f[3 + i][l];
            u[i][l] = c[l] * f[3 + i][l] - s[l] * f[i][l];
        }
        for (int l = 0; l < LANES; l++) {
            f[9 + i][l] += a * nx[i][l] + d * f[6 + i][l];
        }
        memcpy(f[i], nx[i], sizeof nx[i]);
    }
    /* the twist: a permutation for 0 and +-90 degrees (what the generic form gives) */
    switch (kind) {
    case KIND_0:
        memcpy(f[3], u, sizeof u);
        break;
    case KIND_P90:
        memcpy(f[3], f[6], sizeof u);
        for (int i = 0; i < 3; i++) {
            for (int l = 0; l < LANES; l++) {
                f[6 + i][l] = -u[i][l];
            }
        }
        break;
    case KIND_M90:
        for (int i = 0; i < 3; i++) {
            for (int l = 0; l < LANES; l++) {
                f[3 + i][l] = -f[6 + i][l];
            }
        }
        memcpy(f[6], u, sizeof u);
        break;
    default:
        for (int i = 0; i < 3; i++) {
            for (int l = 0; l < LANES; l++) {
                double z = f[6 + i][l];
                f[3 + i][l] = ca * u[i][l] + sa * z;
                f[6 + i][l] = ca * z - sa * u[i][l];
            }
        }
    }
}

/* sin and cos of the NJ * LANES angles x (radians, |x| < 1e15), branch-free so that the
 * compiler vectorises it, all joints in one loop (independent chains in flight: one joint's
 * eight were latency-bound), where the C library's sincos is a call per angle: x = 2 pi k + r
 * (2 pi in two parts; k rounded by the 1.5 * 2^52 trick, SSE2 having no rounding op), the
 * Taylor series of r / 8 to r^13 / r^14 (truncation below 1e-17), then three double-angle
 * steps. Error below 2e-15 (tests/kinematics/test_native.py: 1e-9 on the pose against the
 * Python path). */
LANE_INLINE void
sincos_joints(const double *x, double *s, double *c)
{
    const double inv2pi = 0.15915494309189533577, tp_hi = 6.28318530717958623200,
                 tp_lo = 2.44929359829470635445e-16, M = 6755399441055744.0;
    for (int l = 0; l < NJ * LANES; l++) {
        double k = (x[l] * inv2pi + M) - M;
        double r = 0.125 * ((x[l] - k * tp_hi) - k * tp_lo), r2 = r * r;
        double sp = 1.0 / 6227020800.0;
        sp = sp * r2 - 1.0 / 39916800.0;
        sp = sp * r2 + 1.0 / 362880.0;
        sp = sp * r2 - 1.0 / 5040.0;
        sp = sp * r2 + 1.0 / 120.0;
        sp = sp * r2 - 1.0 / 6.0;
        double cp = -1.0 / 87178291200.0;
        cp = cp * r2 + 1.0 / 479001600.0;
        cp = cp * r2 - 1.0 / 3628800.0;
        cp = cp * r2 + 1.0 / 40320.0;
        cp = cp * r2 - 1.0 / 720.0;
        cp = cp * r2 + 1.0 / 24.0;
        double s1 = r + r * r2 * sp, c1 = 1.0 - 0.5 * r2 + r2 * r2 * cp;
        for (int d = 0; d < 3; d++) { /* sin 2a = 2 sin a cos a, cos 2a = (c - s)(c + s) */
            double s2 = 2.0 * s1 * c1;
            c1 = (c1 - s1) * (c1 + s1);
            s1 = s2;
        }
        s[l] = s1;
        c[l] = c1;
    }
}

/* LANES poses from Q (row-major (LANES, NJ): joint degrees) into out */
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
__attribute__((target_clones("avx2", "default")))
#endif
static void
batch_block(const Chain *ch, const int kinds[NJ + 2], const double *Q, double *out)
{
    lane_t f[12], tc, ts, th[NJ], sj[NJ], cj[NJ];
    double b[12];
    int identity = kinds[NJ + 1];
    base_frame(ch, b);
    for (int i = 0; i < 12; i++) {
        for (int l = 0; l < LANES; l++) {
            f[i][l] = b[i];
        }
    }
    for (int j = 0; j < NJ; j++) {
        double sc = ch->link[j].scale, off = ch->link[j].offset;
        for (int l = 0; l < LANES; l++) {
            th[j][l] = sc * Q[NJ * l + j] + off;
        }
    }
    sincos_joints(&th[0][0], &sj[0][0], &cj[0][0]);
    for (int j = 0; j < NJ; j++) {
        const double *c = cj[j], *s = sj[j];
        if (j == 0 && identity) {
            /* step_lanes from the identity frame, its products by 0 and 1 left out */
            const Link *L = &ch->link[0];
            for (int l = 0; l < LANES; l++) {
                f[0][l] = c[l];
                f[1][l] = s[l];
                f[2][l] = 0.0;
                f[3][l] = -L->ca * s[l];
                f[4][l] = L->ca * c[l];
                f[5][l] = L->sa;
                f[6][l] = L->sa * s[l];
                f[7][l] = -L->sa * c[l];
                f[8][l] = L->ca;
                f[9][l] = L->a * c[l];
                f[10][l] = L->a * s[l];
                f[11][l] = L->d;
            }
            continue;
        }
        step_lanes(f, &ch->link[j], kinds[j], c, s);
    }
    for (int l = 0; l < LANES; l++) {
        tc[l] = ch->tool_c;
        ts[l] = ch->tool_s;
    }
    step_lanes(f, &ch->tool, kinds[NJ], tc, ts);
    for (int l = 0; l < LANES; l++) {
        double *o = out + 16 * l;
        for (int r = 0; r < 3; r++) {
            o[4 * r + 0] = f[r][l];
            o[4 * r + 1] = f[3 + r][l];
            o[4 * r + 2] = f[6 + r][l];
            o[4 * r + 3] = f[9 + r][l];
        }
        o[12] = 0.0; o[13] = 0.0; o[14] = 0.0; o[15] = 1.0;
    }
}

/* fk_batch(chain, Q, out): Q C-contiguous float64 (N, 5), joint degrees; out a writable
 * C-contiguous float64 (N, 4, 4), out[k] the TCP pose of row k. The GIL is released. */
static PyObject *
py_fk_batch(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    Chain ch;
    Py_buffer tv, ov;
    int kinds[NJ + 2]; /* per row, then whether the base is the identity */
    if (nargs != 3) {
        PyErr_SetString(PyExc_TypeError, "fk_batch(chain, Q, out)");
        return NULL;
    }
    if (get_chain(args[0], &ch) < 0 || f64_buffer(args[1], &tv, 0, -1) < 0) {
        return NULL;
    }
    Py_ssize_t n = tv.len / (Py_ssize_t)(NJ * sizeof(double));
    if (tv.len != n * (Py_ssize_t)(NJ * sizeof(double))) {
        PyBuffer_Release(&tv);
        PyErr_SetString(PyExc_ValueError, "fk_batch: Q must be float64 (N, 5)");
        return NULL;
    }
    if (f64_buffer(args[2], &ov, PyBUF_WRITABLE, n * 16) < 0) {
        PyBuffer_Release(&tv);
        return NULL;
    }
    for (int j = 0; j < NJ; j++) {
        kinds[j] = twist_kind(&ch.link[j]);
    }
    kinds[NJ] = twist_kind(&ch.tool);
    static const double eye[12] = {1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0};
    kinds[NJ + 1] = memcmp(ch.base, eye, sizeof eye) == 0;
    const double *Q = (const double *)tv.buf;
    double *out = (double *)ov.buf;
    Py_BEGIN_ALLOW_THREADS
    Py_ssize_t k = 0;
    for (; k + LANES <= n; k += LANES) {
        batch_block(&ch, kinds, Q + NJ * k, out + 16 * k);
    }
    if (k < n) { /* the tail through a padded block */
        double qpad[NJ * LANES] = {0.0}, opad[16 * LANES];
        memcpy(qpad, Q + NJ * k, (size_t)(n - k) * NJ * sizeof(double));
        batch_block(&ch, kinds, qpad, opad);
        memcpy(out + 16 * k, opad, (size_t)(n - k) * 16 * sizeof(double));
    }
    Py_END_ALLOW_THREADS
    PyBuffer_Release(&tv);
    PyBuffer_Release(&ov);
    Py_RETURN_NONE;
}

/* ---------------------------------------------------------------- nearest-mode Newton */

typedef struct {
    int kind; /* 'b' approach, 'c' pitch */
    int hold; /* joint without a column, or -1 */
    double P[3];
    double g[9]; /* (c): g[0] = sin(pitch); (b): perpendiculars e, f, then the approach */
    double lam0, max_step, pos_tol, dir_tol, check, w;
} Task;

/* kinematics.ik_numeric._newton_source's newton(): squared position and direction errors
 * and the damped step dq (returns 0), or 1 when J J^T + lam I is not positive definite */
static int
newton_eval(const Chain *ch, const Task *t, const double q[NJ], double lam, double *pos2,
            double *dir2, double dq[NJ])
{
    double v[42], r[5], J[5][NJ];
    int m;
    frame_jacobian(ch, q, 1, v);
    const double *wx = v + 27, *wy = v + 32, *wz = v + 37, w = t->w;
    r[0] = v[9] - t->P[0];
    r[1] = v[10] - t->P[1];
    r[2] = v[11] - t->P[2];
    *pos2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
    for (int row = 0; row < 3; row++) {
        for (int k = 0; k < NJ; k++) {
            J[row][k] = k == t->hold ? 0.0 : v[12 + NJ * row + k];
        }
    }
    if (t->kind == 'c') {
        double d1 = v[8] - t->g[0];
        *dir2 = d1 * d1;
        r[3] = w * d1;
        double wa0 = w * v[6], wa1 = w * v[7];
        for (int k = 0; k < NJ; k++) {
            J[3][k] = k == t->hold ? 0.0 : wx[k] * wa1 - wy[k] * wa0;
        }
        m = 4;
    } else {
        const double *e = t->g, *fv = t->g + 3, *ga = t->g + 6;
        double d1 = v[6] * e[0] + v[7] * e[1] + v[8] * e[2];
        double d2 = v[6] * fv[0] + v[7] * fv[1] + v[8] * fv[2];
        *dir2 = d1 * d1 + d2 * d2;
        if (v[6] * ga[0] + v[7] * ga[1] + v[8] * ga[2] < 0.0) {
            *dir2 = 4.0; /* the tool reversed: those rows vanish there too */
        }
        r[3] = w * d1;
        r[4] = w * d2;
        for (int row = 3; row < 5; row++) {
            const double *x = row == 3 ? e : fv;
            double c0 = w * (v[7] * x[2] - v[8] * x[1]);
            double c1 = w * (v[8] * x[0] - v[6] * x[2]);
            double c2 = w * (v[6] * x[1] - v[7] * x[0]);
            for (int k = 0; k < NJ; k++) {
                J[row][k] = k == t->hold ? 0.0 : wx[k] * c0 + wy[k] * c1 + wz[k] * c2;
            }
        }
        m = 5;
    }
    /* dq = -J^T (J J^T + lam I)^-1 r: Cholesky, two triangular solves */
    double L[5][5], d[5], y[5], x[5];
    for (int i = 0; i < m; i++) {
        for (int j = 0; j <= i; j++) {
            double a = 0.0;
            int first = 1;
            for (int k = 0; k < NJ; k++) {
                if (k == t->hold) {
                    continue;
                }
                double p = J[i][k] * J[j][k];
                a = first ? p : a + p;
                first = 0;
            }
            if (i == j) {
                a += lam;
            }
            for (int k = 0; k < j; k++) {
                a -= L[i][k] * L[j][k];
            }
            if (i == j) {
                if (!(a > 0.0)) {
                    return 1;
                }
                d[i] = 1.0 / sqrt(a);
            } else {
                L[i][j] = a * d[j];
            }
        }
    }
    for (int i = 0; i < m; i++) {
        double a = r[i];
        for (int k = 0; k < i; k++) {
            a -= L[i][k] * y[k];
        }
        y[i] = a * d[i];
    }
    for (int i = m - 1; i >= 0; i--) {
        double a = y[i];
        for (int k = i + 1; k < m; k++) {
            a -= L[k][i] * x[k];
        }
        x[i] = a * d[i];
    }
    for (int k = 0; k < NJ; k++) {
        if (k == t->hold) {
            dq[k] = 0.0;
            continue;
        }
        double a = J[0][k] * x[0];
        for (int i = 1; i < m; i++) {
            a += J[i][k] * x[i];
        }
        dq[k] = -a;
    }
    return 0;
}

static double
clip(double v, double lo, double hi)
{
    double x = v > lo ? v : lo; /* Python's max(lo, v), then min(hi, x) */
    return x < hi ? x : hi;
}

static int
converged_frame(const Task *t, const double f[12])
{
    double e0 = f[9] - t->P[0], e1 = f[10] - t->P[1], e2 = f[11] - t->P[2];
    if (!(e0 * e0 + e1 * e1 + e2 * e2 <= t->pos_tol * t->pos_tol)) {
        return 0;
    }
    if (t->kind == 'c') {
        return fabs(f[8] - t->g[0]) <= t->dir_tol;
    }
    double a0 = f[6] - t->g[6], a1 = f[7] - t->g[7], a2 = f[8] - t->g[8];
    return a0 * a0 + a1 * a1 + a2 * a2 <= t->dir_tol * t->dir_tol;
}

/* kinematics.ik_numeric.newton_near's loop; 1 with q the solution, 0 none */
static int
newton_near(const Chain *ch, const Task *t, const double lo[NJ], const double hi[NJ],
            int max_iter, double q[NJ])
{
    double tol2 = t->pos_tol * t->pos_tol, dtol2 = t->dir_tol * t->dir_tol, w2 = t->w * t->w;
    double cost_prev = INFINITY, lam = t->lam0, q_prev[NJ], dq[NJ], f[12], pos2, dir2, cost;
    int cheap = 0;
    for (int i = 0; i < NJ; i++) {
        q[i] = clip(q[i], lo[i], hi[i]);
    }
    memcpy(q_prev, q, sizeof q_prev);
    for (int it = 0; it < 3 * max_iter; it++) {
        if (cheap) {
            tcp_frame(ch, q, f);
            if (converged_frame(t, f)) {
                return 1;
            }
        }
        int none = newton_eval(ch, t, q, lam, &pos2, &dir2, dq);
        if (pos2 <= tol2 && dir2 <= dtol2) {
            return 1;
        }
        cost = pos2 + w2 * dir2;
        if (cost >= cost_prev) {
            lam *= 100.0;
            if (lam > 1e-2) {
                return 0;
            }
            memcpy(q, q_prev, sizeof q_prev);
            none = newton_eval(ch, t, q, lam, &pos2, &dir2, dq);
            cost = cost_prev;
        } else {
            cost_prev = cost;
            memcpy(q_prev, q, sizeof q_prev);
            lam = t->lam0;
        }
        if (none) {
            return 0;
        }
        double mx = fabs(dq[0]);
        for (int k = 1; k < NJ; k++) {
            double a = fabs(dq[k]);
            if (a > mx) {
                mx = a;
            }
        }
        double k = mx > t->max_step ? t->max_step / mx : 1.0;
        for (int i = 0; i < NJ; i++) {
            q[i] = clip(q[i] + k * dq[i], lo[i], hi[i]);
        }
        cheap = cost < t->check;
    }
    return 0;
}

static int
doubles(PyObject *seq, double *out, Py_ssize_t n, const char *what)
{
    PyObject *fast = PySequence_Fast(seq, what);
    if (fast == NULL) {
        return -1;
    }
    if (PySequence_Fast_GET_SIZE(fast) != n) {
        Py_DECREF(fast);
        PyErr_Format(PyExc_ValueError, "%s: expected %zd numbers", what, n);
        return -1;
    }
    PyObject **items = PySequence_Fast_ITEMS(fast);
    for (Py_ssize_t i = 0; i < n; i++) {
        out[i] = PyFloat_AsDouble(items[i]);
        if (out[i] == -1.0 && PyErr_Occurred()) {
            Py_DECREF(fast);
            return -1;
        }
    }
    Py_DECREF(fast);
    return 0;
}

/* the Task's constants from newton_near's consts (lam, max step, pos tol, dir tol, check,
 * orientation weight) */
static void
task_consts(Task *t, const double c[6])
{
    t->lam0 = c[0];
    t->max_step = c[1];
    t->pos_tol = c[2];
    t->dir_tol = c[3];
    t->check = c[4];
    t->w = c[5];
}

/* newton_near(chain, kind, hold, q0, P, g, lo, hi, consts, max_iter) -> list | None
 * kind "b" or "c"; hold a joint index or None; g: sin(pitch) or the 9 floats of
 * kinematics.ik_numeric.newton_near; consts: (lam, max step, pos tol, dir tol, check,
 * orientation weight) */
static PyObject *
py_newton_near(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    Chain ch;
    Task t;
    double q[NJ], lo[NJ], hi[NJ], c[6];
    if (nargs != 10) {
        PyErr_SetString(PyExc_TypeError,
                        "newton_near(chain, kind, hold, q0, P, g, lo, hi, consts, max_iter)");
        return NULL;
    }
    if (get_chain(args[0], &ch) < 0) {
        return NULL;
    }
    const char *kind = PyUnicode_Check(args[1]) ? PyUnicode_AsUTF8(args[1]) : NULL;
    if (kind == NULL || (strcmp(kind, "b") != 0 && strcmp(kind, "c") != 0)) {
        PyErr_SetString(PyExc_ValueError, "newton_near: kind must be 'b' or 'c'");
        return NULL;
    }
    t.kind = kind[0];
    t.hold = -1;
    if (args[2] != Py_None) {
        long h = PyLong_AsLong(args[2]);
        if (h == -1 && PyErr_Occurred()) {
            return NULL;
        }
        t.hold = h >= 0 && h < NJ ? (int)h : -1;
    }
    if (doubles(args[3], q, NJ, "q0") < 0 || doubles(args[4], t.P, 3, "position") < 0 ||
        doubles(args[6], lo, NJ, "lo") < 0 || doubles(args[7], hi, NJ, "hi") < 0 ||
        doubles(args[8], c, 6, "consts") < 0) {
        return NULL;
    }
    if (t.kind == 'c') {
        t.g[0] = PyFloat_AsDouble(args[5]);
        if (t.g[0] == -1.0 && PyErr_Occurred()) {
            return NULL;
        }
    } else if (doubles(args[5], t.g, 9, "g") < 0) {
        return NULL;
    }
    long max_iter = PyLong_AsLong(args[9]);
    if (max_iter == -1 && PyErr_Occurred()) {
        return NULL;
    }
    task_consts(&t, c);
    if (!newton_near(&ch, &t, lo, hi, (int)max_iter, q)) {
        Py_RETURN_NONE;
    }
    PyObject *tq = float_tuple(q, NJ), *out = tq == NULL ? NULL : PySequence_List(tq);
    Py_XDECREF(tq);
    return out;
}

/* ---------------------------------------------------------------- geometric starts */

/* Python's float modulo (the sign of the divisor) */
static double
py_mod(double x, double m)
{
    double r = fmod(x, m);
    if (r != 0.0) {
        if ((m < 0.0) != (r < 0.0)) {
            r += m;
        }
    } else {
        r = copysign(0.0, m);
    }
    return r;
}

/* kinematics.ik_geometry.ArmGeometry.q_from_theta */
static double
q_from_theta(double th, double offset, double scale, double centre)
{
    double q = (th - offset) / scale;
    return centre + py_mod(q - centre + 180.0, 360.0) - 180.0;
}

/* geometry packed by kinematics/native.py (NativeFK.geometry): ArmGeometry._fast (14), then
 * offset, scale, centre (5 each), the widened limits (lo, hi per arm joint, 6), the base
 * rotation (row-major) and position, the tool length (NaN: none) */
typedef struct {
    double a4, d4, a5, d5, ca3, sa3, sg, a1, d1, a2, a3, d23, sa4, phi;
    double offset[NJ], scale[NJ], centre[NJ];
    double wide[6];
    double base_r[9], base_p[3], tool_length; /* ArmGeometry's; tool_length NaN for None */
} Geo;

static int
get_geo(PyObject *o, Geo *g)
{
    if (!PyBytes_Check(o) || PyBytes_GET_SIZE(o) != (Py_ssize_t)sizeof(Geo)) {
        PyErr_SetString(PyExc_TypeError, "geometry must be bytes (native.pack_geometry)");
        return -1;
    }
    memcpy(g, PyBytes_AS_STRING(o), sizeof(Geo));
    return 0;
}

/* ArmGeometry.approach_map_fast for wrist branch 0: arm thetas th[3], wrist (t4, t5) */
static void
approach_map_fast(const Geo *g, double X, double Y, double Z, const double ab[3], int branch,
                  double th4, double th5, double th[3], double *t4, double *t5)
{
    double c4 = cos(th4), s4 = sin(th4);
    double r5 = g->a4 + g->a5 * cos(th5);
    double tt5 = g->a5 * sin(th5);
    double wx = r5 * c4 + g->d5 * g->sa4 * s4, wy = r5 * s4 - g->d5 * g->sa4 * c4;
    double wz = g->d4 + tt5 * g->sa4;
    double vx = g->a3 + wx, vy = g->ca3 * wy - g->sa3 * wz;
    double h = g->d23 + g->sa3 * wy + g->ca3 * wz;
    double rho2 = X * X + Y * Y - h * h;
    double r = rho2 < 0.0 ? 0.0 : sqrt(rho2);
    if (branch & 1) {
        r = -r;
    }
    double sgh = g->sg * h;
    double cx = X * r - sgh * Y, cy = Y * r + sgh * X;
    double x1 = r - g->a1, y1 = g->sg * (Z - g->d1);
    double L2 = vx * vx + vy * vy, L = sqrt(L2);
    double cg = (x1 * x1 + y1 * y1 - g->a2 * g->a2 - L2) / (2.0 * g->a2 * L);
    if (cg > 1.0 || cg < -1.0) {
        cg = cg > 0 ? 1.0 : -1.0;
    }
    double sgm = sqrt(1.0 - cg * cg);
    if (branch & 2) {
        sgm = -sgm;
    }
    th[2] = atan2(sgm * vx - cg * vy, cg * vx + sgm * vy);
    double c2 = g->a2 + L * cg, s2 = L * sgm;
    th[1] = atan2(y1 * c2 - x1 * s2, x1 * c2 + y1 * s2);
    double n = hypot(cx, cy), c, s;
    if (n > 1e-100) {
        c = cx / n;
        s = cy / n;
    } else {
        double t1 = atan2(cy, cx);
        c = cos(t1);
        s = sin(t1);
    }
    double x = c * ab[0] + s * ab[1], y = c * ab[1] - s * ab[0];
    double z = -g->sg * y;
    y = g->sg * ab[2];
    double t23 = th[1] + th[2];
    c = cos(t23);
    s = sin(t23);
    double nx = c * x + s * y, ny = c * y - s * x;
    double e1 = g->ca3 * ny + g->sa3 * z, e2 = g->ca3 * z - g->sa3 * ny;
    double u = hypot(nx, e1);
    *t4 = (-1e-12 < u && u < 1e-12) ? th4 : atan2(e1, nx) - atan2(0.0, u);
    *t5 = atan2(e2 * g->sa4, u) - g->phi;
    th[0] = atan2(cy, cx);
}

static double
dist2(const double *a, const double *b, int n)
{
    double d = 0.0;
    for (int i = 0; i < n; i++) {
        d += (a[i] - b[i]) * (a[i] - b[i]);
    }
    return d;
}


/* kinematics.ik_near._approach_start's candidates for the world target W and approach a:
 * cand[order[k]], nearest q0 first; their count (0 without a tool length) */
static int
approach_cands(const Geo *g, const double W[3], const double a[3], const double q0[NJ],
               double cand[8][NJ], int order[8])
{
    double dist[8];
    int n = 0;
    if (isnan(g->tool_length)) {
        return 0;
    }
    /* ArmGeometry.to_base of the wrist centre P - L a, dir_to_base of a */
    const double *r = g->base_r, L = g->tool_length;
    double x = W[0] - L * a[0] - g->base_p[0], y = W[1] - L * a[1] - g->base_p[1];
    double z = W[2] - L * a[2] - g->base_p[2];
    double P[3] = {r[0] * x + r[3] * y + r[6] * z, r[1] * x + r[4] * y + r[7] * z,
                   r[2] * x + r[5] * y + r[8] * z};
    double ab[3] = {r[0] * a[0] + r[3] * a[1] + r[6] * a[2],
                    r[1] * a[0] + r[4] * a[1] + r[7] * a[2],
                    r[2] * a[0] + r[5] * a[1] + r[8] * a[2]};
    double th4 = g->scale[3] * q0[3] + g->offset[3], th5 = g->scale[4] * q0[4] + g->offset[4];
    for (int branch = 0; branch < 4; branch++) {
        double th[3], t4, t5;
        approach_map_fast(g, P[0], P[1], P[2], ab, branch, th4, th5, th, &t4, &t5);
        int singular = t4 == th4 && fabs(cos(t5 + g->phi)) < 1e-11;
        double wr[2][2] = {{t4, t5}, {singular ? t4 : t4 - M_PI, M_PI - t5 - 2.0 * g->phi}};
        for (int w = 0; w < 2; w++, n++) {
            double *q = cand[n];
            for (int i = 0; i < 3; i++) {
                q[i] = q_from_theta(th[i], g->offset[i], g->scale[i], g->centre[i]);
            }
            q[3] = q_from_theta(wr[w][0], g->offset[3], g->scale[3], g->centre[3]);
            q[4] = q_from_theta(wr[w][1], g->offset[4], g->scale[4], g->centre[4]);
            dist[n] = dist2(q, q0, NJ);
            /* insertion: after every candidate not farther (stable, as Python's sort) */
            int k = n;
            while (k > 0 && dist[order[k - 1]] > dist[n]) {
                order[k] = order[k - 1];
                k--;
            }
            order[k] = n;
        }
    }
    return n;
}

/* approach_start(geo, P(3), a(3), q0(5)) -> the candidates of
 * kinematics.ik_near._approach_start for the world target P and approach a (four arm
 * branches, two wrists each), nearest q0 first (a stable order: ties keep the branch
 * order), before the clip; [] without a tool length */
static PyObject *
py_approach_start(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    Geo g;
    double W[3], a[3], q0[NJ], cand[8][NJ];
    int order[8];
    if (nargs != 4) {
        PyErr_SetString(PyExc_TypeError, "approach_start(geo, P, a, q0)");
        return NULL;
    }
    if (get_geo(args[0], &g) < 0 || doubles(args[1], W, 3, "P") < 0 ||
        doubles(args[2], a, 3, "a") < 0 || doubles(args[3], q0, NJ, "q0") < 0) {
        return NULL;
    }
    int n = approach_cands(&g, W, a, q0, cand, order);
    return tuple_list(&cand[0][0], NJ, order, n);
}

/* approach_near(chain, geo, P(3), a(3), rows(9), q0(5, clipped), lo, hi, consts, max_iter,
 * far_mm) -> (q or None, starts_first): kinematics.ik_near.nearest_approach's Newton
 * sequence in one call: Newton (b) from q0, then from each geometric start nearest q0
 * first, then (when q0's TCP is more than far_mm from P, which puts the starts first) from
 * q0; starts_first tells which came first. rows: ik_numeric.approach_rows(a). */
static PyObject *
py_approach_near(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    Chain ch;
    Geo g;
    Task t;
    double W[3], a[3], q0[NJ], lo[NJ], hi[NJ], c[6], f[12], q[NJ], cand[8][NJ];
    int order[8];
    if (nargs != 11) {
        PyErr_SetString(PyExc_TypeError, "approach_near(chain, geo, P, a, rows, q0, lo, hi, "
                                         "consts, max_iter, far_mm)");
        return NULL;
    }
    if (get_chain(args[0], &ch) < 0 || get_geo(args[1], &g) < 0 ||
        doubles(args[2], W, 3, "P") < 0 || doubles(args[3], a, 3, "a") < 0 ||
        doubles(args[4], t.g, 9, "rows") < 0 || doubles(args[5], q0, NJ, "q0") < 0 ||
        doubles(args[6], lo, NJ, "lo") < 0 || doubles(args[7], hi, NJ, "hi") < 0 ||
        doubles(args[8], c, 6, "consts") < 0) {
        return NULL;
    }
    long max_iter = PyLong_AsLong(args[9]);
    double far_mm = PyFloat_AsDouble(args[10]);
    if (PyErr_Occurred()) {
        return NULL;
    }
    t.kind = 'b';
    t.hold = -1;
    memcpy(t.P, W, sizeof W);
    task_consts(&t, c);
    tcp_frame(&ch, q0, f);
    double dx = f[9] - W[0], dy = f[10] - W[1], dz = f[11] - W[2];
    int far = dx * dx + dy * dy + dz * dz > far_mm * far_mm, found = 0;
    if (!far) {
        memcpy(q, q0, sizeof q);
        found = newton_near(&ch, &t, lo, hi, (int)max_iter, q);
    }
    int n = found ? 0 : approach_cands(&g, W, a, q0, cand, order);
    for (int k = 0; !found && k < n; k++) {
        memcpy(q, cand[order[k]], sizeof q);
        found = newton_near(&ch, &t, lo, hi, (int)max_iter, q);
    }
    if (!found && far) {
        memcpy(q, q0, sizeof q);
        found = newton_near(&ch, &t, lo, hi, (int)max_iter, q);
    }
    PyObject *tq = found ? float_tuple(q, NJ) : Py_NewRef(Py_None);
    return tq == NULL ? NULL : Py_BuildValue("(NO)", tq, far ? Py_True : Py_False);
}

/* pitch_start(chain, geo, target(3), q0(5)) -> kinematics.ik_near._pitch_start's arm
 * (q1, q2, q3) nearest q0's (ArmGeometry.arm_all_q over the widened limits, the TCP in
 * frame 3 for q0's wrist), or None */
static PyObject *
py_pitch_start(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    Chain ch;
    Geo g;
    double P[3], q0[NJ], best = INFINITY, pick[3];
    int found = 0;
    if (nargs != 4) {
        PyErr_SetString(PyExc_TypeError, "pitch_start(chain, geo, target, q0)");
        return NULL;
    }
    if (get_chain(args[0], &ch) < 0 || get_geo(args[1], &g) < 0 ||
        doubles(args[2], P, 3, "target") < 0 || doubles(args[3], q0, NJ, "q0") < 0) {
        return NULL;
    }
    /* the TCP in frame 3 (ArmGeometry.tcp3): joints 4, 5 and the tool from the identity */
    double f[12] = {1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0};
    for (int i = 3; i < NJ; i++) {
        step(f, &ch.link[i], ch.link[i].scale * q0[i] + ch.link[i].offset);
    }
    step_cs(f, &ch.tool, ch.tool_c, ch.tool_s);
    double wx = f[9], wy = f[10], wz = f[11], X = P[0], Y = P[1], Z = P[2];
    double vx = g.a3 + wx, vy = g.ca3 * wy - g.sa3 * wz;
    double h = g.d23 + g.sa3 * wy + g.ca3 * wz;
    double rho2 = X * X + Y * Y - h * h;
    if (rho2 < 0.0) {
        Py_RETURN_NONE;
    }
    double r0 = sqrt(rho2), base = atan2(Y, X), y1 = g.sg * (Z - g.d1), a2 = g.a2;
    double L2 = vx * vx + vy * vy, L = sqrt(L2), phi = atan2(vy, vx);
    const double *lim = g.wide;
    for (int ir = 0; ir < (r0 != 0.0 ? 2 : 1); ir++) {
        double r = ir ? -r0 : r0;
        double q1 = (base - atan2(-g.sg * h, r) - g.offset[0]) / g.scale[0];
        q1 = g.centre[0] + py_mod(q1 - g.centre[0] + 180.0, 360.0) - 180.0;
        if (q1 < lim[0] - 1e-9 || q1 > lim[1] + 1e-9) {
            continue;
        }
        double x1 = r - g.a1;
        double cg = (x1 * x1 + y1 * y1 - a2 * a2 - L2) / (2.0 * a2 * L);
        if (cg > 1.0 || cg < -1.0) {
            if (fabs(cg) > 1.0 + 1e-12) {
                continue;
            }
            cg = cg > 0 ? 1.0 : -1.0;
        }
        double s0 = sqrt(1.0 - cg * cg), e = atan2(y1, x1);
        for (int is = 0; is < (s0 != 0.0 ? 2 : 1); is++) {
            double sgm = is ? -s0 : s0;
            double q3 = (atan2(sgm, cg) - phi - g.offset[2]) / g.scale[2];
            q3 = g.centre[2] + py_mod(q3 - g.centre[2] + 180.0, 360.0) - 180.0;
            if (q3 < lim[4] - 1e-9 || q3 > lim[5] + 1e-9) {
                continue;
            }
            double q2 = (e - atan2(L * sgm, a2 + L * cg) - g.offset[1]) / g.scale[1];
            q2 = g.centre[1] + py_mod(q2 - g.centre[1] + 180.0, 360.0) - 180.0;
            if (q2 < lim[2] - 1e-9 || q2 > lim[3] + 1e-9) {
                continue;
            }
            double q[3] = {clip(q1, lim[0], lim[1]), clip(q2, lim[2], lim[3]),
                           clip(q3, lim[4], lim[5])};
            double d = dist2(q, q0, 3);
            if (d < best) {
                best = d;
                memcpy(pick, q, sizeof pick);
                found = 1;
            }
        }
    }
    if (!found) {
        Py_RETURN_NONE;
    }
    return float_tuple(pick, 3);
}

/* kinematics.ik_near._arm_branches: the closed-form arm's four branches (index
 * 2 * shoulder + elbow) for the TCP w in frame 3, joint degrees, unlimited; ok[b] = 0 where
 * a branch does not exist */
static void
arm_branches(const Geo *g, double X, double Y, double Z, const double w[3], double q[4][3],
             int ok[4], double t23[4])
{
    double vx = g->a3 + w[0], vy = g->ca3 * w[1] - g->sa3 * w[2];
    double h = g->d23 + g->sa3 * w[1] + g->ca3 * w[2];
    double rho2 = X * X + Y * Y - h * h;
    ok[0] = ok[1] = ok[2] = ok[3] = 0;
    if (rho2 < 0.0) {
        return;
    }
    double r0 = sqrt(rho2), base = atan2(Y, X), y1 = g->sg * (Z - g->d1), a2 = g->a2;
    double L2 = vx * vx + vy * vy, L = sqrt(L2), phi = atan2(vy, vx);
    for (int ir = 0; ir < 2; ir++) {
        double r = ir ? -r0 : r0;
        double q1 = q_from_theta(base - atan2(-g->sg * h, r), g->offset[0], g->scale[0],
                                 g->centre[0]);
        double x1 = r - g->a1;
        double cg = (x1 * x1 + y1 * y1 - a2 * a2 - L2) / (2.0 * a2 * L);
        if (fabs(cg) > 1.0) {
            continue;
        }
        double s0 = sqrt(1.0 - cg * cg), e = atan2(y1, x1);
        for (int ie = 0; ie < 2; ie++) {
            double sgm = ie ? -s0 : s0;
            int b = 2 * ir + ie;
            q[b][0] = q1;
            double th2 = e - atan2(L * sgm, a2 + L * cg), th3 = atan2(sgm, cg) - phi;
            q[b][1] = q_from_theta(th2, g->offset[1], g->scale[1], g->centre[1]);
            q[b][2] = q_from_theta(th3, g->offset[2], g->scale[2], g->centre[2]);
            t23[b] = th2 + th3;
            ok[b] = 1;
        }
    }
}

/* ArmGeometry.tcp3: the TCP in frame 3 for wrist joints (q4, q5) */
static void
tcp3(const Chain *ch, double c4, double s4, double q5, double w[3], double a3[3])
{
    double f[12] = {1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0};
    step_cs(f, &ch->link[3], c4, s4); /* cos, sin of joint 4's theta */
    step(f, &ch->link[4], ch->link[4].scale * q5 + ch->link[4].offset);
    step_cs(f, &ch->tool, ch->tool_c, ch->tool_s);
    w[0] = f[9];
    w[1] = f[10];
    w[2] = f[11];
    memcpy(a3, f + 6, 3 * sizeof(double)); /* the approach in frame 3 */
}

#define SCAN_MAX 65

/* the state of one scan_starts call */
typedef struct {
    const Chain *ch;
    const Geo *g;
    double X, Y, Z, q4, c4, s4, sin_e, margin;
    int closed;       /* world up along joint 1's axis: the residual in closed form */
    double up, ca1, sa1; /* then: the base rotation's (2, 2), joint 1's cos, sin twist */
    const double *q0, *lo, *hi;
    int nc;
    double cand[8 * SCAN_MAX][NJ], dist[8 * SCAN_MAX];
} Scan;

/* branch b's arm at joint 5 = x (ik_near.pitch_scan_starts' arm); 0 where it has none */
static int
scan_arm(const Scan *sc, int b, double x, double a[3], double *t23, double a3[3])
{
    double w[3], arms[4][3], t[4], ap[3];
    int ok[4];
    tcp3(sc->ch, sc->c4, sc->s4, x, w, ap);
    arm_branches(sc->g, sc->X, sc->Y, sc->Z, w, arms, ok, t);
    if (ok[b]) {
        memcpy(a, arms[b], 3 * sizeof(double));
        *t23 = t[b];
        memcpy(a3, ap, sizeof ap);
    }
    return ok[b];
}

/* whether branch b exists at joint 5 = x (scan_arm's test without its atan2s) */
static int
scan_exists(const Scan *sc, int b, double x)
{
    const Geo *g = sc->g;
    double w[3], a3[3];
    tcp3(sc->ch, sc->c4, sc->s4, x, w, a3);
    double vx = g->a3 + w[0], vy = g->ca3 * w[1] - g->sa3 * w[2];
    double h = g->d23 + g->sa3 * w[1] + g->ca3 * w[2];
    double rho2 = sc->X * sc->X + sc->Y * sc->Y - h * h;
    if (rho2 < 0.0) {
        return 0;
    }
    double r = (b & 2) ? -sqrt(rho2) : sqrt(rho2), y1 = g->sg * (sc->Z - g->d1), a2 = g->a2;
    double L2 = vx * vx + vy * vy, x1 = r - g->a1;
    double cg = (x1 * x1 + y1 * y1 - a2 * a2 - L2) / (2.0 * a2 * sqrt(L2));
    return fabs(cg) <= 1.0;
}

/* the pitch residual (the approach's world z - sin_e) of the arm a (degrees, t23 = theta2 +
 * theta3) with the wrist at (q4, x) whose approach in frame 3 is a3: in closed form where
 * world up lies along joint 1's axis (joints 2, 3 are parallel in ArmGeometry: frame 3 is
 * Rz(t23) Rx(alpha3) in frame 1), else from the FK */
static double
scan_residual(const Scan *sc, const double a[3], double x, double t23, const double a3[3])
{
    if (sc->closed) {
        const Geo *g = sc->g;
        double wx = a3[0], wy = g->ca3 * a3[1] - g->sa3 * a3[2];
        double wz = g->sa3 * a3[1] + g->ca3 * a3[2];
        double v1y = sin(t23) * wx + cos(t23) * wy;
        return sc->up * (sc->sa1 * v1y + sc->ca1 * wz) - sc->sin_e;
    }
    double q[NJ] = {a[0], a[1], a[2], sc->q4, x}, f[12];
    tcp_frame(sc->ch, q, f);
    return f[8] - sc->sin_e;
}

static void
scan_add(Scan *sc, int b, double x)
{
    double a[3], t23, a3[3];
    if (!scan_arm(sc, b, x, a, &t23, a3) || sc->nc >= 8 * SCAN_MAX) {
        return;
    }
    double c[NJ] = {a[0], a[1], a[2], sc->q4, x};
    for (int j = 0; j < NJ; j++) {
        if (!(sc->lo[j] - sc->margin <= c[j] && c[j] <= sc->hi[j] + sc->margin)) {
            return;
        }
    }
    double d = dist2(c, sc->q0, NJ);
    int k = sc->nc++;
    while (k > 0 && sc->dist[k - 1] > d) { /* insertion, stable (Python's sort) */
        memcpy(sc->cand[k], sc->cand[k - 1], sizeof sc->cand[k]);
        sc->dist[k] = sc->dist[k - 1];
        k--;
    }
    memcpy(sc->cand[k], c, sizeof sc->cand[k]);
    sc->dist[k] = d;
}

static int
scan_crossing(Scan *sc, int b, double x0, double v0, double x1, double v1)
{
    if ((v0 > 0.0) != (v1 > 0.0)) {
        scan_add(sc, b, x0 - v0 * (x1 - x0) / (v1 - v0));
        return 1;
    }
    return 0;
}

static void
scan_edge(Scan *sc, int b, double xg, double vg, double xb, int steps)
{
    double good = xg, bad = xb, a[3] = {0.0, 0.0, 0.0};
    for (int i = 0; i < steps; i++) {
        double m = 0.5 * (good + bad);
        if (scan_exists(sc, b, m)) {
            good = m;
        } else {
            bad = m;
        }
    }
    if (good == xg) {
        return;
    }
    double t23 = 0.0, a3[3] = {0.0, 0.0, 0.0};
    scan_arm(sc, b, good, a, &t23, a3);
    double ve = scan_residual(sc, a, good, t23, a3);
    if (!scan_crossing(sc, b, xg, vg, good, ve) && fabs(ve) < fabs(vg)) {
        scan_add(sc, b, good);
    }
}

/* whether scan_residual's closed form holds for this chain (world up along joint 1's axis) */
static void
scan_setup(Scan *sc)
{
    const double *b = sc->ch->base; /* row-major rotation: row 2 is b[6..8] */
    sc->closed = b[6] == 0.0 && b[7] == 0.0 && fabs(b[8]) == 1.0 && sc->ch->link[1].sa == 0.0;
    sc->up = b[8];
    sc->ca1 = sc->ch->link[0].ca;
    sc->sa1 = sc->ch->link[0].sa;
}

/* the scan of one roll (sc->q4, c4, s4 set): its starts into sc->cand, nearest q0 first */
static void
scan_run(Scan *sc, int n5, int steps)
{
    double lo5 = sc->lo[4], hi5 = sc->hi[4], px[4], pv[4];
    int state[4] = {0, 0, 0, 0}; /* per branch: 0 no sample, 1 past the edge, 2 valid */
    for (int i = 0; i < n5; i++) {
        double q5 = lo5 + (hi5 - lo5) * (double)i / (double)(n5 - 1), w[3], a3[3];
        double arms[4][3], t23[4];
        int ok[4];
        tcp3(sc->ch, sc->c4, sc->s4, q5, w, a3);
        arm_branches(sc->g, sc->X, sc->Y, sc->Z, w, arms, ok, t23);
        for (int b = 0; b < 4; b++) {
            double v = ok[b] ? scan_residual(sc, arms[b], q5, t23[b], a3) : 0.0;
            if (state[b] == 2 && ok[b]) {
                scan_crossing(sc, b, px[b], pv[b], q5, v);
            } else if (state[b] == 1 && ok[b]) {
                scan_edge(sc, b, q5, v, px[b], steps);
            } else if (state[b] == 2) {
                scan_edge(sc, b, px[b], pv[b], q5, steps);
            }
            state[b] = ok[b] ? 2 : 1;
            px[b] = q5;
            pv[b] = v;
        }
    }
}

/* scan_starts(chain, geo, target(3, base frame), sin_e, q0(5), q4, n5, lo(5), hi(5),
 * margin, edge_steps) -> kinematics.ik_near.pitch_scan_starts' starts, nearest q0 first */
static PyObject *
py_scan_starts(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    Chain ch;
    Geo g;
    double P[3], q0[NJ], lo[NJ], hi[NJ];
    if (nargs != 11) {
        PyErr_SetString(PyExc_TypeError, "scan_starts(chain, geo, target, sin_e, q0, q4, n5, "
                                         "lo, hi, margin, edge_steps)");
        return NULL;
    }
    if (get_chain(args[0], &ch) < 0 || get_geo(args[1], &g) < 0 ||
        doubles(args[2], P, 3, "target") < 0 || doubles(args[4], q0, NJ, "q0") < 0 ||
        doubles(args[7], lo, NJ, "lo") < 0 || doubles(args[8], hi, NJ, "hi") < 0) {
        return NULL;
    }
    Scan *sc = PyMem_Malloc(sizeof(Scan));
    if (sc == NULL) {
        return PyErr_NoMemory();
    }
    sc->ch = &ch;
    sc->g = &g;
    sc->X = P[0];
    sc->Y = P[1];
    sc->Z = P[2];
    sc->sin_e = PyFloat_AsDouble(args[3]);
    sc->q4 = PyFloat_AsDouble(args[5]);
    sc->c4 = cos(ch.link[3].scale * sc->q4 + ch.link[3].offset);
    sc->s4 = sin(ch.link[3].scale * sc->q4 + ch.link[3].offset);
    long n5 = PyLong_AsLong(args[6]);
    sc->margin = PyFloat_AsDouble(args[9]);
    long steps = PyLong_AsLong(args[10]);
    sc->q0 = q0;
    sc->lo = lo;
    sc->hi = hi;
    sc->nc = 0;
    scan_setup(sc);
    if (PyErr_Occurred() || n5 < 2 || n5 > SCAN_MAX || steps < 0 || steps > 60) {
        PyMem_Free(sc);
        if (!PyErr_Occurred()) {
            PyErr_SetString(PyExc_ValueError, "scan_starts: n5 must be 2..65, edge_steps 0..60");
        }
        return NULL;
    }
    scan_run(sc, (int)n5, (int)steps);
    PyObject *out = tuple_list(&sc->cand[0][0], NJ, NULL, sc->nc);
    PyMem_Free(sc);
    return out;
}

/* scan_solve(chain, geo, P(3, world), target(3, base frame), sin_e, q0(5), rolls, n5, lo(5),
 * hi(5), margin, edge_steps, tries, consts(6), max_iter) -> kinematics.ik_near.pitch_scan's
 * loop: per roll in turn, its scan_starts, Newton (roll held) from the ``tries`` nearest;
 * the first solution (a list), or None */
static PyObject *
py_scan_solve(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    Chain ch;
    Geo g;
    Task t;
    double W[3], P[3], q0[NJ], lo[NJ], hi[NJ], c[6];
    if (nargs != 15) {
        PyErr_SetString(PyExc_TypeError, "scan_solve(chain, geo, P, target, sin_e, q0, rolls, "
                                         "n5, lo, hi, margin, edge_steps, tries, consts, "
                                         "max_iter)");
        return NULL;
    }
    if (get_chain(args[0], &ch) < 0 || get_geo(args[1], &g) < 0 ||
        doubles(args[2], W, 3, "P") < 0 || doubles(args[3], P, 3, "target") < 0 ||
        doubles(args[5], q0, NJ, "q0") < 0 || doubles(args[8], lo, NJ, "lo") < 0 ||
        doubles(args[9], hi, NJ, "hi") < 0 || doubles(args[13], c, 6, "consts") < 0) {
        return NULL;
    }
    PyObject *rolls = PySequence_Fast(args[6], "rolls must be a sequence");
    if (rolls == NULL) {
        return NULL;
    }
    double sin_e = PyFloat_AsDouble(args[4]), margin = PyFloat_AsDouble(args[10]);
    long n5 = PyLong_AsLong(args[7]), steps = PyLong_AsLong(args[11]);
    long tries = PyLong_AsLong(args[12]), max_iter = PyLong_AsLong(args[14]);
    Scan *sc = PyErr_Occurred() ? NULL : PyMem_Malloc(sizeof(Scan));
    if (sc == NULL || n5 < 2 || n5 > SCAN_MAX || steps < 0 || steps > 60) {
        PyMem_Free(sc);
        Py_DECREF(rolls);
        if (!PyErr_Occurred()) {
            PyErr_SetString(PyExc_ValueError, "scan_solve: n5 must be 2..65, edge_steps 0..60");
        }
        return NULL;
    }
    *sc = (Scan){.ch = &ch, .g = &g, .X = P[0], .Y = P[1], .Z = P[2], .sin_e = sin_e,
                 .margin = margin, .q0 = q0, .lo = lo, .hi = hi};
    scan_setup(sc);
    t = (Task){.kind = 'c', .hold = 3, .P = {W[0], W[1], W[2]}, .g = {sin_e}, .lam0 = c[0],
               .max_step = c[1], .pos_tol = c[2], .dir_tol = c[3], .check = c[4], .w = c[5]};
    int found = 0;
    double q[NJ];
    for (Py_ssize_t r = 0; !found && r < PySequence_Fast_GET_SIZE(rolls); r++) {
        double q4 = PyFloat_AsDouble(PySequence_Fast_GET_ITEM(rolls, r));
        if (q4 == -1.0 && PyErr_Occurred()) {
            break;
        }
        sc->q4 = q4;
        sc->c4 = cos(ch.link[3].scale * q4 + ch.link[3].offset);
        sc->s4 = sin(ch.link[3].scale * q4 + ch.link[3].offset);
        sc->nc = 0;
        scan_run(sc, (int)n5, (int)steps);
        for (int k = 0; !found && k < sc->nc && k < tries; k++) {
            memcpy(q, sc->cand[k], sizeof q);
            found = newton_near(&ch, &t, lo, hi, (int)max_iter, q);
        }
    }
    PyMem_Free(sc);
    Py_DECREF(rolls);
    if (PyErr_Occurred()) {
        return NULL;
    }
    if (!found) {
        Py_RETURN_NONE;
    }
    PyObject *tq = float_tuple(q, NJ), *out = tq == NULL ? NULL : PySequence_List(tq);
    Py_XDECREF(tq);
    return out;
}

/* ---------------------------------------------------------------- (c) pitch root search */

/* kinematics.ik_pitch.PitchRoots.roots in C: the same samples, bracket masks, fold / edge /
 * window refinements and Illinois steps in the same order, so both paths find the same roots
 * (tests/kinematics/test_native.py). The solver's data come packed by PitchRoots.pack: a
 * header of PR_HEAD doubles (the grid size n, the wrist coefficients K[5][3][3], the
 * conversions and limits, the thresholds of kinematics/ik_pitch.py), then the joint-5 grid
 * (degrees) and cos, sin of its thetas (n each). */
#define PR_HEAD 81
#define PR_GRID_MAX 257
#define PR_ROOTS_MAX 256

typedef struct {
    int n, edge_steps, edge_fine;
    double K[5][3][3];
    double k4, o4, k5, o5, sg, a1, a2, d1, lo5, hi5;
    double conv[3][5]; /* per arm joint: theta offset, theta per degree, centre, lo, hi */
    double fold_mm, edge_zero, steep_mm, window_d, steep_d, vertex_mm, limit_margin, tangent_mm;
    const double *x5, *c5, *s5;
} PR;

static int
get_pr(PyObject *o, PR *p)
{
    const double *v = PyBytes_Check(o) ? (const double *)PyBytes_AS_STRING(o) : NULL;
    Py_ssize_t len = v == NULL ? 0 : PyBytes_GET_SIZE(o) / (Py_ssize_t)sizeof(double);
    int n = len >= PR_HEAD ? (int)v[0] : 0;
    if (v == NULL || n < 3 || n > PR_GRID_MAX || len != PR_HEAD + 3 * n ||
        PyBytes_GET_SIZE(o) % (Py_ssize_t)sizeof(double) != 0) {
        PyErr_SetString(PyExc_TypeError, "pitch data must be bytes (PitchRoots.pack)");
        return -1;
    }
    p->n = n;
    memcpy(p->K, v + 1, sizeof p->K);
    const double *h = v + 46;
    p->k4 = h[0]; p->o4 = h[1]; p->k5 = h[2]; p->o5 = h[3]; p->sg = h[4];
    p->a1 = h[5]; p->a2 = h[6]; p->d1 = h[7]; p->lo5 = h[8]; p->hi5 = h[9];
    memcpy(p->conv, h + 10, sizeof p->conv);
    h += 25;
    p->fold_mm = h[0]; p->edge_zero = h[1]; p->steep_mm = h[2]; p->window_d = h[3];
    p->steep_d = h[4]; p->vertex_mm = h[5]; p->limit_margin = h[6]; p->tangent_mm = h[7];
    p->edge_steps = (int)h[8];
    p->edge_fine = (int)h[9];
    p->x5 = v + PR_HEAD;
    p->c5 = p->x5 + n;
    p->s5 = p->c5 + n;
    return 0;
}

/* one curve (tau, sigma) of one roll (PitchRoots.curve's closure) */
typedef struct {
    const PR *p;
    double m[5][3];
    double X, Y, Z, k, kk, R0, y1c, tau, sig;
} Curve;

/* f(q5) from cos and sin of theta5; NaN where invalid (Python's None) */
static double
cv_f_cs(const Curve *c, double co, double s)
{
    const double(*m)[3] = c->m;
    double h = m[2][0] + m[2][1] * co + m[2][2] * s;
    double rho2 = c->R0 - h * h;
    double P1 = m[3][0] + m[3][1] * co + m[3][2] * s;
    double P2 = m[4][0] + m[4][1] * co + m[4][2] * s;
    double R2 = P1 * P1 + P2 * P2;
    double d = R2 - c->kk;
    if (rho2 < 0.0 || d < 0.0) {
        return NAN;
    }
    double vx = m[0][0] + m[0][1] * co + m[0][2] * s;
    double vy = m[1][0] + m[1][1] * co + m[1][2] * s;
    double sq = c->sig * sqrt(d);
    double s23 = (c->k * P1 + sq * P2) / R2, c23 = (c->k * P2 - sq * P1) / R2;
    double r = c->tau * sqrt(rho2);
    return hypot(r - c->p->a1 - (c23 * vx - s23 * vy), c->y1c - (s23 * vx + c23 * vy)) -
           c->p->a2;
}

static double
cv_f(const Curve *c, double q5)
{
    double t = c->p->k5 * q5 + c->p->o5;
    return cv_f_cs(c, cos(t), sin(t));
}

/* PitchRoots.curve's joints(q5): (th1, th2, th3), the region clipped */
static void
cv_joints(const Curve *c, double q5, double th[3])
{
    const double(*m)[3] = c->m;
    double t = c->p->k5 * q5 + c->p->o5, co = cos(t), s = sin(t);
    double vx = m[0][0] + m[0][1] * co + m[0][2] * s;
    double vy = m[1][0] + m[1][1] * co + m[1][2] * s;
    double h = m[2][0] + m[2][1] * co + m[2][2] * s;
    double P1 = m[3][0] + m[3][1] * co + m[3][2] * s;
    double P2 = m[4][0] + m[4][1] * co + m[4][2] * s;
    double rho2 = c->R0 - h * h, R2 = P1 * P1 + P2 * P2, d = R2 - c->k * c->k;
    if (rho2 < 0.0 || d < 0.0) {
        rho2 = rho2 > 0.0 ? rho2 : 0.0; /* Python's max(rho2, 0.0) */
        d = d > 0.0 ? d : 0.0;
    }
    double sq = c->sig * sqrt(d);
    double s23 = (c->k * P1 + sq * P2) / R2, c23 = (c->k * P2 - sq * P1) / R2;
    double r = c->tau * sqrt(rho2);
    double dx = r - c->p->a1 - (c23 * vx - s23 * vy), dy = c->y1c - (s23 * vx + c23 * vy);
    double sgh = c->p->sg * h;
    th[0] = atan2(c->Y * r + sgh * c->X, c->X * r - sgh * c->Y);
    th[1] = atan2(dy, dx);
    th[2] = atan2(s23, c23) - th[1];
}

/* kinematics.ik_geometry.limit_excess over the three arm joints */
static double
pr_excess(const PR *p, const double th[3])
{
    double worst = 0.0;
    for (int i = 0; i < 3; i++) {
        const double *cv = p->conv[i];
        double q = (th[i] - cv[0]) / cv[1];
        q = cv[2] + py_mod(q - cv[2] + 180.0, 360.0) - 180.0;
        double e = q < cv[3] ? cv[3] - q : q - cv[4];
        if (e > worst) {
            worst = e;
        }
    }
    return worst;
}

/* the roots found so far, and the brackets' common work */
typedef struct {
    int n, overflow;
    double r[PR_ROOTS_MAX][4];
} Roots;

/* kinematics.ik_roots.bracketed_root (Illinois); NaN for None */
static double
illinois(const Curve *c, double x0, double f0, double x1, double f1)
{
    if (f0 == 0.0 || x0 == x1) {
        return x0;
    }
    if (f1 == 0.0) {
        return x1;
    }
    int side = 0;
    double x = x0;
    for (int it = 0; it < 80; it++) {
        x = x1 - f1 * (x1 - x0) / (f1 - f0);
        double fx = cv_f(c, x);
        if (isnan(fx)) {
            return NAN;
        }
        if (fabs(fx) < 1e-15 || fabs(x1 - x0) < 1e-12) {
            return x;
        }
        if ((fx > 0) == (f1 > 0)) {
            x1 = x;
            f1 = fx;
            if (side == -1) {
                f0 *= 0.5;
            }
            side = -1;
        } else {
            x0 = x;
            f0 = fx;
            if (side == 1) {
                f1 *= 0.5;
            }
            side = 1;
        }
    }
    return x;
}

/* one bracket of PitchRoots.roots' final loop: skipped when the arm is far outside its
 * limits, else refined and kept */
static void
bracket(const Curve *c, Roots *out, double x0, double f0, double x1, double f1)
{
    double th[3];
    double xm = x0 == x1 ? x0 : x0 - f0 * (x1 - x0) / (f1 - f0);
    cv_joints(c, xm, th);
    if (pr_excess(c->p, th) > c->p->limit_margin) {
        return;
    }
    double root = illinois(c, x0, f0, x1, f1);
    if (isnan(root)) {
        return;
    }
    if (out->n >= PR_ROOTS_MAX) {
        out->overflow = 1;
        return;
    }
    double *r = out->r[out->n++];
    cv_joints(c, root, r);
    r[3] = root;
}

/* kinematics.ik_roots.parabola_min */
static double
parabola_min(double x0, double f0, double x1, double f1, double x2, double f2)
{
    double d01 = (f1 - f0) / (x1 - x0), d12 = (f2 - f1) / (x2 - x1);
    double a = (d12 - d01) / (x2 - x0);
    if (a <= 0.0) {
        return -INFINITY;
    }
    double b = d01 - a * (x0 + x1);
    double xv = -b / (2.0 * a);
    return f1 + (xv - x1) * (a * (xv + x1) + b);
}

/* kinematics.ik_roots.golden_min of sign * f on [a, b]: 0 for (None, None) */
static int
golden_min(const Curve *cv, double sign, double a, double b, double *xm, double *fm)
{
    const double r = (sqrt(5.0) - 1.0) / 2.0;
    double c = b - r * (b - a), d = a + r * (b - a);
    double fc = sign * cv_f(cv, c), fd = sign * cv_f(cv, d);
    for (int it = 0; it < 60; it++) {
        if (isnan(fc) || isnan(fd)) {
            return 0;
        }
        if (fc < 0.0 || fd < 0.0) {
            break;
        }
        if (fc < fd) {
            b = d;
            d = c;
            fd = fc;
            c = b - r * (b - a);
            fc = sign * cv_f(cv, c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + r * (b - a);
            fd = sign * cv_f(cv, d);
        }
        if (b - a < 1e-9) {
            break;
        }
    }
    if (isnan(fc) || isnan(fd)) {
        return 0;
    }
    if (fc < fd) {
        *xm = c;
        *fm = fc;
    } else {
        *xm = d;
        *fm = fd;
    }
    return 1;
}

/* ik_pitch._fold: end -1 for None; use_vertex 0 for vertex=None */
static void
fold(const Curve *c, Roots *out, const double x3[3], const double f3[3], int end,
     int use_vertex)
{
    int m = end < 0 ? 1 : end;
    double sign = f3[m] > 0.0 ? 1.0 : -1.0;
    if (use_vertex && parabola_min(x3[0], sign * f3[0], x3[1], sign * f3[1], x3[2],
                                   sign * f3[2]) > c->p->vertex_mm) {
        return;
    }
    int i = end < 0 ? 0 : end == 0 ? 0 : 1, j = end < 0 ? 2 : end == 0 ? 1 : 2;
    double lo = x3[i] < x3[j] ? x3[i] : x3[j], hi = x3[i] > x3[j] ? x3[i] : x3[j];
    double xm, fm;
    if (!golden_min(c, sign, lo, hi, &xm, &fm) || fm >= c->p->tangent_mm) {
        return;
    }
    fm *= sign;
    if (fabs(fm) < c->p->tangent_mm) {
        bracket(c, out, xm, fm, xm, fm);
        return;
    }
    bracket(c, out, x3[i], f3[i], xm, fm);
    bracket(c, out, xm, fm, x3[j], f3[j]);
}

/* ik_pitch._point_brackets over np points (x monotonic) */
static void
point_brackets(const Curve *c, Roots *out, const double *xs, const double *fs, int np)
{
    for (int i = 0; i + 1 < np; i++) {
        if ((fs[i] > 0.0) != (fs[i + 1] > 0.0)) {
            bracket(c, out, xs[i], fs[i], xs[i + 1], fs[i + 1]);
        }
    }
    for (int i = 1; i + 1 < np; i++) {
        double fa = fs[i - 1], fm = fs[i], fb = fs[i + 1];
        int small = fabs(fm) < c->p->fold_mm && fabs(fm) < fabs(fa) && fabs(fm) < fabs(fb);
        if (small && (fa > 0.0) == (fm > 0.0) && (fm > 0.0) == (fb > 0.0)) {
            fold(c, out, xs + i - 1, fs + i - 1, -1, 0);
        }
    }
}

/* ik_pitch._dense_brackets, n = 8 */
static void
dense_brackets(const Curve *c, Roots *out, double x0, double x1, double f0, double f1)
{
    double xs[9], fs[9];
    int np = 0;
    xs[np] = x0;
    fs[np++] = f0;
    for (int i = 1; i < 8; i++) {
        double x = x0 + (x1 - x0) * i / 8;
        double v = cv_f(c, x);
        if (!isnan(v)) {
            xs[np] = x;
            fs[np++] = v;
        }
    }
    xs[np] = x1;
    fs[np++] = f1;
    point_brackets(c, out, xs, fs, np);
}

static const double EDGE_FRACTIONS[] = {0.2, 0.4, 0.55, 0.7, 0.8, 0.88, 0.94, 0.97, 0.99,
                                        0.997, 0.999};
static const double WINDOW_FRACTIONS[] = {0.0, 1e-4, 1e-3, 0.01, 0.05, 0.15, 0.3, 0.5,
                                          0.7, 0.85, 0.95, 0.99, 0.999, 0.9999, 1.0};
#define N_EDGE_FR (int)(sizeof EDGE_FRACTIONS / sizeof EDGE_FRACTIONS[0])
#define N_WINDOW_FR (int)(sizeof WINDOW_FRACTIONS / sizeof WINDOW_FRACTIONS[0])

/* ik_pitch._edge_brackets; has_prev, (px, pf): the sample before xg */
static void
edge_brackets(const Curve *c, Roots *out, double xg, double xb, double fg, int has_prev,
              double px, double pf, int lone)
{
    const PR *p = c->p;
    /* kinematics.ik_roots.edge_point */
    double good = xg, bad = xb, fe = fg;
    for (int k = 0; k < p->edge_steps + p->edge_fine; k++) {
        if (k == p->edge_steps && fabs(fe) > p->fold_mm) {
            break;
        }
        double mid = 0.5 * (good + bad), fm = cv_f(c, mid);
        if (isnan(fm)) {
            bad = mid;
        } else {
            good = mid;
            fe = fm;
        }
    }
    double xe = good;
    if (fabs(fe) < p->edge_zero) {
        bracket(c, out, xe, fe, xe, fe);
    }
    double xs[N_EDGE_FR + 3], fs[N_EDGE_FR + 3];
    int np = 0;
    if (has_prev) {
        xs[np] = px;
        fs[np++] = pf;
    }
    xs[np] = xg;
    fs[np++] = fg;
    for (int i = 0; i < N_EDGE_FR; i++) {
        double x = xg + (xe - xg) * EDGE_FRACTIONS[i], v = cv_f(c, x);
        if (!isnan(v)) {
            xs[np] = x;
            fs[np++] = v;
        }
    }
    xs[np] = xe;
    fs[np++] = fe;
    for (int i = 0; i + 1 < np; i++) {
        if ((fs[i] > 0.0) != (fs[i + 1] > 0.0)) {
            bracket(c, out, xs[i], fs[i], xs[i + 1], fs[i + 1]);
        }
    }
    for (int i = 1; i + 1 < np; i++) {
        double f0 = fs[i - 1], f1 = fs[i], f2 = fs[i + 1];
        int small = fabs(f1) < p->fold_mm && fabs(f1) < fabs(f0) && fabs(f1) < fabs(f2);
        if (small && (f0 > 0.0) == (f1 > 0.0) && (f1 > 0.0) == (f2 > 0.0)) {
            fold(c, out, xs + i - 1, fs + i - 1, -1, 0);
        }
    }
    if (lone && np > 2) {
        double f0 = fs[0], f1 = fs[1];
        if (fabs(f0) < p->fold_mm && fabs(f0) < fabs(f1) && (f0 > 0.0) == (f1 > 0.0)) {
            fold(c, out, xs, fs, 0, 0);
        }
    }
}

/* PitchRoots.roll: m[o][j] = sum_i b_i K[o][i][j], b = (1, cos th4, sin th4) */
static void
pr_roll(const PR *p, double q4, double m[5][3])
{
    double t4 = p->k4 * q4 + p->o4, b1 = cos(t4), b2 = sin(t4);
    for (int o = 0; o < 5; o++) {
        for (int j = 0; j < 3; j++) {
            m[o][j] = 1.0 * p->K[o][0][j] + b1 * p->K[o][1][j] + b2 * p->K[o][2][j];
        }
    }
}

/* PitchRoots.sides: ok[tau index] */
static void
pr_sides(const PR *p, const double m[5][3], double X, double Y, int ok[2])
{
    double dh = hypot(m[2][1], m[2][2]), R0 = X * X + Y * Y;
    const double *cv = p->conv[0];
    for (int ti = 0; ti < 2; ti++) {
        double qs[2];
        int axis = 0;
        for (int e = 0; e < 2; e++) {
            double h = e ? m[2][0] + dh : m[2][0] - dh, rho2 = R0 - h * h;
            if (rho2 < 0.0) {
                axis = 1;
                break;
            }
            double r = sqrt(rho2) * (ti == 0 ? 1.0 : -1.0), sgh = p->sg * h;
            double q = (atan2(Y * r + sgh * X, X * r - sgh * Y) - cv[0]) / cv[1];
            qs[e] = cv[2] + py_mod(q - cv[2] + 180.0, 360.0) - 180.0;
        }
        ok[ti] = axis || fabs(qs[0] - qs[1]) > 90.0 ||
                 ((qs[0] < qs[1] ? qs[0] : qs[1]) <= cv[4] + p->limit_margin &&
                  (qs[0] > qs[1] ? qs[0] : qs[1]) >= cv[3] - p->limit_margin);
    }
}

/* complex arithmetic for quartic_roots (no <complex.h>: MSVC lacks C99 complex) */
typedef struct {
    double re, im;
} Cx;

static Cx
cx_mul(Cx a, Cx b)
{
    return (Cx){a.re * b.re - a.im * b.im, a.re * b.im + a.im * b.re};
}

static Cx
cx_div(Cx a, Cx b)
{
    double s = fabs(b.re) + fabs(b.im), br = b.re / s, bi = b.im / s, n = br * br + bi * bi;
    double ar = a.re / s, ai = a.im / s;
    return (Cx){(ar * br + ai * bi) / n, (ai * br - ar * bi) / n};
}

static Cx
cx_sub(Cx a, Cx b)
{
    return (Cx){a.re - b.re, a.im - b.im};
}

static Cx
cx_add(Cx a, Cx b)
{
    return (Cx){a.re + b.re, a.im + b.im};
}

static int
cx_zero(Cx a)
{
    return a.re == 0.0 && a.im == 0.0;
}

/* the roots of a[0] z^4 + ... + a[4] (leading zeros dropped, trailing ones roots at 0, as
 * numpy.roots): Durand-Kerner, then Newton polish; returns their count */
static int
quartic_roots(const Cx a[5], Cx z[4])
{
    int s = 0, e = 4, n = 0;
    while (s < 4 && cx_zero(a[s])) {
        s++;
    }
    while (e > s && cx_zero(a[e])) {
        e--;
    }
    int deg = e - s;
    for (int i = e; i < 4; i++) {
        z[n++] = (Cx){0.0, 0.0};
    }
    if (deg <= 0) {
        return n;
    }
    Cx c[5], w[4], start = {0.4, 0.9}, pw = {1.0, 0.0};
    for (int i = 0; i <= deg; i++) {
        c[i] = cx_div(a[s + i], a[s]);
    }
    for (int i = 0; i < deg; i++) {
        w[i] = pw;
        pw = cx_mul(pw, start);
    }
    for (int it = 0; it < 500; it++) {
        double moved = 0.0;
        for (int i = 0; i < deg; i++) {
            Cx num = {1.0, 0.0}, den = {1.0, 0.0};
            for (int k = 1; k <= deg; k++) {
                num = cx_add(cx_mul(num, w[i]), c[k]);
            }
            for (int k = 0; k < deg; k++) {
                if (k != i) {
                    den = cx_mul(den, cx_sub(w[i], w[k]));
                }
            }
            Cx dz = cx_zero(den) ? (Cx){1e-12, 0.0} : cx_div(num, den);
            w[i] = cx_sub(w[i], dz);
            double m = hypot(dz.re, dz.im) / (1.0 + hypot(w[i].re, w[i].im));
            moved = m > moved ? m : moved;
        }
        if (moved < 1e-16) {
            break;
        }
    }
    for (int i = 0; i < deg; i++) {
        for (int it = 0; it < 3; it++) {
            Cx v = {1.0, 0.0}, dv = {0.0, 0.0};
            for (int k = 1; k <= deg; k++) {
                dv = cx_add(cx_mul(dv, w[i]), v);
                v = cx_add(cx_mul(v, w[i]), c[k]);
            }
            if (cx_zero(dv)) {
                break;
            }
            w[i] = cx_sub(w[i], cx_div(v, dv));
        }
        z[n++] = w[i];
    }
    return n;
}

static int
cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* PitchRoots.windows: joint-5 intervals of the valid region holding no grid sample */
static int
pr_windows(const PR *p, const double m[5][3], double k, double R0, double win[][2])
{
    double h0 = m[2][0], hc = m[2][1], hs = m[2][2];
    double a0 = m[3][0], a1 = m[3][1], a2 = m[3][2], b0 = m[4][0], b1 = m[4][1], b2 = m[4][2];
    double C0 = a0 * a0 + b0 * b0 + 0.5 * (a1 * a1 + a2 * a2 + b1 * b1 + b2 * b2) - k * k;
    double C1 = 2.0 * (a0 * a1 + b0 * b1), S1 = 2.0 * (a0 * a2 + b0 * b2);
    double C2 = 0.5 * (a1 * a1 - a2 * a2 + b1 * b1 - b2 * b2), S2 = a1 * a2 + b1 * b2;
    Cx coef[5] = {{0.5 * C2, -0.5 * S2}, {0.5 * C1, -0.5 * S1}, {C0, 0.0},
                  {0.5 * C1, 0.5 * S1}, {0.5 * C2, 0.5 * S2}};
    double thetas[8];
    int nt = 0;
    int any = 0;
    for (int i = 0; i < 4; i++) {
        any |= hypot(coef[i].re, coef[i].im) > 1e-300;
    }
    if (any) {
        Cx z[4];
        int nz = quartic_roots(coef, z);
        for (int i = 0; i < nz; i++) {
            if (fabs(hypot(z[i].re, z[i].im) - 1.0) < 1e-6) {
                thetas[nt++] = atan2(z[i].im, z[i].re);
            }
        }
    }
    double A = hypot(hc, hs), phi = atan2(hs, hc);
    for (int side = 0; side < 2; side++) {
        double u = A > 0.0 ? ((side ? -1.0 : 1.0) * sqrt(R0) - h0) / A : 2.0;
        if (-1.0 <= u && u <= 1.0) {
            thetas[nt++] = phi + acos(u);
            thetas[nt++] = phi - acos(u);
        }
    }
    double c5 = 0.5 * (p->lo5 + p->hi5), edges[8];
    for (int i = 0; i < nt; i++) {
        double q = (thetas[i] - p->o5) / p->k5;
        edges[i] = c5 + py_mod(q - c5 + 180.0, 360.0) - 180.0;
    }
    qsort(edges, (size_t)nt, sizeof edges[0], cmp_double);
    int nw = 0;
    for (int i = 0; i + 1 < nt; i++) {
        double e0 = edges[i], e1 = edges[i + 1];
        double lo = e0 > p->lo5 ? e0 : p->lo5, hi = e1 < p->hi5 ? e1 : p->hi5;
        if (lo >= hi) {
            continue;
        }
        double t = p->k5 * (0.5 * (e0 + e1)) + p->o5, co = cos(t), s = sin(t);
        double h = m[2][0] + m[2][1] * co + m[2][2] * s;
        double P1 = m[3][0] + m[3][1] * co + m[3][2] * s;
        double P2 = m[4][0] + m[4][1] * co + m[4][2] * s;
        if (!(k * k <= P1 * P1 + P2 * P2 && h * h <= R0)) {
            continue;
        }
        int holds = 0;
        for (int j = 0; j < p->n && !holds; j++) {
            holds = lo <= p->x5[j] && p->x5[j] <= hi;
        }
        if (!holds) {
            win[nw][0] = lo;
            win[nw][1] = hi;
            nw++;
        }
    }
    return nw;
}

/* PitchRoots.samples: f on the grid for the four curves of roll m (NaN where invalid, and
 * on the curves of a side not in taus), d = R2 - k^2; rho_edge, dneg: whether rho2 and d
 * are negative somewhere; dmin the smallest |d| */
static void
pr_samples(const PR *p, const double m[5][3], double X, double Y, double Z, double k,
           const int taus[2], double f[4][PR_GRID_MAX], double *d, int *rho_edge_, int *dneg_,
           double *dmin_)
{
    int n = p->n, rho_edge = 0, dneg = 0;
    double dmin = INFINITY, R0 = X * X + Y * Y, y1c = p->sg * (Z - p->d1);
    for (int i = 0; i < n; i++) {
        double co = p->c5[i], s = p->s5[i];
        double vx = m[0][0] + m[0][1] * co + m[0][2] * s;
        double vy = m[1][0] + m[1][1] * co + m[1][2] * s;
        double h = m[2][0] + m[2][1] * co + m[2][2] * s;
        double P1 = m[3][0] + m[3][1] * co + m[3][2] * s;
        double P2 = m[4][0] + m[4][1] * co + m[4][2] * s;
        double rho2 = R0 - h * h, R2 = P1 * P1 + P2 * P2, di = R2 - k * k;
        d[i] = di;
        rho_edge |= rho2 < 0.0;
        dneg |= di < 0.0;
        dmin = fabs(di) < dmin ? fabs(di) : dmin;
        int bad = rho2 < 0.0 || di < 0.0;
        double sq0 = sqrt(di > 0.0 ? di : 0.0), r0 = sqrt(rho2 > 0.0 ? rho2 : 0.0);
        for (int ci = 0; ci < 4; ci++) {
            double sq = ci & 1 ? -sq0 : sq0, r = ci & 2 ? -r0 : r0;
            double s23 = (k * P1 + sq * P2) / R2, c23 = (k * P2 - sq * P1) / R2;
            double Vx = c23 * vx - s23 * vy, Vy = s23 * vx + c23 * vy;
            f[ci][i] = bad || !taus[ci >> 1] ? NAN : hypot((r - p->a1) - Vx, y1c - Vy) - p->a2;
        }
    }
    *rho_edge_ = rho_edge;
    *dneg_ = dneg;
    *dmin_ = dmin;
}

/* PitchRoots.roots (without PitchRoots.singular, which the caller adds at k = 0) */
static void
pr_roots(const PR *p, double X, double Y, double Z, double k, double q4, Roots *out)
{
    int n = p->n, taus[2], rho_edge, dneg;
    double m[5][3], f[4][PR_GRID_MAX], d[PR_GRID_MAX], dmin;
    out->n = out->overflow = 0;
    pr_roll(p, q4, m);
    pr_sides(p, m, X, Y, taus);
    double R0 = X * X + Y * Y, y1c = p->sg * (Z - p->d1);
    pr_samples(p, m, X, Y, Z, k, taus, f, d, &rho_edge, &dneg, &dmin);
    if (!taus[0] && !taus[1]) {
        return;
    }
    /* the work per curve, in the order PitchRoots.roots' dict gives it: curves by first
     * appearance, items by kind then sample */
    enum { SC, ZERO, EDGE, FOLD, ENDS, STEEP, NKIND };
    int order[4], nord = 0, has[4] = {0, 0, 0, 0};
    unsigned char mark[4][NKIND][PR_GRID_MAX];
    memset(mark, 0, sizeof mark);
    const double fold_mm = p->fold_mm;
    for (int kind = 0; kind < NKIND; kind++) {
        for (int ci = 0; ci < 4; ci++) {
            const double *fc = f[ci];
            int any = 0;
            for (int i = 0; i < n; i++) {
                int hit = 0;
                double a = fabs(fc[i]);
                switch (kind) {
                case SC:
                    hit = i + 1 < n && !isnan(fc[i]) && !isnan(fc[i + 1]) &&
                          (fc[i] < 0.0) != (fc[i + 1] < 0.0);
                    break;
                case ZERO:
                    hit = a < 1e-12;
                    break;
                case EDGE:
                    hit = i + 1 < n && isnan(fc[i]) != isnan(fc[i + 1]);
                    break;
                case FOLD:
                    if (i + 2 < n) {
                        double mid = fabs(fc[i + 1]);
                        hit = mid < fold_mm && mid < fabs(fc[i]) && mid < fabs(fc[i + 2]) &&
                              (fc[i + 1] < 0.0) == (fc[i] < 0.0) &&
                              (fc[i + 1] < 0.0) == (fc[i + 2] < 0.0);
                    }
                    break;
                case ENDS:
                    if (i == 0) {
                        hit = a < fold_mm && a < fabs(fc[1]) && (fc[0] < 0.0) == (fc[1] < 0.0);
                    } else if (i == n - 2) {
                        double e = fabs(fc[n - 1]);
                        hit = e < fold_mm && e < fabs(fc[n - 2]) &&
                              (fc[n - 1] < 0.0) == (fc[n - 2] < 0.0);
                    }
                    break;
                default: /* STEEP */
                    hit = i + 1 < n && !isnan(fc[i]) && !isnan(fc[i + 1]) &&
                          (d[i] < d[i + 1] ? d[i] : d[i + 1]) < p->steep_d &&
                          (a < fabs(fc[i + 1]) ? a : fabs(fc[i + 1])) < p->steep_mm;
                }
                mark[ci][kind][i] = (unsigned char)hit;
                any |= hit;
            }
            if (any && !has[ci]) {
                has[ci] = 1;
                order[nord++] = ci;
            }
        }
    }
    double win[8][2];
    int nw = 0;
    if (rho_edge || (dneg && dmin < p->window_d)) {
        nw = pr_windows(p, m, k, R0, win);
    }
    if (nw) {
        for (int ci = 0; ci < 4; ci++) {
            if (taus[ci >> 1] && !has[ci]) {
                has[ci] = 1;
                order[nord++] = ci;
            }
        }
    }
    const double *xs = p->x5;
    for (int o = 0; o < nord; o++) {
        int ci = order[o];
        const double *fl = f[ci];
        Curve c = {p, {{0}}, X, Y, Z, k, k * k, R0, y1c, ci & 2 ? -1.0 : 1.0,
                   ci & 1 ? -1.0 : 1.0};
        memcpy(c.m, m, sizeof c.m);
        for (int kind = 0; kind < NKIND; kind++) {
            for (int i = 0; i < n; i++) {
                if (!mark[ci][kind][i]) {
                    continue;
                }
                switch (kind) {
                case SC:
                    bracket(&c, out, xs[i], fl[i], xs[i + 1], fl[i + 1]);
                    break;
                case ZERO:
                    bracket(&c, out, xs[i], fl[i], xs[i], fl[i]);
                    break;
                case EDGE: {
                    int gi = isnan(fl[i]) ? i + 1 : i, bi = isnan(fl[i]) ? i : i + 1;
                    int pi = 2 * gi - bi, inside = 0 <= pi && pi < n;
                    int prev = inside && !isnan(fl[pi]);
                    edge_brackets(&c, out, xs[gi], xs[bi], fl[gi], prev, prev ? xs[pi] : 0.0,
                                  prev ? fl[pi] : 0.0, inside && !prev);
                    break;
                }
                case FOLD:
                    fold(&c, out, xs + i, fl + i, -1, 1);
                    break;
                case ENDS:
                    if (i == 0) {
                        fold(&c, out, xs, fl, 0, 1);
                    } else {
                        fold(&c, out, xs + n - 3, fl + n - 3, 2, 1);
                    }
                    break;
                default:
                    dense_brackets(&c, out, xs[i], xs[i + 1], fl[i], fl[i + 1]);
                }
            }
        }
        for (int w = 0; w < nw; w++) {
            double px[N_WINDOW_FR], pf[N_WINDOW_FR];
            int np = 0;
            for (int u = 0; u < N_WINDOW_FR; u++) {
                double x = win[w][0] + (win[w][1] - win[w][0]) * WINDOW_FRACTIONS[u];
                double v = cv_f(&c, x);
                if (!isnan(v)) {
                    px[np] = x;
                    pf[np++] = v;
                }
            }
            point_brackets(&c, out, px, pf, np);
        }
    }
}

/* the arguments of pitch_candidate / pitch_roots: the packed data, then nv floats */
static int
pr_args(PyObject *const *args, Py_ssize_t nargs, int nv, const char *usage, PR *p, double *v)
{
    if (nargs != nv + 1) {
        PyErr_SetString(PyExc_TypeError, usage);
        return -1;
    }
    return get_pr(args[0], p) < 0 ? -1 : float_args(args, nv, v);
}

/* pitch_candidate(data, X, Y, Z, k, q4, want_near, edge_near_mm, candidate_deg) ->
 * (found, near): PitchRoots.has_candidate; near (want_near true: the list of
 * (|f|, (th1, th2, th3, q4, q5)) of in-limit samples with |f| < FOLD_MM, in the Python
 * order) or None (then the scan stops at the first candidate) */
static PyObject *
py_pitch_candidate(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    PR p;
    double v[8];
    if (pr_args(args, nargs, 8, "pitch_candidate(data, X, Y, Z, k, q4, want_near, "
                                "edge_near_mm, candidate_deg)", &p, v) < 0) {
        return NULL;
    }
    double X = v[0], Y = v[1], Z = v[2], k = v[3], q4 = v[4], edge_near = v[6], cand = v[7];
    int want = v[5] != 0.0, taus[2], rho_edge, dneg, n = p.n, found = 0;
    double m[5][3], f[4][PR_GRID_MAX], d[PR_GRID_MAX], dmin;
    const int all[2] = {1, 1};
    pr_roll(&p, q4, m);
    pr_sides(&p, m, X, Y, taus);
    pr_samples(&p, m, X, Y, Z, k, all, f, d, &rho_edge, &dneg, &dmin);
    PyObject *near = want ? PyList_New(0) : NULL;
    if (want && near == NULL) {
        return NULL;
    }
    const double *xs = p.x5;
    for (int ci = 0; ci < 4 && !(found && !want); ci++) {
        if (!taus[ci >> 1]) {
            continue;
        }
        const double *fl = f[ci];
        Curve c = {&p, {{0}}, X, Y, Z, k, k * k, X * X + Y * Y, p.sg * (Z - p.d1),
                   ci & 2 ? -1.0 : 1.0, ci & 1 ? -1.0 : 1.0};
        memcpy(c.m, m, sizeof c.m);
        for (int i = 0; i < n; i++) {
            double x = fl[i], w = i + 1 < n ? fl[i + 1] : NAN;
            if (isnan(x)) {
                continue;
            }
            int hit = !isnan(w) && (x > 0.0) != (w > 0.0);
            if (!hit && fabs(x) < edge_near) {
                double u = i > 0 ? fl[i - 1] : NAN;
                hit = (isnan(u) && i > 0) || (isnan(w) && i < n - 1);
            }
            if (!hit && fabs(x) < p.fold_mm && 0 < i && i < n - 1) {
                double u = fl[i - 1];
                if (!isnan(u) && !isnan(w) && fabs(u) > fabs(x) && fabs(x) < fabs(w)) {
                    double sg = x > 0.0 ? 1.0 : -1.0;
                    hit = parabola_min(xs[i - 1], sg * u, xs[i], sg * x, xs[i + 1], sg * w) <=
                          p.vertex_mm;
                }
            }
            if (hit || (want && fabs(x) < p.fold_mm)) {
                double th[3];
                cv_joints(&c, xs[i], th);
                double e = pr_excess(&p, th);
                if (hit && e <= cand) {
                    found = 1;
                    if (!want) {
                        break;
                    }
                }
                if (want && e <= 0.0) {
                    double q[5] = {th[0], th[1], th[2], q4, xs[i]};
                    PyObject *t = float_tuple(q, 5);
                    PyObject *item = t == NULL ? NULL : Py_BuildValue("(dN)", fabs(x), t);
                    if (item == NULL || PyList_Append(near, item) < 0) {
                        Py_XDECREF(item);
                        Py_DECREF(near);
                        return NULL;
                    }
                    Py_DECREF(item);
                }
            }
        }
    }
    return Py_BuildValue("(ON)", found ? Py_True : Py_False, want ? near : Py_NewRef(Py_None));
}

/* pitch_roots(data, X, Y, Z, k, q4) -> [(th1, th2, th3, q5), ...] as PitchRoots.roots
 * without its singular points, or None when more than PR_ROOTS_MAX (the caller then runs
 * the Python search) */
static PyObject *
py_pitch_roots(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    PR p;
    double v[5];
    if (pr_args(args, nargs, 5, "pitch_roots(data, X, Y, Z, k, q4)", &p, v) < 0) {
        return NULL;
    }
    Roots *out = PyMem_Malloc(sizeof(Roots));
    if (out == NULL) {
        return PyErr_NoMemory();
    }
    pr_roots(&p, v[0], v[1], v[2], v[3], v[4], out);
    PyObject *res =
        out->overflow ? Py_NewRef(Py_None) : tuple_list(&out->r[0][0], 4, NULL, out->n);
    PyMem_Free(out);
    return res;
}

/* ---------------------------------------------------------------- reach bound */

/* kinematics.ik_reach.ReachBound.may_reach of the world point (x, y, z), its base transform
 * first (ArmGeometry.to_base); data from ReachBound.pack: base rotation (9, row-major), base
 * position (3), h_lo, h_hi, d_lo, d_hi, a1, d1 */
static PyObject *
py_may_reach(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    double v[3];
    if (nargs != 4 || !PyBytes_Check(args[0]) || PyBytes_GET_SIZE(args[0]) != 18 * 8) {
        PyErr_SetString(PyExc_TypeError, "may_reach(data, x, y, z), data from ReachBound.pack");
        return NULL;
    }
    const double *b = (const double *)PyBytes_AS_STRING(args[0]), *r = b, *p = b + 9;
    for (int i = 0; i < 3; i++) {
        v[i] = PyFloat_AsDouble(args[i + 1]);
        if (v[i] == -1.0 && PyErr_Occurred()) {
            return NULL;
        }
    }
    double h_lo = b[12], h_hi = b[13], d_lo = b[14], d_hi = b[15], a1 = b[16], d1 = b[17];
    double x = v[0] - p[0], y = v[1] - p[1], z = v[2] - p[2];
    double X = r[0] * x + r[3] * y + r[6] * z, Y = r[1] * x + r[4] * y + r[7] * z;
    double Z = r[2] * x + r[5] * y + r[8] * z;
    double R2 = X * X + Y * Y, hs0 = h_lo * h_lo, hs1 = h_hi * h_hi;
    double h2_min = h_lo <= 0.0 && 0.0 <= h_hi ? 0.0 : (hs1 < hs0 ? hs1 : hs0);
    double h2_max = hs1 > hs0 ? hs1 : hs0;
    if (h2_min > R2) {
        Py_RETURN_FALSE;
    }
    double rho_hi = sqrt(R2 - h2_min), rho_lo = sqrt(R2 - h2_max > 0.0 ? R2 - h2_max : 0.0);
    double y1 = Z - d1, d_min2 = INFINITY, d_max2 = 0.0;
    for (int k = 0; k < 2; k++) {
        double lo = k ? -rho_hi : rho_lo, hi = k ? -rho_lo : rho_hi;
        double near = a1 > lo ? a1 : lo;
        near = near < hi ? near : hi;
        double far = fabs(lo - a1) > fabs(hi - a1) ? lo : hi;
        double dn = (near - a1) * (near - a1), df = (far - a1) * (far - a1);
        d_min2 = dn < d_min2 ? dn : d_min2;
        d_max2 = df > d_max2 ? df : d_max2;
    }
    double d_min = sqrt(d_min2 + y1 * y1), d_max = sqrt(d_max2 + y1 * y1);
    return PyBool_FromLong(d_max >= d_lo && d_min <= d_hi);
}

static PyMethodDef methods[] = {
    {"fk", (PyCFunction)(void (*)(void))py_fk, METH_FASTCALL,
     "fk(chain, q0, ..., q4) -> (4, 4) TCP pose"},
    {"frame", (PyCFunction)(void (*)(void))py_frame, METH_FASTCALL,
     "frame(chain, q0, ..., q4) -> the 12-tuple TCP frame (x, y, z columns, origin)"},
    {"jacobian", (PyCFunction)(void (*)(void))py_jacobian, METH_FASTCALL,
     "jacobian(chain, q0, ..., q4) -> (6, 5) geometric Jacobian per radian"},
    {"fk_batch", (PyCFunction)(void (*)(void))py_fk_batch, METH_FASTCALL,
     "fk_batch(chain, Q, out): out[k] = TCP pose of the joint degrees Q[k]"},
    {"newton_near", (PyCFunction)(void (*)(void))py_newton_near, METH_FASTCALL,
     "the nearest mode's damped Newton (kinematics.ik_numeric.newton_near)"},
    {"approach_start", (PyCFunction)(void (*)(void))py_approach_start, METH_FASTCALL,
     "the geometric starts of the nearest mode's (b), nearest first (ik_near._approach_start)"},
    {"scan_solve", (PyCFunction)(void (*)(void))py_scan_solve, METH_FASTCALL,
     "the nearest mode's (c) scan over rolls with its Newton (ik_near.pitch_scan)"},
    {"approach_near", (PyCFunction)(void (*)(void))py_approach_near, METH_FASTCALL,
     "the nearest mode's (b) Newton from q_near and the geometric starts, in one call"},
    {"pitch_start", (PyCFunction)(void (*)(void))py_pitch_start, METH_FASTCALL,
     "the geometric start of the nearest mode's (c) (kinematics.ik_near._pitch_start)"},
    {"scan_starts", (PyCFunction)(void (*)(void))py_scan_starts, METH_FASTCALL,
     "the nearest mode's (c) scan starts at one roll (ik_near.pitch_scan_starts)"},
    {"may_reach", (PyCFunction)(void (*)(void))py_may_reach, METH_FASTCALL,
     "the reach bound's test (kinematics.ik_reach.ReachBound.may_reach), world point"},
    {"pitch_candidate", (PyCFunction)(void (*)(void))py_pitch_candidate, METH_FASTCALL,
     "(c): kinematics.ik_pitch.PitchRoots.has_candidate at one roll"},
    {"pitch_roots", (PyCFunction)(void (*)(void))py_pitch_roots, METH_FASTCALL,
     "(c): the roots of kinematics.ik_pitch.PitchRoots.roots at one roll"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "kinematics._native", "Compiled kinematics hot paths.", -1, methods,
};

PyMODINIT_FUNC
PyInit__native(void)
{
    PyObject *numpy = PyImport_ImportModule("numpy");
    if (numpy == NULL) {
        return NULL;
    }
    np_empty = PyObject_GetAttrString(numpy, "empty");
    Py_DECREF(numpy);
    shape44 = Py_BuildValue("(ii)", 4, 4);
    shape65 = Py_BuildValue("(ii)", 6, 5);
    if (np_empty == NULL || shape44 == NULL || shape65 == NULL) {
        return NULL;
    }
    return PyModule_Create(&module);
}
