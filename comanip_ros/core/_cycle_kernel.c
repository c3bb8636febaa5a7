/* The compiled kernel of core/analyzer.py: one cycle's small dense linear algebra in two calls instead of
 * about twenty numpy and eigenpy calls on arrays of 3 to 38 x 38 numbers (their call overhead, not their
 * arithmetic, was most of a cycle's time beside Pinocchio's).
 *
 * Each function mirrors a numpy code path of analyzer.py (its module docstring gives the math), which
 * stays the reference: analyzer.py calls this module when it is built and falls back on its numpy code
 * otherwise, and wherever a function returns FALLBACK (redundant contacts: a pivot of S_cc below the
 * relative tolerance, which the eigenvalue pseudo-inverse of the numpy code handles). The tests compare
 * both paths to round-off on real robots, and both with constrained forward dynamics.
 *
 * Arrays are float64, C order, passed as buffers (numpy arrays) with the sizes given; outputs are written
 * into buffers the caller allocates. Nothing is allocated here.
 */
#include "../_kernel_buffers.h"
#include <math.h>

#ifndef M_PI /* (MSVC without _USE_MATH_DEFINES) math.pi's double */
#define M_PI 3.14159265358979323846
#endif

/* The interface's version: analyzer.py uses a build of this file only if its VERSION is the one it was
 * written for (a stale build left in place by an older install is not). */
#define VERSION 2

#define FALLBACK (-1)
#define SINGULAR (-2)

/* Bounds of the sizes taken (a robot's DoF, its contact rows): the work arrays below are this big. */
#define MAX_NV 512
#define MAX_ROWS 64 /* (S_cc's copy is on the stack: 32 kB) */

/* ------------------------------------------------------------------------------------------ S_cc */

/* Eigen's LDLT (ldlt_inplace<Lower>::unblocked) of the l x l matrix S (row-major; its lower triangle read,
 * overwritten by L below the diagonal and D on it), with the same pivots in the same order: at step k the
 * largest remaining diagonal entry (the first of equal ones), which in this left-looking form is the
 * matrix's own (not yet updated) entry. The contact rows' rank decision of the numpy code (ContactFactor:
 * every pivot above rank_tolerance times the largest) is then taken on the same pivots. perm gets the
 * transpositions. Returns 0, or FALLBACK when a pivot is not above the tolerance (or not finite). */
static int ldlt(double *restrict S, Py_ssize_t l, Py_ssize_t *restrict perm, double rank_tolerance)
{
    double temp[MAX_ROWS];
    for (Py_ssize_t k = 0; k < l; ++k) {
        Py_ssize_t big = k;
        double largest = fabs(S[k * l + k]);
        for (Py_ssize_t i = k + 1; i < l; ++i)
            if (fabs(S[i * l + i]) > largest) {
                largest = fabs(S[i * l + i]);
                big = i;
            }
        perm[k] = big;
        if (big != k) { /* the transposition, on the lower triangle only (as Eigen's) */
            for (Py_ssize_t j = 0; j < k; ++j) {
                double t = S[k * l + j];
                S[k * l + j] = S[big * l + j];
                S[big * l + j] = t;
            }
            for (Py_ssize_t i = big + 1; i < l; ++i) {
                double t = S[i * l + k];
                S[i * l + k] = S[i * l + big];
                S[i * l + big] = t;
            }
            double t = S[k * l + k];
            S[k * l + k] = S[big * l + big];
            S[big * l + big] = t;
            for (Py_ssize_t i = k + 1; i < big; ++i) {
                double u = S[i * l + k];
                S[i * l + k] = S[big * l + i];
                S[big * l + i] = u;
            }
        }
        if (k > 0) {
            double dot = 0.0;
            for (Py_ssize_t j = 0; j < k; ++j) {
                temp[j] = S[j * l + j] * S[k * l + j];
                dot += S[k * l + j] * temp[j];
            }
            S[k * l + k] -= dot;
            for (Py_ssize_t i = k + 1; i < l; ++i) {
                double s = 0.0;
                for (Py_ssize_t j = 0; j < k; ++j)
                    s += S[i * l + j] * temp[j];
                S[i * l + k] -= s;
            }
        }
        double pivot = S[k * l + k];
        if (!(pivot > 0.0) || !isfinite(pivot))
            return FALLBACK;
        for (Py_ssize_t i = k + 1; i < l; ++i)
            S[i * l + k] /= pivot;
    }
    double largest = 0.0, smallest = INFINITY;
    for (Py_ssize_t k = 0; k < l; ++k) {
        largest = S[k * l + k] > largest ? S[k * l + k] : largest;
        smallest = S[k * l + k] < smallest ? S[k * l + k] : smallest;
    }
    return smallest > rank_tolerance * largest ? 0 : FALLBACK;
}

