/* The compiled kernel of feasible/zonotope.py: the same closed forms, for the common case, in one call per
 * group of attributes instead of tens of numpy calls on arrays of a few hundred numbers.
 *
 * Every function here mirrors a numpy code path of zonotope.py line for line (the docstrings there give
 * the math); zonotope.py calls it when the module is built and falls back on its numpy code otherwise,
 * and wherever a function returns FALLBACK (the degenerate cases: generators in a pair's plane, parallel
 * projected generators, a level cut through a vertex or along an edge, nearly parallel traces). The
 * tests compare both paths to round-off on real robots.
 *
 * Arrays are float64, C order, passed as buffers (numpy arrays); arrays of 3-vectors are stored a
 * component per row (3 x n), as in zonotope.py. Outputs are written into buffers the caller allocates
 * with the sizes given per function. No allocation here beyond a few index arrays of at most the
 * number of generators or pairs.
 */
#include "../_kernel_buffers.h"
#include <math.h>
#include <stdlib.h>

/* The interface's version: zonotope.py uses a build of this file only if its VERSION is the one it
 * was written for (a stale build left in place by an older install is not). */
#define VERSION 1

#define FALLBACK (-1)
#define EMPTY (-2)
#define OVERFLOW (-3) /* a squared generator length is not finite */

/* Bounds of the sizes taken: generators (at most MAX_GENERATORS, whose pairs fit an int) and the
 * pairs and vertices that follow from them. Larger or negative sizes are refused. */
#define MAX_GENERATORS 4096
#define MAX_PAIRS ((Py_ssize_t)MAX_GENERATORS * (MAX_GENERATORS - 1) / 2)


static double sign_of(double x) { return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : 0.0); }

/* ------------------------------------------------------------------------------------------ clean */

static const char clean_doc[] =
    "clean(rawT, k, tolerance2, q, GT, norms, UT, flip, XT, sine) -> m\n\n"
    "TorqueZonotope._clean: the k raw generators (rawT, 3 x k) without the negligible ones (squared\n"
    "length at most tolerance2 times the largest), turned so that q . g >= 0, parallel ones (squared sine\n"
    "at most tolerance2) merged into the first of their group with the summed length. Writes GT (3 x m),\n"
    "norms (m), UT (3 x m), flip (m), XT (3 x P) and sine (P), contiguous from the start of each buffer\n"
    "(sized for m = k), P = m (m - 1) / 2, m the number of cleaned generators (returned; OVERFLOW when a\n"
    "squared length is not finite).";

