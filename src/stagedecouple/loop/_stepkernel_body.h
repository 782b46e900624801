/* The body of the fused step-test kernel, compiled once for each vector width.
 *
 * Included by _stepkernel.c (baseline), _stepkernel_avx2.c and _stepkernel_avx512.c, each
 * defining VW (doubles a vector: the target's own register width, 2, 4 or 8) and RUN_NAME
 * (the name of the entry point it defines). The vectors are GCC's generic vectors; they
 * must be the width of the target's registers: GCC lowers wider ones element by element
 * (8-wide vectors on an AVX2 machine ran 17x slower than 4-wide ones, and slower than numpy).
 * The sums are in the same order at every VW (it pads rows, never reorders a sum), but the
 * AVX units contract multiply-adds into FMAs: they agree with the baseline to rounding
 * (2.6e-14 relative), not bit for bit.
 */
#ifndef NV
#define NV 2         /* vectors of blocks a tile of the product, for 3 or more outputs */
#endif
#ifndef NV1
#define NV1 4        /* for one output: independent sums enough to fill the FMA pipes */
#endif
#define MAX_NV (NV > NV1 ? NV : NV1)
#if MAX_NV % NV || MAX_NV % NV1
#error "NV and NV1 must divide the larger of them: the blocks are padded to whole MAX_NV tiles"
#endif

typedef double vec __attribute__((vector_size(VW * sizeof(double))));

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

/* a > b ? a : b lane by lane: the very semantics of x86's maxpd (b where either is NaN), so
   GCC makes one instruction of it, where a mask and a blend took two */
INLINE vec vmax(vec a, vec b)
{
    vec r;
    for (int k = 0; k < VW; k++) r[k] = a[k] > b[k] ? a[k] : b[k];
    return r;
}

INLINE vec vmin(vec a, vec b)
{
    vec r;
    for (int k = 0; k < VW; k++) r[k] = a[k] < b[k] ? a[k] : b[k];
    return r;
}

/* out[r] = a[r][:m] @ s for r < rows: a rows x mp, s m x mp, out rows x mp (mp % VW == 0);
   four rows at a time, each sum in a register (an array of sums indexed by a run-time
   bound lives on the stack, and every step waits for the store before it) */
INLINE void rows_times(const double *a, const double *s, double *out, int rows, int m, int mp)
{
    for (int q = 0; q < mp; q += VW) {
        int r = 0;
        for (; r + 4 <= rows; r += 4) {
            const double *a0 = a + (size_t)r * mp;
            vec c0 = splat(0.0), c1 = c0, c2 = c0, c3 = c0;
            for (int j = 0; j < m; j++) {
                const vec sj = load(s + (size_t)j * mp + q);
                c0 += a0[j] * sj;
                c1 += a0[mp + j] * sj;
                c2 += a0[2 * mp + j] * sj;
                c3 += a0[3 * mp + j] * sj;
            }
            store(out + (size_t)r * mp + q, c0);
            store(out + (size_t)(r + 1) * mp + q, c1);
            store(out + (size_t)(r + 2) * mp + q, c2);
            store(out + (size_t)(r + 3) * mp + q, c3);
        }
        for (; r < rows; r++) {
            vec c0 = splat(0.0);
            for (int j = 0; j < m; j++) c0 += a[(size_t)r * mp + j] * load(s + (size_t)j * mp + q);
            store(out + (size_t)r * mp + q, c0);
        }
    }
}

/* the rows doubling in the transposed layout rt[j][q] (q = i p + r, leading dimension ld):
   rt[c][have + t] = sum_j sq[j][c] rt[j][t] for t < step (sq: m x mp); four c at a time,
   each sum in a register (one sum at a time waits on the adder's latency at every j) */