/* x <- S^-1 x with the factor of ldlt() (x: l values, stride apart). */
static void ldlt_solve(const double *restrict S, Py_ssize_t l, const Py_ssize_t *restrict perm, double *x,
                       Py_ssize_t stride)
{
    for (Py_ssize_t k = 0; k < l; ++k)
        if (perm[k] != k) {
            double t = x[k * stride];
            x[k * stride] = x[perm[k] * stride];
            x[perm[k] * stride] = t;
        }
    for (Py_ssize_t i = 0; i < l; ++i) { /* L y = P x */
        double s = x[i * stride];
        for (Py_ssize_t j = 0; j < i; ++j)
            s -= S[i * l + j] * x[j * stride];
        x[i * stride] = s;
    }
    for (Py_ssize_t i = 0; i < l; ++i)
        x[i * stride] /= S[i * l + i];
    for (Py_ssize_t i = l - 1; i >= 0; --i) { /* L^T z = D^-1 y */
        double s = x[i * stride];
        for (Py_ssize_t j = i + 1; j < l; ++j)
            s -= S[j * l + i] * x[j * stride];
        x[i * stride] = s;
    }
    for (Py_ssize_t k = l - 1; k >= 0; --k)
        if (perm[k] != k) {
            double t = x[k * stride];
            x[k * stride] = x[perm[k] * stride];
            x[perm[k] * stride] = t;
        }
}

/* ------------------------------------------------------------------------------------------ A's shape */

/* Whether the largest-magnitude of (a, b, c) (the first of equal ones) is negative (ellipsoid.py's). */
static int largest_negative(double a, double b, double c)
{
    if (fabs(a) >= fabs(b))
        return fabs(a) >= fabs(c) ? a < 0.0 : c < 0.0;
    return fabs(b) >= fabs(c) ? b < 0.0 : c < 0.0;
}

/* The eigen-decomposition of the symmetric 3 x 3 A (row-major) by cyclic Jacobi rotations: w its
 * eigenvalues, V (row-major) its eigenvectors as columns, in no order. */