static PyObject *clean(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    Buffers b = {.count = 0};
    PyObject *result = NULL;
    int *kept = NULL, *rep = NULL, *pair_kept = NULL;
    if (check_count(nargs, 10, "clean") < 0)
        return NULL;
    Py_ssize_t k;
    double tol2;
    if (size_arg(args[1], 0, MAX_GENERATORS, "k", &k) < 0 || double_arg(args[2], &tol2) < 0)
        return NULL;
    Py_ssize_t Pk = k * (k - 1) / 2;
    double *raw = doubles(&b, args[0], 3 * k, 0, "rawT");
    double *q = raw ? doubles(&b, args[3], 3, 0, "q") : NULL;
    double *GT = q ? doubles(&b, args[4], 3 * k, 1, "GT") : NULL;
    double *norms = GT ? doubles(&b, args[5], k, 1, "norms") : NULL;
    double *UT = norms ? doubles(&b, args[6], 3 * k, 1, "UT") : NULL;
    double *flip = UT ? doubles(&b, args[7], k, 1, "flip") : NULL;
    double *XT = flip ? doubles(&b, args[8], 3 * Pk, 1, "XT") : NULL;
    double *sine = XT ? doubles(&b, args[9], Pk, 1, "sine") : NULL;
    if (!sine)
        goto done;
    kept = malloc(sizeof(int) * (size_t)(k + 1));
    rep = malloc(sizeof(int) * (size_t)(k + 1));
    pair_kept = malloc(sizeof(int) * (size_t)(Pk + 1));
    if (!kept || !rep || !pair_kept) {
        PyErr_NoMemory();
        goto done;
    }
    const double *x = raw, *y = raw + k, *z = raw + 2 * k;
    /* Squared lengths; the negligible ones out. */
    double largest = 0.0;
    for (Py_ssize_t l = 0; l < k; ++l) {
        double n2 = x[l] * x[l] + y[l] * y[l] + z[l] * z[l];
        norms[l] = n2;
        if (n2 > largest)
            largest = n2;
    }
    if (!(largest < INFINITY)) {  /* (and NaN: the callers refuse non-finite generators) */
        result = PyLong_FromLong(OVERFLOW);
        goto done;
    }
    Py_ssize_t m = 0;
    for (Py_ssize_t l = 0; l < k; ++l)
        if (norms[l] > tol2 * largest)
            kept[m++] = (int)l;
    /* Lengths, turns and directions of the kept ones, as columns. */
    double *ux = UT, *uy = UT + k, *uz = UT + 2 * k;
    for (Py_ssize_t t = 0; t < m; ++t) {
        Py_ssize_t l = kept[t];
        double n = sqrt(norms[l]);
        double f = copysign(1.0, q[0] * x[l] + q[1] * y[l] + q[2] * z[l]);
        double s = f / n;
        norms[t] = n;  /* t <= l: not read again */
        flip[t] = f;
        ux[t] = x[l] * s;
        uy[t] = y[l] * s;
        uz[t] = z[l] * s;
    }
    /* Pair crosses u_i x u_j and their squared sines. */
    double *cx = XT, *cy = XT + Pk, *cz = XT + 2 * Pk;
    Py_ssize_t P = m * (m - 1) / 2, p = 0;
    int parallel = 0;
    for (Py_ssize_t i = 0; i < m; ++i)
        for (Py_ssize_t j = i + 1; j < m; ++j, ++p) {
            double a = uy[i] * uz[j] - uz[i] * uy[j];
            double c = uz[i] * ux[j] - ux[i] * uz[j];
            double d = ux[i] * uy[j] - uy[i] * ux[j];
            cx[p] = a;
            cy[p] = c;
            cz[p] = d;
            sine[p] = a * a + c * c + d * d;
            if (sine[p] <= tol2)
                parallel = 1;
        }
    if (parallel) {
        /* Each generator joins the last one before it that it is parallel to, then that one's group,
         * down to the group's first member (as _group_representatives). */
        for (Py_ssize_t l = 0; l < m; ++l)
            rep[l] = (int)l;
        p = 0;
        for (Py_ssize_t i = 0; i < m; ++i)
            for (Py_ssize_t j = i + 1; j < m; ++j, ++p)
                if (sine[p] <= tol2)
                    rep[j] = (int)i;
        for (Py_ssize_t l = 0; l < m; ++l)
            while (rep[rep[l]] != rep[l])
                rep[l] = rep[rep[l]];
        /* Summed lengths, in the order of the generators (as np.bincount). */
        double *summed = GT;  /* scratch, written for real below */
        for (Py_ssize_t l = 0; l < m; ++l)
            summed[l] = 0.0;
        for (Py_ssize_t l = 0; l < m; ++l)
            summed[rep[l]] += norms[l];
        Py_ssize_t mk = 0;
        for (Py_ssize_t l = 0; l < m; ++l)
            if (rep[l] == (int)l)
                kept[mk++] = (int)l;
        Py_ssize_t Pkept = 0;
        p = 0;
        for (Py_ssize_t i = 0; i < m; ++i)
            for (Py_ssize_t j = i + 1; j < m; ++j, ++p)
                if (rep[i] == (int)i && rep[j] == (int)j)
                    pair_kept[Pkept++] = (int)p;
        for (Py_ssize_t t = 0; t < mk; ++t) {  /* kept[t] >= t: compacting in place is safe */
            Py_ssize_t l = kept[t];
            norms[t] = summed[l];
            flip[t] = flip[l];
            ux[t] = ux[l];
            uy[t] = uy[l];
            uz[t] = uz[l];
        }
        for (Py_ssize_t t = 0; t < Pkept; ++t) {
            Py_ssize_t s = pair_kept[t];
            cx[t] = cx[s];
            cy[t] = cy[s];
            cz[t] = cz[s];
            sine[t] = sine[s];
        }
        m = mk;
        P = Pkept;
    }
    for (Py_ssize_t t = 0; t < P; ++t)
        sine[t] = sqrt(sine[t]);
    /* The rows moved down to strides m and P: contiguous 3 x m and 3 x P arrays (m <= k, P <= Pk, so
     * no row overwrites one not yet moved). */
    memmove(UT + m, uy, sizeof(double) * (size_t)m);
    memmove(UT + 2 * m, uz, sizeof(double) * (size_t)m);
    memmove(XT + P, cy, sizeof(double) * (size_t)P);
    memmove(XT + 2 * P, cz, sizeof(double) * (size_t)P);
    for (Py_ssize_t t = 0; t < m; ++t) {
        GT[t] = UT[t] * norms[t];
        GT[m + t] = UT[m + t] * norms[t];
        GT[2 * m + t] = UT[2 * m + t] * norms[t];
    }
    result = PyLong_FromSsize_t(m);
done:
    free(kept);
    free(rep);
    free(pair_kept);
    release(&b);
    return result;
}

