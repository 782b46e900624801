/* The fused step-test kernel of stagedecouple.loop.timeresp, compiled.
 *
 * For each of N loops x[k+1] = Phi x[k] + gamma, y[k] = C x[k] + delta (x[0] = 0), the
 * extremes of every output over k = 0 .. K-1, the last sample of output 0 outside the
 * settling band, the last sample of output 0, and whether the loop is certified stable.
 * The arithmetic is that of fused_step_metrics (numpy): with the augmented
 * Phi~ = [[Phi, gamma], [0, 1]] and C~ = [C, delta], the rows C~ Phi~^i (i < L) and the
 * block starts z_b = Phi~^(L b) e are formed by doubling, and sample i of block b of
 * output r is the dot product of row (i, r) with z_b; here that product is reduced to
 * maxima and minima as it is formed, in registers, and never stored.
 *
 * Stability: rho(Phi)^M <= ||Phi^M||_inf for every M, so ||Phi^M||_inf < 1/2 for some
 * M = L 2^q (the powers the doubling forms anyway, squared further up to 2^40) proves
 * the loop stable. A loop not proven stable is flagged; the caller decides it by its
 * eigenvalues (and discards its numbers if it is unstable).
 *
 * Plain C99 with the CPython buffer protocol only (no numpy headers); the GIL is
 * released while it runs.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <string.h>

#define MAX_M 40     /* states + 1 */
#define MAX_P 8      /* outputs */
#define VW 8         /* doubles a vector */
#define MAX_MP 40    /* MAX_M rounded up to VW */
#ifndef NV
#define NV 2         /* vectors of blocks a tile of the product */
#endif

typedef double vec __attribute__((vector_size(VW * sizeof(double))));
typedef long long ivec __attribute__((vector_size(VW * sizeof(double))));

#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__linux__)
#define MULTIVERSION __attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
#else
#define MULTIVERSION
#endif

#define INLINE static inline __attribute__((always_inline))

INLINE vec load(const double *p)
{
    vec v;
    memcpy(&v, p, sizeof v);
    return v;
}

INLINE void store(double *p, vec v) { memcpy(p, &v, sizeof v); }

INLINE vec splat(double x)
{
    const vec zero = {0.0};
    return zero + x;
}

INLINE vec pick(ivec mask, vec a, vec b) /* a where mask, else b */
{
    return (vec)((mask & (ivec)a) | (~mask & (ivec)b));
}

INLINE vec vmax(vec a, vec b) { return pick(a > b, a, b); }

INLINE vec vmin(vec a, vec b) { return pick(a < b, a, b); }

/* out[r] = a[r][:m] @ s for r < rows: a rows x mp, s m x mp, out rows x mp (mp % VW == 0) */
INLINE void rows_times(const double *a, const double *s, double *out, int rows, int m, int mp)
{
    for (int r = 0; r < rows; r++) {
        vec acc[MAX_MP / VW];
        for (int q = 0; q < mp / VW; q++) acc[q] = splat(0.0);
        for (int j = 0; j < m; j++) {
            const double v = a[(size_t)r * mp + j];
            for (int q = 0; q < mp / VW; q++) acc[q] += v * load(s + (size_t)j * mp + q * VW);
        }
        for (int q = 0; q < mp / VW; q++) store(out + (size_t)r * mp + q * VW, acc[q]);
    }
}

/* the rows doubling in the transposed layout rt[j][q] (q = i p + r, leading dimension ld):
   rt[c][have + t] = sum_j sq[j][c] rt[j][t] for t < step (sq: m x mp) */
INLINE void rows_double(double *rt, int ld, int have, int step, const double *sq, int m, int mp)
{
    int t = 0;
    for (; t + VW <= step; t += VW) {
        vec r[MAX_M];
        for (int j = 0; j < m; j++) r[j] = load(rt + (size_t)j * ld + t);
        for (int c = 0; c < m; c++) {
            vec acc = splat(0.0);
            for (int j = 0; j < m; j++) acc += sq[(size_t)j * mp + c] * r[j];
            store(rt + (size_t)c * ld + have + t, acc);
        }
    }
    for (; t < step; t++)
        for (int c = 0; c < m; c++) {
            double acc = 0.0;
            for (int j = 0; j < m; j++) acc += sq[(size_t)j * mp + c] * rt[(size_t)j * ld + t];
            rt[(size_t)c * ld + have + t] = acc;
        }
}