static void jacobi3(const double *restrict A, double w[3], double V[9])
{
    double a[9];
    memcpy(a, A, sizeof a);
    a[3] = a[1], a[6] = a[2], a[7] = a[5]; /* the upper triangle's, as A was made */
    for (int t = 0; t < 9; ++t)
        V[t] = (t % 4 == 0) ? 1.0 : 0.0;
    static const int pairs[3][2] = {{0, 1}, {0, 2}, {1, 2}};
    for (int sweep = 0; sweep < 64; ++sweep) {
        /* quadratic convergence: the off-diagonal entries are squared each sweep; stop far below round-off */
        double off = fabs(a[1]) + fabs(a[2]) + fabs(a[5]);
        double diagonal = fabs(a[0]) + fabs(a[4]) + fabs(a[8]);
        if (off <= 1e-300 || off <= 1e-24 * diagonal)
            break;
        for (int r = 0; r < 3; ++r) {
            int p = pairs[r][0], q = pairs[r][1];
            double apq = a[p * 3 + q];
            if (apq == 0.0)
                continue;
            double theta = (a[q * 3 + q] - a[p * 3 + p]) / (2.0 * apq);
            /* (for |theta| whose square would overflow, t's limit 1 / (2 theta)) */
            double t = fabs(theta) > 1e150 ? 0.5 / theta
                                           : (theta >= 0.0 ? 1.0 : -1.0) / (fabs(theta) + sqrt(theta * theta + 1.0));
            double c = 1.0 / sqrt(t * t + 1.0), s = t * c;
            for (int k = 0; k < 3; ++k) { /* a <- a J (columns p, q) */
                double akp = a[k * 3 + p], akq = a[k * 3 + q];
                a[k * 3 + p] = c * akp - s * akq;
                a[k * 3 + q] = s * akp + c * akq;
            }
            for (int k = 0; k < 3; ++k) { /* a <- J^T a (rows p, q) */
                double apk = a[p * 3 + k], aqk = a[q * 3 + k];
                a[p * 3 + k] = c * apk - s * aqk;
                a[q * 3 + k] = s * apk + c * aqk;
            }
            a[p * 3 + q] = a[q * 3 + p] = 0.0;
            for (int k = 0; k < 3; ++k) {
                double vkp = V[k * 3 + p], vkq = V[k * 3 + q];
                V[k * 3 + p] = c * vkp - s * vkq;
                V[k * 3 + q] = s * vkp + c * vkq;
            }
        }
    }
    w[0] = a[0], w[1] = a[4], w[2] = a[8];
}

/* shape = (r1, r2, r3, axes row-major (9), volume, horizontal area) of A, as ellipsoid.py's
 * principal_axes and horizontal_area give them (descending radii, zero below zero_rtol of the largest
 * eigenvalue; canonical right-handed axes; the area pi sqrt(det A_xy), zero for a degenerate ellipse). */
static void shape_of(const double *restrict A, double zero_rtol, double *restrict shape)
{
    double w[3], V[9];
    jacobi3(A, w, V);
    int order[3] = {0, 1, 2}; /* descending */
    for (int i = 0; i < 3; ++i)
        for (int j = i + 1; j < 3; ++j)
            if (w[order[j]] > w[order[i]]) {
                int t = order[i];
                order[i] = order[j];
                order[j] = t;
            }
    double w1 = w[order[0]], w2 = w[order[1]], w3 = w[order[2]];
    double floor = zero_rtol * w1 > 0.0 ? zero_rtol * w1 : 0.0;
    double r1 = w1 > floor ? sqrt(w1) : 0.0, r2 = w2 > floor ? sqrt(w2) : 0.0, r3 = w3 > floor ? sqrt(w3) : 0.0;
    double a1 = V[order[0]], b1 = V[3 + order[0]], c1 = V[6 + order[0]];
    double a2 = V[order[1]], b2 = V[3 + order[1]], c2 = V[6 + order[1]];
    double a3 = V[order[2]], b3 = V[3 + order[2]], c3 = V[6 + order[2]];
    if (largest_negative(a1, b1, c1))
        a1 = -a1, b1 = -b1, c1 = -c1;
    if (largest_negative(a2, b2, c2))
        a2 = -a2, b2 = -b2, c2 = -c2;
    if ((b1 * c2 - c1 * b2) * a3 + (c1 * a2 - a1 * c2) * b3 + (a1 * b2 - b1 * a2) * c3 < 0.0)
        a3 = -a3, b3 = -b3, c3 = -c3;
    const double axes[9] = {a1, a2, a3, b1, b2, b3, c1, c2, c3};
    shape[0] = r1, shape[1] = r2, shape[2] = r3;
    memcpy(shape + 3, axes, sizeof axes);
    shape[12] = 4.0 / 3.0 * M_PI * r1 * r2 * r3;
    /* the horizontal projection's area (ellipsoid.py's _xy_eigenvalues_and_area) */
    double a = A[0], b = A[1], c = A[4];
    double mean = 0.5 * (a + c), spread = hypot(0.5 * (a - c), b);
    double major = mean + spread > 0.0 ? mean + spread : 0.0, minor = mean - spread > 0.0 ? mean - spread : 0.0;
    double det = a * c - b * b;
    shape[13] = minor <= zero_rtol * major ? 0.0 : M_PI * sqrt(det > 0.0 ? det : 0.0);
}