/* ------------------------------------------------------------------------------------------ facets */

typedef struct {
    double u0, u1, u2;  /* direction */
    double norm;
    double g0, g1, g2;  /* the generator */
} Generator;

/* Over the pairs [lo, hi) whose plane does not hold g: D = u . N_p, width_p += |g| |D|, the sign
 * s = sign(D) into row, B_p += s g. Returns whether some |D| is at most tol. */
static int signs_range(const Generator *g, Py_ssize_t lo, Py_ssize_t hi, double tol, const double *restrict NT,
                       Py_ssize_t P, double *restrict width, double *restrict row, double *restrict BT)
{
    const double *restrict nx = NT, *restrict ny = NT + P, *restrict nz = NT + 2 * P;
    double *restrict b0 = BT, *restrict b1 = BT + P, *restrict b2 = BT + 2 * P;
    const double u0 = g->u0, u1 = g->u1, u2 = g->u2, norm = g->norm, g0 = g->g0, g1 = g->g1, g2 = g->g2;
    double lost = 0.0;  /* a double flag: an integer one keeps gcc from vectorising the loop */
    for (Py_ssize_t p = lo; p < hi; ++p) {
        double d = u0 * nx[p] + u1 * ny[p] + u2 * nz[p];
        double a = fabs(d);
        width[p] += norm * a;
        double s = copysign(1.0, d);
        lost = a <= tol ? 1.0 : lost;
        row[p] = s;
        b0[p] += g0 * s;
        b1[p] += g1 * s;
        b2[p] += g2 * s;
    }
    return lost != 0.0;
}

/* The pair p whose plane holds g: sign 0, and its |D| (round-off) in the width. */
static void own_pair(const Generator *g, Py_ssize_t p, const double *NT, Py_ssize_t P, double *width, double *row)
{
    width[p] += g->norm * fabs(g->u0 * NT[p] + g->u1 * NT[P + p] + g->u2 * NT[2 * P + p]);
    row[p] = 0.0;
}

static const char facets_doc[] =
    "facets(GT, norms, UT, XT, sine, m, center, tolerance, w, q, margin,\n"
    "       NT, width, ST, BT, H, up, half, V) -> (status, volume)\n\n"
    "TorqueZonotope._facets, _halfspaces, _fan, _half and vertices in general position, m >= 3: for every\n"
    "pair p (i < j) the unit normal N_p (NT, 3 x P), width_p = sum_l |N_p . g_l|, the signs\n"
    "ST[l, p] = sign(u_l . N_p) (0 for g_i, g_j; m x P), BT = GT @ ST (3 x P), H = [normals; offsets]\n"
    "(4 x 2P), up = sign(w . N_p) (P), half (3 x (P + 1)): half[:, p] = up_p (B_p + g_j - g_i) and\n"
    "half[:, P] = sum_l g_l, and the vertices V (3 x 2 (P + 1)): c + half, then c - half. Inputs as\n"
    "written by clean (contiguous 3 x m and 3 x P arrays). status 0: all written; 1: the fan frame is\n"
    "too close to a normal or a generator (half and the vertices are not written); FALLBACK: some\n"
    "generator lies in some pair's plane (nothing usable is written).";