INLINE double inf_norm(const double *s, int n, int mp)
{
    double best = 0.0;
    for (int r = 0; r < n; r++) {
        double sum = 0.0;
        for (int c = 0; c < n; c++) sum += fabs(s[(size_t)r * mp + c]);
        if (!(sum <= best)) best = sum; /* NaN propagates */
    }
    return best;
}

struct work {
    double aug[MAX_M * MAX_MP], square[MAX_M * MAX_MP], tmp[MAX_M * MAX_MP],
        sqt[MAX_M * MAX_MP];
    double *rows;   /* m x ld: the rows C~ Phi~^i, transposed (ld >= L p) */
    double *starts; /* B x mp */
    double *zt;     /* m x bp: the starts of the full blocks, transposed, padded */
};

/* hi, lo (p x bp): the extremes of each block of each output; blocks in tiles of NV vectors,
   the P outputs of a sample at once (P a constant where it is inlined) */
INLINE void tile_extremes(const double *rows, const double *zt, int m, int ld, const int P,
                          int L, int bp, int b0, double *hi, double *lo)
{
    vec h[MAX_P][NV], l[MAX_P][NV];
    for (int r = 0; r < P; r++)
        for (int q = 0; q < NV; q++) {
            h[r][q] = splat(-INFINITY);
            l[r][q] = splat(INFINITY);
        }
    for (int i = 0; i < L; i++) {
        const double *row = rows + (size_t)i * P;
        vec a[MAX_P][NV];
        for (int r = 0; r < P; r++)
            for (int q = 0; q < NV; q++) a[r][q] = splat(0.0);
        for (int j = 0; j < m; j++) {
            vec z[NV];
            for (int q = 0; q < NV; q++) z[q] = load(zt + (size_t)j * bp + b0 + q * VW);
            for (int r = 0; r < P; r++) {
                const double v = row[(size_t)j * ld + r];
                for (int q = 0; q < NV; q++) a[r][q] += v * z[q];
            }
        }
        for (int r = 0; r < P; r++)
            for (int q = 0; q < NV; q++) {
                h[r][q] = vmax(a[r][q], h[r][q]);
                l[r][q] = vmin(a[r][q], l[r][q]);
            }
    }
    for (int r = 0; r < P; r++)
        for (int q = 0; q < NV; q++) {
            store(hi + (size_t)r * bp + b0 + q * VW, h[r][q]);
            store(lo + (size_t)r * bp + b0 + q * VW, l[r][q]);
        }
}

INLINE void product_extremes(const double *rows, const double *zt, int m, int ld, int p, int L,
                             int bp, double *hi, double *lo)
{
    for (int b0 = 0; b0 < bp; b0 += NV * VW) {
        if (p == 5)  /* the step test's outputs */
            tile_extremes(rows, zt, m, ld, 5, L, bp, b0, hi, lo);
        else if (p == 1)  /* the pitch error alone (the worst-case search) */
            tile_extremes(rows, zt, m, ld, 1, L, bp, b0, hi, lo);
        else if (p == 3)  /* and the motor forces */
            tile_extremes(rows, zt, m, ld, 3, L, bp, b0, hi, lo);
        else
            tile_extremes(rows, zt, m, ld, p, L, bp, b0, hi, lo);
    }
}

/* row q of the transposed rows (stride ld) times z */
INLINE double dot(const double *a, int ld, const double *b, int m)
{
    double s = 0.0;
    for (int j = 0; j < m; j++) s += a[(size_t)j * ld] * b[j];
    return s;
}

INLINE int outside(double x, double step, double band)
{
    return fabs(x / step - 1.0) > band;
}

INLINE void square_in_place(struct work *w, int m, int mp)
{
    rows_times(w->square, w->square, w->tmp, m, m, mp);
    memcpy(w->square, w->tmp, sizeof(double) * m * mp);
}