/* ------------------------------------------------------------------------------------------ M */

/* The tree of DoF: parent[k] is DoF k's parent DoF (-1 at the root, smaller than k), and run[k] the first DoF
 * of the run of consecutive DoF ending at k (each the child of the one before it: a joint's DoF, a limb's
 * joints). A DoF's supports are then a few contiguous runs, walked run by run: for (j = parent[k]; j >= 0;
 * j = parent[run[j]]) covers run[j] .. j. */
typedef struct {
    const long long *parent;
    Py_ssize_t run[MAX_NV];
    double dinv[MAX_NV]; /* D's inverse, once factorised */
} Tree;

static void tree_runs(Tree *t, const long long *parent, Py_ssize_t nv)
{
    t->parent = parent;
    for (Py_ssize_t k = 0; k < nv; ++k)
        t->run[k] = (k > 0 && parent[k] == k - 1) ? t->run[k - 1] : k;
}

/* The mass matrix's sparse factorisation M = L^T D L (Featherstone, Rigid Body Dynamics Algorithms, 6.5:
 * LTDL), in place in F (nv x nv, row-major): L unit lower triangular with L[k][j] != 0 only where DoF j
 * supports DoF k, which keeps the tree's sparsity, and D on the diagonal. Only those entries of F are
 * written or read, from M's lower triangle (crba's M is symmetric). Returns 0, or FALLBACK when a pivot is
 * not positive and finite (a DoF that moves no mass). */
static int ltdl(const double *restrict M, Tree *restrict t, Py_ssize_t nv, double *restrict F)
{
    const long long *parent = t->parent;
    for (Py_ssize_t k = 0; k < nv; ++k)
        for (Py_ssize_t j = k, s; j >= 0; j = (Py_ssize_t)parent[s]) {
            s = t->run[j];
            memcpy(F + k * nv + s, M + k * nv + s, (size_t)(j - s + 1) * sizeof(double));
        }
    Py_ssize_t first[MAX_NV], last[MAX_NV], at[MAX_NV]; /* k's supports as runs, ascending; u's index of each */
    double u[MAX_NV];
    for (Py_ssize_t k = nv - 1; k >= 0; --k) {
        const double d = F[k * nv + k];
        if (!(d > 0.0) || !isfinite(d))
            return FALLBACK;
        const double dinv = 1.0 / d;
        t->dinv[k] = dinv;
        Py_ssize_t runs = 0, m = 0;
        for (Py_ssize_t j = (Py_ssize_t)parent[k], s; j >= 0; j = (Py_ssize_t)parent[s]) {
            s = t->run[j];
            ++runs;
            m += j - s + 1;
        }
        Py_ssize_t R = runs, p = m;
        for (Py_ssize_t j = (Py_ssize_t)parent[k], s; j >= 0; j = (Py_ssize_t)parent[s]) {
            s = t->run[j];
            --R;
            first[R] = s, last[R] = j;
            p -= j - s + 1;
            at[R] = p;
        }
        double *restrict row = F + k * nv;
        for (R = 0; R < runs; ++R)
            memcpy(u + at[R], row + first[R], (size_t)(last[R] - first[R] + 1) * sizeof(double));
        /* the supports' block less row k's rank one: F[i][j] -= (u_i / d) u_j for j supporting i (in a
         * tree, each of k's supports supports the ones after it) */
        for (R = 0; R < runs; ++R)
            for (Py_ssize_t i = first[R]; i <= last[R]; ++i) {
                const double a = u[at[R] + i - first[R]] * dinv;
                double *restrict fi = F + i * nv;
                for (Py_ssize_t Q = 0; Q <= R; ++Q) {
                    const double *restrict uq = u + at[Q] - first[Q];
                    const Py_ssize_t end = Q < R ? last[Q] : i;
                    for (Py_ssize_t c = first[Q]; c <= end; ++c)
                        fi[c] -= a * uq[c];
                }
                row[i] = a;
            }
    }
    return 0;
}