static PyObject *facets(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    Buffers b = {.count = 0};
    PyObject *result = NULL;
    int *pi = NULL, *pj = NULL;
    if (check_count(nargs, 19, "facets") < 0)
        return NULL;
    Py_ssize_t m;
    double tol, margin;
    if (size_arg(args[5], 0, MAX_GENERATORS, "m", &m) < 0 || double_arg(args[7], &tol) < 0 ||
        double_arg(args[10], &margin) < 0)
        return NULL;
    if (m < 3) {
        PyErr_SetString(PyExc_ValueError, "facets needs m >= 3");
        return NULL;
    }
    Py_ssize_t P = m * (m - 1) / 2;
    double *GT = doubles(&b, args[0], 3 * m, 0, "GT");
    double *norms = GT ? doubles(&b, args[1], m, 0, "norms") : NULL;
    double *UT = norms ? doubles(&b, args[2], 3 * m, 0, "UT") : NULL;
    double *XT = UT ? doubles(&b, args[3], 3 * P, 0, "XT") : NULL;
    double *sine = XT ? doubles(&b, args[4], P, 0, "sine") : NULL;
    double *c = sine ? doubles(&b, args[6], 3, 0, "center") : NULL;
    double *w = c ? doubles(&b, args[8], 3, 0, "w") : NULL;
    double *q = w ? doubles(&b, args[9], 3, 0, "q") : NULL;
    double *NT = q ? doubles(&b, args[11], 3 * P, 1, "NT") : NULL;
    double *width = NT ? doubles(&b, args[12], P, 1, "width") : NULL;
    double *ST = width ? doubles(&b, args[13], m * P, 1, "ST") : NULL;
    double *BT = ST ? doubles(&b, args[14], 3 * P, 1, "BT") : NULL;
    double *H = BT ? doubles(&b, args[15], 8 * P, 1, "H") : NULL;
    double *up = H ? doubles(&b, args[16], P, 1, "up") : NULL;
    double *half = up ? doubles(&b, args[17], 3 * (P + 1), 1, "half") : NULL;
    double *V = half ? doubles(&b, args[18], 6 * (P + 1), 1, "V") : NULL;
    if (!V)
        goto done;
    pi = malloc(sizeof(int) * (size_t)P);
    pj = malloc(sizeof(int) * (size_t)P);
    if (!pi || !pj) {
        PyErr_NoMemory();
        goto done;
    }
    Py_ssize_t p = 0;
    for (Py_ssize_t i = 0; i < m; ++i)
        for (Py_ssize_t j = i + 1; j < m; ++j, ++p) {
            pi[p] = (int)i;
            pj[p] = (int)j;
        }
    double *nx = NT, *ny = NT + P, *nz = NT + 2 * P;
    for (p = 0; p < P; ++p) {
        nx[p] = XT[p] / sine[p];
        ny[p] = XT[P + p] / sine[p];
        nz[p] = XT[2 * P + p] / sine[p];
        width[p] = 0.0;
        BT[p] = BT[P + p] = BT[2 * P + p] = 0.0;
    }
    /* D[l, p] = u_l . N_p: a row of signs per generator, over the pairs where l is not one of the
     * pair's own two generators (their sign is 0; their |D|, round-off, still adds to the width as in
     * numpy). Pairs are numbered by i, then j: the pairs (l, j) are the block [start(l), start(l + 1)),
     * the pairs (i, l) one position in each block i < l. */
    int lost = 0;  /* some |D| off the own generators at most tol: not general position */
    for (Py_ssize_t l = 0; l < m; ++l) {
        const Generator g = {UT[l], UT[m + l], UT[2 * m + l], norms[l], GT[l], GT[m + l], GT[2 * m + l]};
        double *row = ST + l * P;
        Py_ssize_t start = 0;
        for (Py_ssize_t i = 0; i < l; ++i) {  /* blocks before l's own: the pair (i, l) in each */
            Py_ssize_t own = start + (l - i - 1), end = start + (m - i - 1);
            lost |= signs_range(&g, start, own, tol, NT, P, width, row, BT);
            own_pair(&g, own, NT, P, width, row);
            lost |= signs_range(&g, own + 1, end, tol, NT, P, width, row, BT);
            start = end;
        }
        for (Py_ssize_t j = l + 1; j < m; ++j, ++start)  /* l's own block */
            own_pair(&g, start, NT, P, width, row);
        lost |= signs_range(&g, start, P, tol, NT, P, width, row, BT);  /* the blocks after it */
    }
    if (lost) {
        result = Py_BuildValue("(id)", FALLBACK, 0.0);
        goto done;
    }
    /* Half-spaces: the +N facets, then the -N ones. */
    for (p = 0; p < P; ++p) {
        double nc = c[0] * nx[p] + c[1] * ny[p] + c[2] * nz[p];
        H[p] = nx[p];
        H[2 * P + p] = ny[p];
        H[4 * P + p] = nz[p];
        H[P + p] = -nx[p];
        H[3 * P + p] = -ny[p];
        H[5 * P + p] = -nz[p];
        H[6 * P + p] = width[p] + nc;
        H[7 * P + p] = width[p] - nc;
    }
    /* Volume: 8/3 sum_p |g_i x g_j| width_p (each triple counted three times). */
    double volume = 0.0;
    for (p = 0; p < P; ++p)
        volume += sine[p] * norms[pi[p]] * norms[pj[p]] * width[p];
    volume *= 8.0 / 3.0;
    /* The fan frame must be clear of every normal and every generator. */
    int status = 0;
    for (p = 0; p < P; ++p) {
        double side = w[0] * nx[p] + w[1] * ny[p] + w[2] * nz[p];
        if (!(fabs(side) > margin))
            status = 1;
        up[p] = sign_of(side);
    }
    for (Py_ssize_t l = 0; l < m; ++l)
        if (!(q[0] * UT[l] + q[1] * UT[m + l] + q[2] * UT[2 * m + l] > margin))
            status = 1;
    if (status == 0) {
        Py_ssize_t n = P + 1, stride = 2 * n;
        double total[3] = {0.0, 0.0, 0.0};
        for (Py_ssize_t l = 0; l < m; ++l)
            for (int a = 0; a < 3; ++a)
                total[a] += GT[a * m + l];
        for (int a = 0; a < 3; ++a) {
            const double *g = GT + a * m, *B = BT + a * P;
            double *h = half + a * n, *row = V + a * stride;
            for (p = 0; p < P; ++p)
                h[p] = (B[p] + (g[pj[p]] - g[pi[p]])) * up[p];
            h[P] = total[a];
            for (p = 0; p < n; ++p) {
                row[p] = c[a] + h[p];
                row[n + p] = c[a] - h[p];
            }
        }
    }
    result = Py_BuildValue("(id)", status, volume);
done:
    free(pi);
    free(pj);
    release(&b);
    return result;
}