/* one loop (compiled for AVX-512, AVX2 and baseline x86-64, chosen at load time): its extremes, last sample of x, last sample outside the band, certified stable */
MULTIVERSION
static void one_loop(const double *phi, const double *gamma, const double *c,
                     const double *delta, int n, int p, long long K, int L, double step,
                     double band, struct work *w, double *bhi, double *blo, double *hi_out,
                     double *lo_out, double *x_final, long long *last, unsigned char *certain)
{
    const int m = n + 1, mp = ((m + VW - 1) / VW) * VW;
    const long long B = (K + L - 1) / L;
    const int tail = (int)(K - (B - 1) * L);
    const int nfull = (int)(B - 1);
    const int bp = nfull > 0 ? ((nfull + NV * VW - 1) / (NV * VW)) * NV * VW : 0;
    double *sq = w->square, *sqt = w->sqt;
    memset(sq, 0, sizeof(double) * m * mp);
    for (int r = 0; r < n; r++) {
        memcpy(sq + (size_t)r * mp, phi + (size_t)r * n, sizeof(double) * n);
        sq[(size_t)r * mp + n] = gamma[r];
    }
    sq[(size_t)n * mp + n] = 1.0;
    /* rows q = i p + r: (C~ Phi~^i)[r], transposed, by doubling; sq ends as Phi~^L */
    double *rows = w->rows;
    const int ld = ((L * p + VW - 1) / VW) * VW;
    for (int r = 0; r < p; r++) {
        for (int j = 0; j < n; j++) rows[(size_t)j * ld + r] = c[(size_t)r * n + j];
        rows[(size_t)n * ld + r] = delta[r];
    }
    int have = p;
    while (have < L * p) {
        int stepn = have < L * p - have ? have : L * p - have;
        rows_double(rows, ld, have, stepn, sq, m, mp);
        have += stepn;
        square_in_place(w, m, mp);
    }
    /* the block starts z_b = Phi~^(L b) e (rows), by doubling: z times sq^T */
    double *starts = w->starts;
    memset(starts, 0, sizeof(double) * mp);
    starts[n] = 1.0;
    memset(sqt, 0, sizeof(double) * m * mp);
    long long hb = 1;
    while (hb < B) {
        long long stepn = hb < B - hb ? hb : B - hb;
        for (int a = 0; a < m; a++)
            for (int b = 0; b < m; b++) sqt[(size_t)a * mp + b] = sq[(size_t)b * mp + a];
        rows_times(starts, sqt, starts + (size_t)hb * mp, (int)stepn, m, mp);
        hb += stepn;
        if (hb < B) square_in_place(w, m, mp);
    }
    /* certify stability on the powers of Phi (the top-left block of the powers of Phi~) */
    double norm = inf_norm(sq, n, mp);
    for (int q = 0; q < 40 && norm >= 0.5 && norm < 1e150; q++) {
        square_in_place(w, m, mp);
        norm = inf_norm(sq, n, mp);
    }
    *certain = norm < 0.5;
    /* the full blocks: transposed starts, padded with copies of block 0 */
    double *zt = w->zt;
    for (int j = 0; j < m; j++)
        for (int b = 0; b < bp; b++)
            zt[(size_t)j * bp + b] = starts[(size_t)(b < nfull ? b : 0) * mp + j];
    if (bp) product_extremes(rows, zt, m, ld, p, L, bp, bhi, blo);
    for (int r = 0; r < p; r++) {
        double h = -INFINITY, l = INFINITY;
        for (int b = 0; b < nfull; b++) {
            double vh = bhi[(size_t)r * bp + b], vl = blo[(size_t)r * bp + b];
            h = vh > h ? vh : h;
            l = vl < l ? vl : l;
            if (vh != vh || vl != vl) h = l = NAN;
        }
        hi_out[r] = h;
        lo_out[r] = l;
    }
    /* the last block, sample by sample */
    const double *zl = starts + (size_t)(B - 1) * mp;
    double lhi = -INFINITY, llo = INFINITY;
    for (int i = 0; i < tail; i++) {
        for (int r = 0; r < p; r++) {
            double y = dot(rows + (size_t)i * p + r, ld, zl, m);
            if (r == 0) {
                if (y > lhi) lhi = y;
                if (y < llo) llo = y;
                if (i == tail - 1) *x_final = y;
            }
            if (y > hi_out[r]) hi_out[r] = y;
            if (y < lo_out[r]) lo_out[r] = y;
            if (y != y) hi_out[r] = lo_out[r] = NAN;
        }
    }
    /* the last sample of x outside the band: in the last block whose extremes are outside */
    long long lb = -1;
    if (outside(lhi, step, band) || outside(llo, step, band)) lb = B - 1;
    for (long long b = nfull - 1; lb < 0 && b >= 0; b--)
        if (outside(bhi[b], step, band) || outside(blo[b], step, band)) lb = b;
    *last = -1;
    if (lb >= 0) {
        int count = lb == B - 1 ? tail : L;
        const double *z = starts + (size_t)lb * mp;
        for (int i = count - 1; i >= 0; i--) {
            if (outside(dot(rows + (size_t)i * p, ld, z, m), step, band)) {
                *last = lb * L + i;
                break;
            }
        }
    }
}