/* x <- D^-1 L^-T x: half of a solve with M (the leaves' entries pushed to their supports). Where x is zero
 * but on a chain from the root (a contact row: the base and one limb), so is the result. */
static void ltdl_half(const double *restrict F, const Tree *restrict t, Py_ssize_t nv, double *restrict x)
{
    const long long *parent = t->parent;
    for (Py_ssize_t i = nv - 1; i >= 0; --i) {
        const double xi = x[i];
        if (xi == 0.0)
            continue;
        const double *restrict fi = F + i * nv;
        for (Py_ssize_t j = (Py_ssize_t)parent[i], s; j >= 0; j = (Py_ssize_t)parent[s]) {
            s = t->run[j];
            for (Py_ssize_t c = s; c <= j; ++c)
                x[c] -= fi[c] * xi;
        }
    }
    for (Py_ssize_t i = 0; i < nv; ++i)
        x[i] *= t->dinv[i];
}

/* x <- L^-1 x: the other half (M^-1 = L^-1 D^-1 L^-T). */
static void ltdl_rest(const double *restrict F, const Tree *restrict t, Py_ssize_t nv, double *restrict x)
{
    const long long *parent = t->parent;
    for (Py_ssize_t i = 0; i < nv; ++i) {
        const double *restrict fi = F + i * nv;
        double s = x[i];
        for (Py_ssize_t j = (Py_ssize_t)parent[i], r; j >= 0; j = (Py_ssize_t)parent[r]) {
            r = t->run[j];
            for (Py_ssize_t c = r; c <= j; ++c)
                s -= fi[c] * x[c];
        }
        x[i] = s;
    }
}

/* The same for four vectors at once, interleaved (x[4 i + r]: vector r's entry i): four independent sums
 * share each of L's entries. */
static void ltdl_rest4(const double *restrict F, const Tree *restrict t, Py_ssize_t nv, double *restrict x)
{
    const long long *parent = t->parent;
    for (Py_ssize_t i = 0; i < nv; ++i) {
        const double *restrict fi = F + i * nv;
        double s0 = x[4 * i], s1 = x[4 * i + 1], s2 = x[4 * i + 2], s3 = x[4 * i + 3];
        for (Py_ssize_t j = (Py_ssize_t)parent[i], r; j >= 0; j = (Py_ssize_t)parent[r]) {
            r = t->run[j];
            for (Py_ssize_t c = r; c <= j; ++c) {
                const double f = fi[c];
                s0 -= f * x[4 * c], s1 -= f * x[4 * c + 1], s2 -= f * x[4 * c + 2], s3 -= f * x[4 * c + 3];
            }
        }
        x[4 * i] = s0, x[4 * i + 1] = s1, x[4 * i + 2] = s2, x[4 * i + 3] = s3;
    }
}

/* ------------------------------------------------------------------------------------------ the cycle */