/* ------------------------------------------------------------------------------------------ zonogon */

typedef struct {
    double angle;
    int index;
} Angle;

static int by_angle(const void *a, const void *b)
{
    double x = ((const Angle *)a)->angle, y = ((const Angle *)b)->angle;
    if (x < y)
        return -1;
    if (x > y)
        return 1;
    return ((const Angle *)a)->index - ((const Angle *)b)->index;
}

static const char zonogon_doc[] =
    "zonogon(PT, k, center, tolerance, scale, OT, lengths, nT, width, nc, V) -> (m, area, guaranteed)\n\n"
    "Zonogon._edges, area, vertices and guaranteed_acceleration: the k generators PT (2 x k, row stride\n"
    "k) without those no longer than tolerance * scale (scale < 0: the longest), turned into the upper\n"
    "half plane and sorted by angle: OT, nT (2 x m, row stride k), lengths, width, nc (m), vertices V\n"
    "(2 x 2m, row stride 2k) counter-clockwise from the lowest. m < 2 or parallel generators (sine of\n"
    "their angle at most tolerance): m = FALLBACK, nothing usable written.";

static PyObject *zonogon(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    Buffers b = {.count = 0};
    PyObject *result = NULL;
    Angle *order = NULL;
    if (check_count(nargs, 11, "zonogon") < 0)
        return NULL;
    Py_ssize_t k;
    double tol, scale;
    if (size_arg(args[1], 0, MAX_GENERATORS, "k", &k) < 0 || double_arg(args[3], &tol) < 0 ||
        double_arg(args[4], &scale) < 0)
        return NULL;
    double *PT = doubles(&b, args[0], 2 * k, 0, "PT");
    double *c = PT ? doubles(&b, args[2], 2, 0, "center") : NULL;
    double *OT = c ? doubles(&b, args[5], 2 * k, 1, "OT") : NULL;
    double *lengths = OT ? doubles(&b, args[6], k, 1, "lengths") : NULL;
    double *nT = lengths ? doubles(&b, args[7], 2 * k, 1, "nT") : NULL;
    double *width = nT ? doubles(&b, args[8], k, 1, "width") : NULL;
    double *nc = width ? doubles(&b, args[9], k, 1, "nc") : NULL;
    double *V = nc ? doubles(&b, args[10], 4 * k, 1, "V") : NULL;
    if (!V)
        goto done;
    order = malloc(sizeof(Angle) * (size_t)(k + 1));
    if (!order) {
        PyErr_NoMemory();
        goto done;
    }
    double top = 0.0;
    for (Py_ssize_t l = 0; l < k; ++l) {
        double h = hypot(PT[l], PT[k + l]);
        lengths[l] = h;
        if (h > top)
            top = h;
    }
    if (scale >= 0.0)
        top = scale;
    Py_ssize_t m = 0;
    for (Py_ssize_t l = 0; l < k; ++l)
        if (lengths[l] > tol * top) {
            double f = copysign(1.0, PT[k + l]);
            double ox = PT[l] * f, oy = PT[k + l] * f;
            order[m].angle = atan2(oy, ox);
            order[m].index = (int)l;
            width[m] = ox;  /* scratch: the turned generators, in input order */
            nc[m] = oy;
            ++m;
        }
    if (m < 2) {
        result = Py_BuildValue("(idd)", FALLBACK, 0.0, 0.0);
        goto done;
    }
    /* width and nc hold the turned generators by their rank among the kept ones; the sort keeps that rank */
    for (Py_ssize_t t = 0; t < m; ++t)
        order[t].index = (int)t;
    qsort(order, (size_t)m, sizeof(Angle), by_angle);
    double *ox = OT, *oy = OT + k, *n0 = nT, *n1 = nT + k;
    for (Py_ssize_t t = 0; t < m; ++t) {
        int s = order[t].index;
        ox[t] = width[s];
        oy[t] = nc[s];
    }
    for (Py_ssize_t t = 0; t < m; ++t) {
        double h = hypot(ox[t], oy[t]);  /* the sorted lengths (the kept ones' hypot, recomputed) */
        lengths[t] = h;
        n0[t] = oy[t] / h;
        n1[t] = -(ox[t] / h);
    }
    /* |n_l . o_j|: widths, and no two parallel. */
    for (Py_ssize_t l = 0; l < m; ++l) {
        double sum = 0.0;
        for (Py_ssize_t j = 0; j < m; ++j) {
            double a = fabs(n0[l] * ox[j] + n1[l] * oy[j]);
            if (j != l && a <= tol * lengths[j]) {
                result = Py_BuildValue("(idd)", FALLBACK, 0.0, 0.0);
                goto done;
            }
            sum += a;
        }
        width[l] = sum;
    }
    double area = 0.0, guaranteed = INFINITY;
    for (Py_ssize_t l = 0; l < m; ++l) {
        nc[l] = c[0] * n0[l] + c[1] * n1[l];
        area += lengths[l] * width[l];
        double g = width[l] - fabs(nc[l]);
        guaranteed = g < guaranteed ? g : guaranteed;
    }
    /* Vertex t: c + the generators t - m .. t - 1 (cyclically) added, the others subtracted. */
    Py_ssize_t stride = 2 * k;
    for (Py_ssize_t t = 0; t < 2 * m; ++t) {
        double vx = 0.0, vy = 0.0;
        for (Py_ssize_t l = 0; l < m; ++l) {
            double s = (l < t && t <= l + m) ? 1.0 : -1.0;
            vx += ox[l] * s;
            vy += oy[l] * s;
        }
        V[t] = vx + c[0];
        V[stride + t] = vy + c[1];
    }
    result = Py_BuildValue("(ndd)", m, 2.0 * area, guaranteed);
done:
    free(order);
    release(&b);
    return result;
}