static int need(Py_buffer *buf, Py_ssize_t items, Py_ssize_t itemsize, const char *name)
{
    if (buf->itemsize != itemsize || buf->len != items * itemsize) {
        PyErr_Format(PyExc_ValueError, "step_extremes: %s has %zd bytes, expected %zd", name,
                     buf->len, items * itemsize);
        return 0;
    }
    return 1;
}

static PyObject *step_extremes(PyObject *self, PyObject *args)
{
    (void)self;
    Py_buffer phi, gamma, c, delta, hi, lo, xf, last, certain;
    Py_ssize_t N, n, p, L;
    long long K;
    double step, band;
    if (!PyArg_ParseTuple(args, "y*y*y*y*nnnLnddw*w*w*w*w*", &phi, &gamma, &c, &delta, &N,
                          &n, &p, &K, &L, &step, &band, &hi, &lo, &xf, &last, &certain))
        return NULL;
    PyObject *result = NULL;
    Py_buffer *all[] = {&phi, &gamma, &c, &delta, &hi, &lo, &xf, &last, &certain};
    if (N < 0 || n < 1 || n + 1 > MAX_M || p < 1 || p > MAX_P || K < 1 || L < 1 || (L & (L - 1))
        || L > 4096) {
        PyErr_SetString(PyExc_ValueError, "step_extremes: sizes out of range");
        goto done;
    }
    if (!need(&phi, N * n * n, 8, "phi") || !need(&gamma, N * n, 8, "gamma")
        || !need(&c, N * p * n, 8, "c") || !need(&delta, N * p, 8, "delta")
        || !need(&hi, N * p, 8, "hi") || !need(&lo, N * p, 8, "lo")
        || !need(&xf, N, 8, "x_final") || !need(&last, N, 8, "last")
        || !need(&certain, N, 1, "certain"))
        goto done;
    {
        const int m = (int)n + 1, mp = ((m + VW - 1) / VW) * VW;
        const long long B = (K + L - 1) / L;
        const long long bp = ((B - 1 + NV * VW - 1) / (NV * VW)) * NV * VW;
        struct work w;
        double *rows = malloc(sizeof(double) * (size_t)(((L * p + VW - 1) / VW) * VW * m));
        double *starts = malloc(sizeof(double) * (size_t)(B * mp));
        double *zt = malloc(sizeof(double) * (size_t)(bp * m + 1));
        double *bhi = malloc(sizeof(double) * (size_t)(bp * p + 1));
        double *blo = malloc(sizeof(double) * (size_t)(bp * p + 1));
        if (!rows || !starts || !zt || !bhi || !blo) {
            free(rows); free(starts); free(zt); free(bhi); free(blo);
            PyErr_NoMemory();
            goto done;
        }
        w.rows = rows;
        w.starts = starts;
        w.zt = zt;
        const double *ph = phi.buf, *ga = gamma.buf, *cc = c.buf, *de = delta.buf;
        double *h = hi.buf, *l = lo.buf, *x = xf.buf;
        long long *la = last.buf;
        unsigned char *ce = certain.buf;
        Py_BEGIN_ALLOW_THREADS
        for (Py_ssize_t d = 0; d < N; d++)
            one_loop(ph + d * n * n, ga + d * n, cc + d * p * n, de + d * p, (int)n, (int)p, K,
                     (int)L, step, band, &w, bhi, blo, h + d * p, l + d * p, x + d, la + d,
                     ce + d);
        Py_END_ALLOW_THREADS
        free(rows); free(starts); free(zt); free(bhi); free(blo);
        result = Py_None;
        Py_INCREF(result);
    }
done:
    for (size_t i = 0; i < sizeof all / sizeof all[0]; i++) PyBuffer_Release(all[i]);
    return result;
}

static PyMethodDef methods[] = {
    {"step_extremes", step_extremes, METH_VARARGS,
     "step_extremes(phi, gamma, c, delta, N, n, p, K, L, step, band, hi, lo, x_final, last, "
     "certain): the extremes of the step test of N loops, written into the last five buffers."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_stepkernel",
                                    "The compiled fused step-test kernel.", -1, methods};

PyMODINIT_FUNC PyInit__stepkernel(void) { return PyModule_Create(&module); }