PyDoc_STRVAR(project_doc,
"project(l, nv, centroidal, G, M, parent, v, Sjc, winv, rank_tolerance, zero_rtol, F, GM, SGc, X, vJPM, A, shape)"
" -> int\n\n"
"The configuration-dependent part of a cycle with l > 0 contact rows (analyzer.py's numpy code), from\n"
"G = [-; J or 0; Jc] ((4 + l) x nv), the mass matrix M (nv x nv, its lower triangle read) and each DoF's\n"
"parent DoF in the tree (int64, -1 at the root, smaller than the DoF's own index): M = L^T D L into F\n"
"(nv x nv); SGc = [(Jc v)^T; S_jc or Sjc = E / m (centroidal); S_cc] ((4 + l) x l), S_jc = J M^-1 Jc^T and\n"
"S_cc = Jc M^-1 Jc^T as Y^T D^-1 Y with Y = L^-T Jc^T (a contact row's Y is zero but on its limb);\n"
"S_cc factorised as Eigen's LDLT; X = S_cc^-1 SGc[:4]^T (l x 4); vJPM = [(P v)^T; J P M^-1] (4 x nv);\n"
"A = (J P M^-1) diag(winv) (J P M^-1)^T; shape = (radii, axes, volume, horizontal area) of A. GM\n"
"((4 + l) x nv) is work space. Returns l; or FALLBACK with GM = [v; J M^-1 or 0; Jc M^-1] and SGc written\n"
"(redundant contacts: the numpy code goes on from them); or SINGULAR with nothing else (M not positive\n"
"definite: a DoF moving no mass).");