/* ------------------------------------------------------------------------------------------ level cut */

static const char level_cut_doc[] =
    "level_cut(H, BT, GTz, m, cz, tolerance, trace_sine, out) -> (n, area, guaranteed)\n\n"
    "TorqueZonotope.level_cut in general position: the traces on cddot_z = 0 of the facets (H: 4 x 2P,\n"
    "BT: 3 x P as written by facets; GTz: the m generators' z) that cross the plane, sorted by the angle\n"
    "of their normal, intersected in turn (_cut_by_facet_lines). Writes the n vertices (2 x n, row\n"
    "stride 2P) into out. n = EMPTY when the plane misses the set by more than tolerance (a length);\n"
    "FALLBACK when a facet only touches the plane, fewer than three cross it, or two consecutive traces\n"
    "are closer to parallel than trace_sine.";

static PyObject *level_cut(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    Buffers b = {.count = 0};
    PyObject *result = NULL;
    Angle *order = NULL;
    double *lines = NULL, *gz = NULL;
    if (check_count(nargs, 8, "level_cut") < 0)
        return NULL;
    Py_ssize_t m;
    double cz, tol, trace_sine;
    if (size_arg(args[3], 0, MAX_GENERATORS, "m", &m) < 0 || double_arg(args[4], &cz) < 0 ||
        double_arg(args[5], &tol) < 0 || double_arg(args[6], &trace_sine) < 0)
        return NULL;
    Py_ssize_t P = m * (m - 1) / 2, F = 2 * P;
    double *H = doubles(&b, args[0], 4 * F, 0, "H");
    double *BT = H ? doubles(&b, args[1], 3 * P, 0, "BT") : NULL;
    double *GTz = BT ? doubles(&b, args[2], m, 0, "GTz") : NULL;
    double *out = GTz ? doubles(&b, args[7], 2 * F, 1, "out") : NULL;
    if (!out)
        goto done;
    order = malloc(sizeof(Angle) * (size_t)(F + 1));
    lines = malloc(sizeof(double) * 4 * (size_t)(F + 1));
    gz = malloc(sizeof(double) * (size_t)(m + 1));
    if (!order || !lines || !gz) {
        PyErr_NoMemory();
        goto done;
    }
    double reach = 0.0;
    for (Py_ssize_t l = 0; l < m; ++l) {
        gz[l] = fabs(GTz[l]);
        reach += gz[l];
    }
    if (cz - reach > tol || cz + reach < -tol) {
        result = Py_BuildValue("(ndd)", (Py_ssize_t)EMPTY, 0.0, -INFINITY);
        goto done;
    }
    const double *bz = BT + 2 * P;
    Py_ssize_t n = 0, p = 0;
    for (Py_ssize_t i = 0; i < m; ++i)
        for (Py_ssize_t j = i + 1; j < m; ++j, ++p) {
            double half_height = gz[i] + gz[j];
            for (int side = 0; side < 2; ++side) {
                double clearance = fabs((side ? -bz[p] : bz[p]) + cz) - half_height;
                if (!(fabs(clearance) > tol)) {
                    result = Py_BuildValue("(ndd)", (Py_ssize_t)FALLBACK, 0.0, 0.0);
                    goto done;
                }
                if (clearance < 0.0) {
                    Py_ssize_t f = side ? P + p : p;
                    order[n].angle = atan2(H[F + f] + 0.0, H[f]);  /* -0.0 sorts as +0.0, as in numpy */
                    order[n].index = (int)f;
                    ++n;
                }
            }
        }
    if (n < 3) {
        result = Py_BuildValue("(ndd)", (Py_ssize_t)FALLBACK, 0.0, 0.0);
        goto done;
    }
    qsort(order, (size_t)n, sizeof(Angle), by_angle);
    for (Py_ssize_t t = 0; t < n; ++t) {  /* columns n_x, n_y, b over |n_xy| */
        Py_ssize_t f = order[t].index;
        double h = hypot(H[f], H[F + f]);
        lines[3 * t] = H[f] / h;
        lines[3 * t + 1] = H[F + f] / h;
        lines[3 * t + 2] = H[3 * F + f] / h;
    }
    double *x = out, *y = out + F, guaranteed = INFINITY;
    for (Py_ssize_t t = 0; t < n; ++t) {
        const double *a = lines + 3 * t, *e = lines + 3 * ((t + 1) % n);
        double s = a[0] * e[1] - a[1] * e[0];
        if (!(s > trace_sine)) {
            result = Py_BuildValue("(ndd)", (Py_ssize_t)FALLBACK, 0.0, 0.0);
            goto done;
        }
        x[t] = (a[2] * e[1] - e[2] * a[1]) / s;
        y[t] = -((a[2] * e[0] - e[2] * a[0]) / s);
        guaranteed = a[2] < guaranteed ? a[2] : guaranteed;
    }
    double forward = 0.0, backward = 0.0;
    for (Py_ssize_t t = 0; t < n; ++t) {
        Py_ssize_t u = (t + 1) % n;
        forward += x[t] * y[u];
        backward += y[t] * x[u];
    }
    result = Py_BuildValue("(ndd)", n, 0.5 * (forward - backward), guaranteed);
done:
    free(order);
    free(lines);
    free(gz);
    release(&b);
    return result;
}