INLINE void rows_double(double *rt, int ld, int have, int step, const double *sq, int m, int mp)
{
    int t = 0;
    for (; t + VW <= step; t += VW) {
        int c = 0;
        for (; c + 4 <= m; c += 4) {
            vec a0 = splat(0.0), a1 = a0, a2 = a0, a3 = a0;
            for (int j = 0; j < m; j++) {
                const vec r = load(rt + (size_t)j * ld + t);
                const double *row = sq + (size_t)j * mp + c;
                a0 += row[0] * r;
                a1 += row[1] * r;
                a2 += row[2] * r;
                a3 += row[3] * r;
            }
            store(rt + (size_t)c * ld + have + t, a0);
            store(rt + (size_t)(c + 1) * ld + have + t, a1);
            store(rt + (size_t)(c + 2) * ld + have + t, a2);
            store(rt + (size_t)(c + 3) * ld + have + t, a3);
        }
        for (; c < m; c++) {
            vec acc = splat(0.0);
            for (int j = 0; j < m; j++) acc += sq[(size_t)j * mp + c] * load(rt + (size_t)j * ld + t);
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

/* hi, lo (p x bp): the extremes of each block of each output; blocks in tiles of NT vectors,
   the P outputs of a sample at once (P and NT constants where it is inlined) */
INLINE void tile_extremes(const double *rows, const double *zt, int m, int ld, const int P,
                          const int NT, int L, int bp, int b0, double *hi, double *lo)
{
    vec h[MAX_P][MAX_NV], l[MAX_P][MAX_NV];
    for (int r = 0; r < P; r++)
        for (int q = 0; q < NT; q++) {
            h[r][q] = splat(-INFINITY);
            l[r][q] = splat(INFINITY);
        }
    for (int i = 0; i < L; i++) {
        const double *row = rows + (size_t)i * P;
        vec a[MAX_P][MAX_NV];
        for (int r = 0; r < P; r++)
            for (int q = 0; q < NT; q++) a[r][q] = splat(0.0);
        for (int j = 0; j < m; j++) {
            vec z[MAX_NV];
            for (int q = 0; q < NT; q++) z[q] = load(zt + (size_t)j * bp + b0 + q * VW);
            for (int r = 0; r < P; r++) {
                const double v = row[(size_t)j * ld + r];
                for (int q = 0; q < NT; q++) a[r][q] += v * z[q];
            }
        }
        for (int r = 0; r < P; r++)
            for (int q = 0; q < NT; q++) {
                h[r][q] = vmax(a[r][q], h[r][q]);
                l[r][q] = vmin(a[r][q], l[r][q]);
            }
    }
    for (int r = 0; r < P; r++)
        for (int q = 0; q < NT; q++) {
            store(hi + (size_t)r * bp + b0 + q * VW, h[r][q]);
            store(lo + (size_t)r * bp + b0 + q * VW, l[r][q]);
        }
}

/* bp is a whole number of the widest tiles (MAX_NV vectors) */
INLINE void product_extremes(const double *rows, const double *zt, int m, int ld, int p, int L,
                             int bp, double *hi, double *lo)
{
    if (p == 1) {  /* the pitch error alone (the worst-case search) */
        for (int b0 = 0; b0 < bp; b0 += NV1 * VW)
            tile_extremes(rows, zt, m, ld, 1, NV1, L, bp, b0, hi, lo);
        return;
    }
    for (int b0 = 0; b0 < bp; b0 += NV * VW) {
        if (p == 5)  /* the step test's outputs */
            tile_extremes(rows, zt, m, ld, 5, NV, L, bp, b0, hi, lo);
        else if (p == 3)  /* and the motor forces */
            tile_extremes(rows, zt, m, ld, 3, NV, L, bp, b0, hi, lo);
        else
            tile_extremes(rows, zt, m, ld, p, NV, L, bp, b0, hi, lo);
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

/* one loop: its extremes, last sample of x, last sample outside the band, certified stable */
static void one_loop(const double *phi, const double *gamma, const double *c,
                     const double *delta, int n, int p, long long K, int L, double step,
                     double band, struct work *w, double *bhi, double *blo, double *hi_out,
                     double *lo_out, double *x_final, long long *last, unsigned char *certain)
{
    const int m = n + 1, mp = ((m + VW - 1) / VW) * VW;
    const long long B = (K + L - 1) / L;
    const int tail = (int)(K - (B - 1) * L);
    const int nfull = (int)(B - 1);
    const int bp = nfull > 0 ? ((nfull + MAX_NV * VW - 1) / (MAX_NV * VW)) * MAX_NV * VW : 0;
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

/* the N loops of *a, one after another, with one work area; 0, or -1 out of memory */
int RUN_NAME(const struct step_args *a)
{
    const int n = (int)a->n, p = (int)a->p, L = (int)a->L;
    const int m = n + 1, mp = ((m + VW - 1) / VW) * VW;
    const long long B = (a->K + L - 1) / L;
    const long long bp = ((B - 1 + MAX_NV * VW - 1) / (MAX_NV * VW)) * MAX_NV * VW;
    struct work w;
    w.rows = malloc(sizeof(double) * (size_t)(((L * p + VW - 1) / VW) * VW * m));
    w.starts = malloc(sizeof(double) * (size_t)(B * mp));
    w.zt = malloc(sizeof(double) * (size_t)(bp * m + 1));
    double *bhi = malloc(sizeof(double) * (size_t)(bp * p + 1));
    double *blo = malloc(sizeof(double) * (size_t)(bp * p + 1));
    int status = -1;
    if (w.rows && w.starts && w.zt && bhi && blo) {
        for (Py_ssize_t d = 0; d < a->N; d++)
            one_loop(a->phi + d * n * n, a->gamma + d * n, a->c + d * p * n, a->delta + d * p,
                     n, p, a->K, L, a->step, a->band, &w, bhi, blo, a->hi + d * p,
                     a->lo + d * p, a->x_final + d, a->last + d, a->certain + d);
        status = 0;
    }
    free(w.rows); free(w.starts); free(w.zt); free(bhi); free(blo);
    return status;
}