static PyObject *project(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    Buffers b = {.count = 0};
    PyObject *result = NULL;
    if (check_count(nargs, 18, "project") < 0)
        return NULL;
    Py_ssize_t l, nv, centroidal;
    double rank_tolerance, zero_rtol;
    if (size_arg(args[0], 1, MAX_ROWS, "l", &l) < 0 || size_arg(args[1], 1, MAX_NV, "nv", &nv) < 0 ||
        size_arg(args[2], 0, 1, "centroidal", &centroidal) < 0 || double_arg(args[9], &rank_tolerance) < 0 ||
        double_arg(args[10], &zero_rtol) < 0)
        return NULL;
    const Py_ssize_t n = 4 + l;
    double *G = doubles(&b, args[3], n * nv, 0, "G");
    double *M = G ? doubles(&b, args[4], nv * nv, 0, "M") : NULL;
    const long long *parent = M ? int64s(&b, args[5], nv, "parent") : NULL;
    double *v = parent ? doubles(&b, args[6], nv, 0, "v") : NULL;
    double *Sjc = v ? doubles(&b, args[7], centroidal ? 3 * l : 0, 0, "Sjc") : NULL;
    double *winv = Sjc ? doubles(&b, args[8], nv, 0, "winv") : NULL;
    double *F = winv ? doubles(&b, args[11], nv * nv, 1, "F") : NULL;
    double *GM = F ? doubles(&b, args[12], n * nv, 1, "GM") : NULL;
    double *SGc = GM ? doubles(&b, args[13], n * l, 1, "SGc") : NULL;
    double *X = SGc ? doubles(&b, args[14], l * 4, 1, "X") : NULL;
    double *vJPM = X ? doubles(&b, args[15], 4 * nv, 1, "vJPM") : NULL;
    double *A = vJPM ? doubles(&b, args[16], 9, 1, "A") : NULL;
    double *shape = A ? doubles(&b, args[17], 14, 1, "shape") : NULL;
    if (!shape)
        goto done;
    for (Py_ssize_t k = 0; k < nv; ++k)
        if (parent[k] < -1 || parent[k] >= k) {
            PyErr_Format(PyExc_ValueError, "parent[%zd] = %lld: must be in -1 .. %zd", k, parent[k], k - 1);
            goto done;
        }
    Tree tree;
    tree_runs(&tree, parent, nv);
    if (ltdl(M, &tree, nv, F) == FALLBACK) {
        result = PyLong_FromLong(SINGULAR);
        goto done;
    }
    const double *Jc = G + 4 * nv;
    /* GM's rows 1..: W = D^-1 L^-T G^T, row by row (J's rows zero in the centroidal form) */
    for (Py_ssize_t r = 1; r < n; ++r) {
        double *restrict w = GM + r * nv;
        if (centroidal && r < 4) {
            memset(w, 0, (size_t)nv * sizeof(double));
            continue;
        }
        memcpy(w, G + r * nv, (size_t)nv * sizeof(double));
        ltdl_half(F, &tree, nv, w);
    }
    /* SGc: its row 0 Jc v; its others G M^-1 Jc^T = W D Wc^T over each contact row's limb (Wc's nonzero
     * entries); S_cc's upper triangle mirrored from its lower one, which the LDLT reads */
    for (Py_ssize_t c = 0; c < l; ++c) {
        const double *restrict jc = Jc + c * nv, *restrict wc = GM + (4 + c) * nv;
        Py_ssize_t columns[MAX_NV], count = 0;
        double y[MAX_NV]; /* Y's column c on its limb: D Wc */
        double s = 0.0;
        for (Py_ssize_t k = 0; k < nv; ++k) {
            if (jc[k] != 0.0)
                s += jc[k] * v[k];
            if (wc[k] != 0.0) {
                y[count] = F[k * nv + k] * wc[k]; /* D W */
                columns[count++] = k;
            }
        }
        SGc[c] = s;
        for (Py_ssize_t r = 1; r < n; ++r) {
            if (centroidal && r < 4) {
                SGc[r * l + c] = Sjc[(r - 1) * l + c];
                continue;
            }
            if (r >= 4 && c > r - 4) /* mirrored below */
                continue;
            const double *restrict w = GM + r * nv;
            double t = 0.0;
            for (Py_ssize_t u = 0; u < count; ++u)
                t += w[columns[u]] * y[u];
            SGc[r * l + c] = t;
        }
    }
    for (Py_ssize_t i = 0; i < l; ++i)
        for (Py_ssize_t j = i + 1; j < l; ++j)
            SGc[(4 + i) * l + j] = SGc[(4 + j) * l + i];
    double S[MAX_ROWS * MAX_ROWS];
    Py_ssize_t perm[MAX_ROWS];
    memcpy(S, SGc + 4 * l, (size_t)(l * l) * sizeof(double));
    if (ldlt(S, l, perm, rank_tolerance) == FALLBACK) {
        /* the numpy code's products: GM = [v; J M^-1 or 0; Jc M^-1] */
        memcpy(GM, v, (size_t)nv * sizeof(double));
        for (Py_ssize_t r = 1; r < n; ++r)
            ltdl_rest(F, &tree, nv, GM + r * nv);
        result = PyLong_FromLong(FALLBACK);
        goto done;
    }
    /* X = S_cc^-1 SGc[:4]^T */
    for (Py_ssize_t c = 0; c < l; ++c)
        for (Py_ssize_t r = 0; r < 4; ++r)
            X[c * 4 + r] = SGc[r * l + c];
    for (Py_ssize_t r = 0; r < 4; ++r)
        ldlt_solve(S, l, perm, X + r, 4);
    /* vJPM = [v; J M^-1 or 0] - X^T Jc M^-1 = [v; 0] + L^-1 ([0; W_J] - X^T Wc), the four rows solved together
     * (T interleaved: T[4 j + r]) */
    double T[4 * MAX_NV];
    for (Py_ssize_t j = 0; j < nv; ++j) {
        T[4 * j] = 0.0;
        for (Py_ssize_t r = 1; r < 4; ++r)
            T[4 * j + r] = centroidal ? 0.0 : GM[r * nv + j];
    }
    for (Py_ssize_t c = 0; c < l; ++c) {
        const double *restrict wc = GM + (4 + c) * nv, *restrict x = X + c * 4;
        for (Py_ssize_t j = 0; j < nv; ++j) {
            const double w = wc[j];
            if (w == 0.0) /* (W's contact rows are zero off their limbs) */
                continue;
            T[4 * j] -= x[0] * w, T[4 * j + 1] -= x[1] * w, T[4 * j + 2] -= x[2] * w, T[4 * j + 3] -= x[3] * w;
        }
    }
    ltdl_rest4(F, &tree, nv, T);
    for (Py_ssize_t j = 0; j < nv; ++j) {
        vJPM[j] = v[j] + T[4 * j];
        vJPM[nv + j] = T[4 * j + 1], vJPM[2 * nv + j] = T[4 * j + 2], vJPM[3 * nv + j] = T[4 * j + 3];
    }
    /* A = (JPM diag(winv)) JPM^T, symmetric */
    const double *JPM = vJPM + nv;
    for (int i = 0; i < 3; ++i)
        for (int j = i; j < 3; ++j) {
            double s = 0.0;
            for (Py_ssize_t k = 0; k < nv; ++k)
                s += JPM[i * nv + k] * winv[k] * JPM[j * nv + k];
            A[i * 3 + j] = A[j * 3 + i] = s;
        }
    shape_of(A, zero_rtol, shape);
    result = PyLong_FromSsize_t(l);
done:
    release(&b);
    return result;
}