/* ------------------------------------------------------------------------------------------ scales */

/* v^T M v for the 3 x 3 M (row-major) as numpy's ((M @ v) * v).sum() computes it. */
static double quadratic(const double *M, const double v[3])
{
    double e = 0.0;
    for (int a = 0; a < 3; ++a)
        e += (M[3 * a] * v[0] + M[3 * a + 1] * v[1] + M[3 * a + 2] * v[2]) * v[a];
    return e;
}

static const char inner_scale_doc[] =
    "inner_scale(NT, width, P, A) -> s_in\n\n"
    "TorqueZonotope.s_in in general position with A positive definite: sqrt(min_p width_p^2 /\n"
    "(N_p^T A N_p)) over the P facet pairs (NT: 3 x P).";

static PyObject *inner_scale(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    Buffers b = {.count = 0};
    PyObject *result = NULL;
    if (check_count(nargs, 4, "inner_scale") < 0)
        return NULL;
    Py_ssize_t P;
    if (size_arg(args[2], 0, MAX_PAIRS, "P", &P) < 0)
        return NULL;
    double *NT = doubles(&b, args[0], 3 * P, 0, "NT");
    double *width = NT ? doubles(&b, args[1], P, 0, "width") : NULL;
    double *A = width ? doubles(&b, args[3], 9, 0, "A") : NULL;
    if (!A)
        goto done;
    double smallest = INFINITY;
    for (Py_ssize_t p = 0; p < P; ++p) {
        const double n[3] = {NT[p], NT[P + p], NT[2 * P + p]};
        double r = width[p] * width[p] / quadratic(A, n);
        smallest = r < smallest ? r : smallest;
    }
    result = PyFloat_FromDouble(sqrt(smallest));
done:
    release(&b);
    return result;
}

static const char outer_scale_doc[] =
    "outer_scale(VT, n, center, inverse) -> s_out\n\n"
    "TorqueZonotope.s_out with A positive definite (inverse: A^-1): sqrt(max_t (v_t - c)^T A^-1 (v_t - c))\n"
    "over the n vertices VT (3 x n).";

static PyObject *outer_scale(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    (void)self;
    Buffers b = {.count = 0};
    PyObject *result = NULL;
    if (check_count(nargs, 4, "outer_scale") < 0)
        return NULL;
    Py_ssize_t n;
    if (size_arg(args[1], 0, 2 * (MAX_PAIRS + 1), "n", &n) < 0)
        return NULL;
    double *V = doubles(&b, args[0], 3 * n, 0, "VT");
    double *c = V ? doubles(&b, args[2], 3, 0, "center") : NULL;
    double *inv = c ? doubles(&b, args[3], 9, 0, "inverse") : NULL;
    if (!inv)
        goto done;
    double largest = 0.0;
    for (Py_ssize_t t = 0; t < n; ++t) {
        const double d[3] = {V[t] - c[0], V[n + t] - c[1], V[2 * n + t] - c[2]};
        double e = quadratic(inv, d);
        largest = e > largest ? e : largest;
    }
    result = PyFloat_FromDouble(sqrt(largest));
done:
    release(&b);
    return result;
}

/* ------------------------------------------------------------------------------------------ module */

static PyMethodDef methods[] = {
    {"clean", (PyCFunction)(void (*)(void))clean, METH_FASTCALL, clean_doc},
    {"facets", (PyCFunction)(void (*)(void))facets, METH_FASTCALL, facets_doc},
    {"zonogon", (PyCFunction)(void (*)(void))zonogon, METH_FASTCALL, zonogon_doc},
    {"level_cut", (PyCFunction)(void (*)(void))level_cut, METH_FASTCALL, level_cut_doc},
    {"inner_scale", (PyCFunction)(void (*)(void))inner_scale, METH_FASTCALL, inner_scale_doc},
    {"outer_scale", (PyCFunction)(void (*)(void))outer_scale, METH_FASTCALL, outer_scale_doc},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_zonotope_kernel",
    "The compiled kernel of comanip_ros.feasible.zonotope (optional: the numpy code is the reference).", -1, methods,
    NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__zonotope_kernel(void)
{
    PyObject *m = PyModule_Create(&module);
    if (!m)
        return NULL;
    if (PyModule_AddIntConstant(m, "VERSION", VERSION) < 0 || PyModule_AddIntConstant(m, "FALLBACK", FALLBACK) < 0 ||
        PyModule_AddIntConstant(m, "EMPTY", EMPTY) < 0 || PyModule_AddIntConstant(m, "OVERFLOW", OVERFLOW) < 0 ||
        PyModule_AddIntConstant(m, "MAX_GENERATORS", MAX_GENERATORS) < 0) {
        Py_DECREF(m);
        return NULL;
    }
    return m;
}