PyDoc_STRVAR(center_doc,
"center(l, nv, JPM, nle, X, gamma, base, out) -> None\n\n"
"out = base - (JPM nle + K gamma), K = X[:, 1:]^T: the ellipsoid's centre cddot_vg (analyzer.py).");

static PyObject *center(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    Buffers b = {.count = 0};
    PyObject *result = NULL;
    if (check_count(nargs, 8, "center") < 0)
        return NULL;
    Py_ssize_t l, nv;
    if (size_arg(args[0], 1, MAX_ROWS, "l", &l) < 0 || size_arg(args[1], 1, MAX_NV, "nv", &nv) < 0)
        return NULL;
    double *JPM = doubles(&b, args[2], 3 * nv, 0, "JPM");
    double *nle = JPM ? doubles(&b, args[3], nv, 0, "nle") : NULL;
    double *X = nle ? doubles(&b, args[4], l * 4, 0, "X") : NULL;
    double *gamma = X ? doubles(&b, args[5], l, 0, "gamma") : NULL;
    double *base = gamma ? doubles(&b, args[6], 3, 0, "base") : NULL;
    double *out = base ? doubles(&b, args[7], 3, 1, "out") : NULL;
    if (!out)
        goto done;
    for (int i = 0; i < 3; ++i) {
        double s = 0.0, t = 0.0;
        for (Py_ssize_t k = 0; k < nv; ++k)
            s += JPM[i * nv + k] * nle[k];
        for (Py_ssize_t c = 0; c < l; ++c)
            t += X[c * 4 + 1 + i] * gamma[c];
        out[i] = base[i] - (s + t);
    }
    result = Py_NewRef(Py_None);
done:
    release(&b);
    return result;
}

/* ------------------------------------------------------------------------------------------ module */

static PyMethodDef methods[] = {
    {"project", (PyCFunction)(void (*)(void))project, METH_FASTCALL, project_doc},
    {"center", (PyCFunction)(void (*)(void))center, METH_FASTCALL, center_doc},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_cycle_kernel",
    "The compiled kernel of comanip_ros.core.analyzer (optional: the numpy code is the reference).", -1, methods,
    NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__cycle_kernel(void)
{
    PyObject *m = PyModule_Create(&module);
    if (!m)
        return NULL;
    if (PyModule_AddIntConstant(m, "VERSION", VERSION) < 0 || PyModule_AddIntConstant(m, "FALLBACK", FALLBACK) < 0 ||
        PyModule_AddIntConstant(m, "SINGULAR", SINGULAR) < 0 ||
        PyModule_AddIntConstant(m, "MAX_NV", MAX_NV) < 0 || PyModule_AddIntConstant(m, "MAX_ROWS", MAX_ROWS) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
