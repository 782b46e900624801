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
/* A tile of the product: NV vectors of blocks (NV1 for one output), NI samples at a time
   (NI1): independent sums enough to fill the FMA pipes, in few blocks, since the test may
   end at every tile (AVX-512's 32 registers hold the sums of two samples of 5 outputs). */
#ifndef NV
#define NV (VW == 8 ? 1 : 2)
#endif
#ifndef NV1
#define NV1 (VW == 8 ? 1 : 4)
#endif
#ifndef NI
#define NI (VW == 8 ? 2 : 1)
#endif
#ifndef NI1
#define NI1 (VW == 8 ? 8 : 1)
#endif
#ifndef NI_1
#define NI_1 (VW == 8 ? 8 : 2)   /* one output left of several (tiles of NV vectors) */
#endif
#ifndef NI_2
#define NI_2 (VW == 8 ? 4 : 1)   /* two left */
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

/* the doubling in the transposed layout rt[j][q] (leading dimension ld):
   rt[c][have + t] = sum_j a(j, c) rt[j][t] for t < step and c < mc, a(j, c) = mat[j sj + c sc]
   (m x m);
   four c at a time, each sum in a register (one sum at a time waits on the adder's latency
   at every j), the c left four vectors of t at a time. Whole vectors: the lanes past step
   (t < step rounded up to VW) are formed too, from whatever rt holds there, and written
   past have + step (ld must leave VW - 1 columns after the last formed); no lane reads
   another, so the columns below have + step are those of the sums alone, and the columns
   past it are formed again by the next doubling or never read. With unit (a constant where
   it is inlined), row m - 1 of rt is all 1 and its term an addition (a 1 + acc, rounded
   once: the same number). */
INLINE void rows_double(double *rt, int ld, int have, int step, const double *mat, int sj,
                        int sc, int m, int mc, const int unit)
{
    const int mf = unit ? m - 1 : m; /* the terms multiplied */
    const int vsteps = ((step + VW - 1) / VW) * VW;
    int c = 0;
    for (; c + 4 <= mc; c += 4) {
        const double *col = mat + (size_t)c * sc;
        for (int t = 0; t < vsteps; t += VW) {
            vec a0 = splat(0.0), a1 = a0, a2 = a0, a3 = a0;
            for (int j = 0; j < mf; j++) {
                const vec r = load(rt + (size_t)j * ld + t);
                const double *row = col + (size_t)j * sj;
                a0 += row[0] * r;
                a1 += row[sc] * r;
                a2 += row[2 * sc] * r;
                a3 += row[3 * sc] * r;
            }
            if (unit) {
                const double *row = col + (size_t)(m - 1) * sj;
                a0 += splat(row[0]);
                a1 += splat(row[sc]);
                a2 += splat(row[2 * sc]);
                a3 += splat(row[3 * sc]);
            }
            store(rt + (size_t)c * ld + have + t, a0);
            store(rt + (size_t)(c + 1) * ld + have + t, a1);
            store(rt + (size_t)(c + 2) * ld + have + t, a2);
            store(rt + (size_t)(c + 3) * ld + have + t, a3);
        }
    }
    for (; c < mc; c++) {
        double *out = rt + (size_t)c * ld + have;
        int t = 0;
        for (; t + 4 * VW <= vsteps; t += 4 * VW) {
            vec a0 = splat(0.0), a1 = a0, a2 = a0, a3 = a0;
            for (int j = 0; j < mf; j++) {
                const double *rj = rt + (size_t)j * ld + t, v = mat[(size_t)j * sj + (size_t)c * sc];
                a0 += v * load(rj);
                a1 += v * load(rj + VW);
                a2 += v * load(rj + 2 * VW);
                a3 += v * load(rj + 3 * VW);
            }
            if (unit) {
                const vec v = splat(mat[(size_t)(m - 1) * sj + (size_t)c * sc]);
                a0 += v;
                a1 += v;
                a2 += v;
                a3 += v;
            }
            store(out + t, a0);
            store(out + t + VW, a1);
            store(out + t + 2 * VW, a2);
            store(out + t + 3 * VW, a3);
        }
        for (; t < vsteps; t += VW) {
            vec acc = splat(0.0);
            for (int j = 0; j < mf; j++)
                acc += mat[(size_t)j * sj + (size_t)c * sc] * load(rt + (size_t)j * ld + t);
            if (unit) acc += splat(mat[(size_t)(m - 1) * sj + (size_t)c * sc]);
            store(out + t, acc);
        }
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

/* What the blocks from b0 on can still change, and what they cannot (the early end).
   With w = z_{B-1}, sample i of block b of output r is rows_i . w + rows_i . (z_b - w): the
   first term is sample i of the last block extended to L samples (last_block, all formed),
   and |rows_i . (z_b - w)| <= D_rb = sum_j G_rj |z_bj - w_j| with G_rj = max_i |rows_irj|. So
   every sample of the blocks from b0 on lies in [min_i c_ir - U, max_i c_ir + U] with
   U = max_{b >= b0} D_rb, up to the rounding of the products, which the margin 1e-12 (S_r + U)
   (S_r = sum_j G_rj |w_j|) covers many times over for m <= 40 (the rounding of a dot product
   of m terms is below m eps of the sum of their magnitudes). early holds the extremes of the
   last block's samples, S_r, and whether all of these and every D_rb are finite (else the
   test runs to its end); bound[r][t] holds U for b0 = t width, the start of tile t. */
/* bp: the B - 1 full blocks rounded up to whole tiles of the widest kind (MAX_NV vectors) */
INLINE int full_stride(long long B)
{
    return (int)(((B - 1 + MAX_NV * VW - 1) / (MAX_NV * VW)) * MAX_NV * VW);
}

/* zs: the columns of zt, the B starts and the VW - 1 lanes the doubling forms past them,
   at least bp (the tiles read zt up to there), whole vectors */
INLINE int zt_stride(long long B, int bp)
{
    const int z = (int)(((B + 2 * VW - 2) / VW) * VW);
    return z > bp ? z : bp;
}

struct early {
    double top[MAX_P], bottom[MAX_P], scale[MAX_P];
    int finite;
};

struct work {
    double square[MAX_M * MAX_MP], tmp[MAX_M * MAX_MP];
    double *rows;   /* m x ld: the rows C~ Phi~^i, transposed (ld >= L p + VW - 1) */
    double *zt;     /* m x zs: the block starts, transposed, padded with block 0 (zs >= bp) */
    double *last_block; /* L p: the samples of the last block, extended to L samples */
    double *bound;  /* p x bp: how far the samples of blocks b.. can be from the last block's */
};

/* hi, lo (p x bp): the extremes of each block of each output; blocks in tiles of NT vectors,
   the P outputs of I samples at once (P, NT and I constants where it is inlined; L % I == 0;
   each sample's sum over j in order, the samples' extremes in the order of the samples) */
INLINE void tile_extremes(const double *rows, const double *zt, int zs, int m, int ld,
                          const int P, const int NT, const int I, int L, int bp, int b0,
                          double *hi, double *lo)
{
    vec h[MAX_P][MAX_NV], l[MAX_P][MAX_NV];
    for (int r = 0; r < P; r++)
        for (int q = 0; q < NT; q++) {
            h[r][q] = splat(-INFINITY);
            l[r][q] = splat(INFINITY);
        }
    for (int i = 0; i < L; i += I) {
        const double *row = rows + (size_t)i * P;
        vec a[NI1 > NI ? NI1 : NI][MAX_P][MAX_NV];
        for (int s = 0; s < I; s++)
            for (int r = 0; r < P; r++)
                for (int q = 0; q < NT; q++) a[s][r][q] = splat(0.0);
        for (int j = 0; j < m - 1; j++) {
            vec z[MAX_NV];
            for (int q = 0; q < NT; q++) z[q] = load(zt + (size_t)j * zs + b0 + q * VW);
            for (int s = 0; s < I; s++)
                for (int r = 0; r < P; r++) {
                    const double v = row[(size_t)j * ld + s * P + r];
                    for (int q = 0; q < NT; q++) a[s][r][q] += v * z[q];
                }
        }
        /* the last term, z_n = 1: an addition (v 1 + a, rounded once: the same number), on
           the adders rather than the multipliers */
        for (int s = 0; s < I; s++)
            for (int r = 0; r < P; r++) {
                const vec v = splat(row[(size_t)(m - 1) * ld + s * P + r]);
                for (int q = 0; q < NT; q++) a[s][r][q] += v;
            }
        for (int s = 0; s < I; s++)
            for (int r = 0; r < P; r++)
                for (int q = 0; q < NT; q++) {
                    h[r][q] = vmax(a[s][r][q], h[r][q]);
                    l[r][q] = vmin(a[s][r][q], l[r][q]);
                }
    }
    for (int r = 0; r < P; r++)
        for (int q = 0; q < NT; q++) {
            store(hi + (size_t)r * bp + b0 + q * VW, h[r][q]);
            store(lo + (size_t)r * bp + b0 + q * VW, l[r][q]);
        }
}

/* tile_extremes of the K outputs c[] alone of the p the rows hold (K <= MAX_K, NT vectors of
   blocks and I samples at once constants where it is inlined; L % I == 0): their sums and
   extremes in the same order */
#define MAX_K 5
INLINE void tile_extremes_of(const double *rows, const double *zt, int zs, int m, int ld, int p,
                             const int *c, const int K, const int NT, const int I, int L,
                             int bp, int b0, double *hi, double *lo)
{
    vec h[MAX_K][MAX_NV], l[MAX_K][MAX_NV];
    int col[MAX_K];
    for (int k = 0; k < K; k++) {
        col[k] = c[k];
        for (int q = 0; q < NT; q++) {
            h[k][q] = splat(-INFINITY);
            l[k][q] = splat(INFINITY);
        }
    }
    for (int i = 0; i < L; i += I) {
        const double *row = rows + (size_t)i * p;
        vec a[NI_1 > NI ? NI_1 : NI][MAX_K][MAX_NV];
        for (int s = 0; s < I; s++)
            for (int k = 0; k < K; k++)
                for (int q = 0; q < NT; q++) a[s][k][q] = splat(0.0);
        for (int j = 0; j < m - 1; j++) {
            vec z[MAX_NV];
            for (int q = 0; q < NT; q++) z[q] = load(zt + (size_t)j * zs + b0 + q * VW);
            for (int s = 0; s < I; s++)
                for (int k = 0; k < K; k++) {
                    const double v = row[(size_t)j * ld + (size_t)s * p + col[k]];
                    for (int q = 0; q < NT; q++) a[s][k][q] += v * z[q];
                }
        }
        for (int s = 0; s < I; s++) /* z_n = 1, as in tile_extremes */
            for (int k = 0; k < K; k++) {
                const vec v = splat(row[(size_t)(m - 1) * ld + (size_t)s * p + col[k]]);
                for (int q = 0; q < NT; q++) a[s][k][q] += v;
            }
        for (int s = 0; s < I; s++)
            for (int k = 0; k < K; k++)
                for (int q = 0; q < NT; q++) {
                    h[k][q] = vmax(a[s][k][q], h[k][q]);
                    l[k][q] = vmin(a[s][k][q], l[k][q]);
                }
    }
    for (int k = 0; k < K; k++)
        for (int q = 0; q < NT; q++) {
            store(hi + (size_t)col[k] * bp + b0 + q * VW, h[k][q]);
            store(lo + (size_t)col[k] * bp + b0 + q * VW, l[k][q]);
        }
}

/* the tiles of blocks b0 .. b1-1 (whole tiles of tile_width(p) blocks; bp a whole number of
   the widest tiles, MAX_NV vectors) */
INLINE int tile_width(int p) { return (p == 1 ? NV1 : NV) * VW; }

#define TILE(P, NT, I) tile_extremes(rows, zt, zs, m, ld, P, NT, L % (I) ? 1 : (I), L, bp, b, hi, lo)
#define GROUP(K, I) tile_extremes_of(rows, zt, zs, m, ld, p, c, K, NV, L % (I) ? 1 : (I), L, bp, b, hi, lo)

static __attribute__((noinline)) void product_extremes(const double *rows, const double *zt,
                                                       int zs, int m, int ld, int p, int L,
                                                       int bp, int b0, int b1, double *hi,
                                                       double *lo, const int *act, int na)
{
    /* each count of outputs its own code: the sums in registers; one or two of several
       outputs left (act[]): those alone */
    for (int b = b0; b < b1; b += tile_width(p)) {
        if (p > 8) { /* more sums than registers: the outputs left in groups of <= MAX_K */
            for (int g = 0; g < na;) {
                const int parts = (na - g + MAX_K - 1) / MAX_K, k = (na - g + parts - 1) / parts;
                const int *c = act + g;
                switch (k) {
                case 1: GROUP(1, NI_1); break;
                case 2: GROUP(2, NI_2); break;
                case 3: GROUP(3, NI); break;
                case 4: GROUP(4, NI); break;
                default: GROUP(5, NI); break;
                }
                g += k;
            }
            continue;
        }
        if (na == 1 && p > 1) {
            if (L % NI_1) tile_extremes_of(rows, zt, zs, m, ld, p, act, 1, NV, 1, L, bp, b, hi, lo);
            else tile_extremes_of(rows, zt, zs, m, ld, p, act, 1, NV, NI_1, L, bp, b, hi, lo);
            continue;
        }
        if (na == 2 && p > 2) {
            if (L % NI_2) tile_extremes_of(rows, zt, zs, m, ld, p, act, 2, NV, 1, L, bp, b, hi, lo);
            else tile_extremes_of(rows, zt, zs, m, ld, p, act, 2, NV, NI_2, L, bp, b, hi, lo);
            continue;
        }
        switch (p) {
        case 1: if (L % NI1) TILE(1, NV1, 1); else TILE(1, NV1, NI1); break;
        case 2: if (L % NI) TILE(2, NV, 1); else TILE(2, NV, NI); break;
        case 3: if (L % NI) TILE(3, NV, 1); else TILE(3, NV, NI); break;
        case 4: if (L % NI) TILE(4, NV, 1); else TILE(4, NV, NI); break;
        case 5: if (L % NI) TILE(5, NV, 1); else TILE(5, NV, NI); break;
        case 6: TILE(6, NV, 1); break;
        case 7: TILE(7, NV, 1); break;
        default: TILE(p, NV, 1); break;
        }
    }
}
#undef TILE
#undef GROUP

INLINE int outside(double x, double step, double band)
{
    return fabs(x / step - 1.0) > band;
}

/* *sq = *sq @ *sq, formed in *spare and the two swapped (m x mp, mp % VW == 0), for the
   powers of Phi~: their last row is e_n (kept, not formed: 0 x a finite number is 0), the
   columns past m are not formed (the padding, never read). Four rows and two vectors of
   columns at a time, eight sums in registers; the columns past the whole vectors in pairs.
   The sums of rows_times, in the same order: the same numbers. */
typedef double pair __attribute__((vector_size(2 * sizeof(double))));

INLINE pair load2(const double *p)
{
    pair v;
    memcpy(&v, p, sizeof v);
    return v;
}

INLINE void square_swap(double **sq, double **spare, int m, int mp)
{
    const double *a = *sq;
    double *out = *spare;
    const int rows = m - 1, qv = (m / VW) * VW;
    int r = 0;
    for (; r + 4 <= rows; r += 4) {
        const double *a0 = a + (size_t)r * mp;
        double *o0 = out + (size_t)r * mp;
        int q = 0;
        for (; q + 2 * VW <= qv; q += 2 * VW) {
            vec c0 = splat(0.0), c1 = c0, c2 = c0, c3 = c0, d0 = c0, d1 = c0, d2 = c0, d3 = c0;
            for (int j = 0; j < m; j++) {
                const vec sj = load(a + (size_t)j * mp + q), tj = load(a + (size_t)j * mp + q + VW);
                c0 += a0[j] * sj;
                c1 += a0[mp + j] * sj;
                c2 += a0[2 * mp + j] * sj;
                c3 += a0[3 * mp + j] * sj;
                d0 += a0[j] * tj;
                d1 += a0[mp + j] * tj;
                d2 += a0[2 * mp + j] * tj;
                d3 += a0[3 * mp + j] * tj;
            }
            store(o0 + q, c0);
            store(o0 + mp + q, c1);
            store(o0 + 2 * mp + q, c2);
            store(o0 + 3 * mp + q, c3);
            store(o0 + q + VW, d0);
            store(o0 + mp + q + VW, d1);
            store(o0 + 2 * mp + q + VW, d2);
            store(o0 + 3 * mp + q + VW, d3);
        }
        for (; q < qv; q += VW) {
            vec c0 = splat(0.0), c1 = c0, c2 = c0, c3 = c0;
            for (int j = 0; j < m; j++) {
                const vec sj = load(a + (size_t)j * mp + q);
                c0 += a0[j] * sj;
                c1 += a0[mp + j] * sj;
                c2 += a0[2 * mp + j] * sj;
                c3 += a0[3 * mp + j] * sj;
            }
            store(o0 + q, c0);
            store(o0 + mp + q, c1);
            store(o0 + 2 * mp + q, c2);
            store(o0 + 3 * mp + q, c3);
        }
        for (; q < m; q += 2) {
            const pair zero = {0.0, 0.0};
            pair c0 = zero, c1 = zero, c2 = zero, c3 = zero;
            for (int j = 0; j < m; j++) {
                const pair sj = load2(a + (size_t)j * mp + q);
                c0 += a0[j] * sj;
                c1 += a0[mp + j] * sj;
                c2 += a0[2 * mp + j] * sj;
                c3 += a0[3 * mp + j] * sj;
            }
            memcpy(o0 + q, &c0, sizeof c0);
            memcpy(o0 + mp + q, &c1, sizeof c1);
            memcpy(o0 + 2 * mp + q, &c2, sizeof c2);
            memcpy(o0 + 3 * mp + q, &c3, sizeof c3);
        }
    }
    for (; r < rows; r++) {
        const double *ar = a + (size_t)r * mp;
        double *o = out + (size_t)r * mp;
        int q = 0;
        for (; q < qv; q += VW) {
            vec c0 = splat(0.0);
            for (int j = 0; j < m; j++) c0 += ar[j] * load(a + (size_t)j * mp + q);
            store(o + q, c0);
        }
        for (; q < m; q += 2) {
            pair c0 = {0.0, 0.0};
            for (int j = 0; j < m; j++) c0 += ar[j] * load2(a + (size_t)j * mp + q);
            memcpy(o + q, &c0, sizeof c0);
        }
    }
    memcpy(out + (size_t)rows * mp, a + (size_t)rows * mp, sizeof(double) * m);
    *spare = *sq;
    *sq = out;
}

/* out[q] = sum_j rows[j][q] z[j] for q < count (rounded up to VW; rows has leading dimension
   ld >= that): the samples of the block that starts at z, time-ordered, in the order of dot */
INLINE void block_samples(const double *rows, int ld, int count, const double *z, int m,
                          double *out)
{
    for (int q = 0; q < count; q += VW) {
        vec acc = splat(0.0);
        for (int j = 0; j < m; j++) acc += load(rows + (size_t)j * ld + q) * z[j];
        store(out + q, acc);
    }
}

/* x inside the band around the step (NaN: no), the negation of outside but for NaN */
INLINE int inside(double x, double step, double band) { return fabs(x / step - 1.0) <= band; }

INLINE void early_end_setup(const double *rows, int ld, const double *zt, int zs, int m, int p,
                            int L, int nfull, int bp, int width, const double *w,
                            const double *last_block, double *bound, struct early *e)
{
    double g[MAX_P][MAX_M];
    for (int j = 0; j < m; j++) {
        const double *row = rows + (size_t)j * ld;
        for (int r = 0; r < p; r++) g[r][j] = 0.0;
        /* lane k of vector v of a stretch of p VW columns is output (v VW + k) % p */
        if (L % VW == 0) {
            vec big[MAX_P];
            for (int v = 0; v < p; v++) big[v] = splat(0.0);
            for (int q = 0; q < L * p; q += p * VW)
                for (int v = 0; v < p; v++) {
                    const vec x = load(row + q + v * VW);
                    big[v] = vmax(vmax(x, -x), big[v]);
                }
            int spread = p; /* vectors whose lanes differ in outputs */
            if (VW % p == 0) { /* lane k of every vector is output k % p */
                for (int v = 1; v < p; v++) big[0] = vmax(big[v], big[0]);
                spread = 1;
            }
            double lanes[MAX_P * VW];
            for (int v = 0; v < spread; v++) store(lanes + v * VW, big[v]);
            for (int r = 0; r < p; r++) { /* the lanes q = r mod p, p chains apart */
                double top = 0.0;
                for (int q = r; q < spread * VW; q += p) top = lanes[q] > top ? lanes[q] : top;
                g[r][j] = top;
            }
        } else {
            for (int q = 0, r = 0; q < L * p; q++, r = r + 1 < p ? r + 1 : 0) {
                const double x = fabs(row[q]);
                g[r][j] = x > g[r][j] ? x : g[r][j];
            }
        }
    }
    double sum = 0.0;  /* of everything the bounds are made of: finite or not */
    for (int r = 0; r < p; r++) {
        double top = -INFINITY, bottom = INFINITY, scale = 0.0;
        for (int j = 0; j < m; j++) scale += g[r][j] * fabs(w[j]);
        for (int i = 0; i < L; i++) {
            const double v = last_block[(size_t)i * p + r];
            top = v > top ? v : top;
            bottom = v < bottom ? v : bottom;
            sum += fabs(v);
        }
        e->top[r] = top;
        e->bottom[r] = bottom;
        e->scale[r] = scale;
        sum += scale;
    }
    /* D_rb, block by block (the padding's 0), then its largest over each tile and the tiles
       after it, in place (tile t reads blocks t width .. and writes element t) */
    vec total = splat(0.0), total2 = total;
    const int used = ((nfull + VW - 1) / VW) * VW; /* the blocks past it: 0 */
    int b = 0;
    for (; b + 2 * VW <= used; b += 2 * VW) { /* two vectors of blocks: twice the sums */
        vec d[MAX_M], d2[MAX_M];
        for (int j = 0; j < m; j++) {
            const vec v = load(zt + (size_t)j * zs + b) - w[j];
            const vec v2 = load(zt + (size_t)j * zs + b + VW) - w[j];
            d[j] = vmax(v, -v);
            d2[j] = vmax(v2, -v2);
        }
        for (int r = 0; r < p; r++) {
            vec acc = splat(0.0), acc2 = acc;
            for (int j = 0; j < m - 1; j++) { /* d_n = |1 - 1| = 0: not added */
                acc += g[r][j] * d[j];
                acc2 += g[r][j] * d2[j];
            }
            store(bound + (size_t)r * bp + b, acc);
            store(bound + (size_t)r * bp + b + VW, acc2);
            total += acc;
            total2 += acc2;
        }
    }
    for (; b < used; b += VW) {
        vec d[MAX_M];
        for (int j = 0; j < m; j++) {
            const vec v = load(zt + (size_t)j * zs + b) - w[j];
            d[j] = vmax(v, -v);
        }
        for (int r = 0; r < p; r++) {
            vec acc = splat(0.0);
            for (int j = 0; j < m - 1; j++) acc += g[r][j] * d[j];
            store(bound + (size_t)r * bp + b, acc);
            total += acc;
        }
    }
    total += total2;
    for (int k = 0; k < VW; k++) sum += total[k];
    const int tiles = (nfull + width - 1) / width;
    for (int r = 0; r < p; r++) {
        double *u = bound + (size_t)r * bp;
        for (int q = nfull; q < bp; q++) u[q] = 0.0;
        for (int t = 0; t < tiles; t++) { /* width is whole vectors; tile t is read first */
            vec top = load(u + (size_t)t * width);
            for (int q = VW; q < width; q += VW) top = vmax(load(u + (size_t)t * width + q), top);
            double big = 0.0;
            for (int k = 0; k < VW; k++) big = top[k] > big ? top[k] : big;
            u[t] = big;
        }
        for (int t = tiles - 2; t >= 0; t--) u[t] = u[t + 1] > u[t] ? u[t + 1] : u[t];
    }
    e->finite = sum - sum == 0.0;  /* not inf, not NaN */
}

/* whether no sample of output r in tile t and the tiles after it can change what need asks
   for: the peak of |y_r| ('a'), or how far x goes past the step in its direction and whether
   it leaves the band ('x', output 0); peak: that of the samples formed so far (|step| at least
   for 'x'). A sample equal to the peak does not raise it (an output that is zero throughout
   ends its test too). Once true, true at every later tile (the bound does not grow, the peak
   does not fall): each output's test ends at its own tile (done[r]). */
INLINE int output_can_end(const struct early *e, const double *bound, int bp, int t, int r,
                          char need, double peak, double step, double band)
{
    if (!e->finite) return 0;
    const double u = bound[(size_t)r * bp + t];
    const double margin = 1e-12 * (e->scale[r] + u);
    const double up = e->top[r] + u + margin, down = e->bottom[r] - u - margin;
    if (need == 'x')
        return (step > 0 ? up : -down) <= peak && inside(up, step, band)
               && inside(down, step, band);
    return up <= peak && -down <= peak;
}

/* peak[r] (as in output_can_end) taken over blocks b0 .. b1-1 of the block extremes hi, lo (p x bp) */
INLINE void peaks_over(const double *hi, const double *lo, int bp, int b0, int b1, int p,
                       const char *need, double step, double *peak)
{
    for (int r = 0; r < p; r++) {
        const int upward = need[r] == 'a' || step > 0, downward = need[r] == 'a' || step < 0;
        for (int b = b0; b < b1; b++) {
            const double h = hi[(size_t)r * bp + b], l = -lo[(size_t)r * bp + b];
            if (upward && !(h <= peak[r])) peak[r] = h;
            if (downward && !(l <= peak[r])) peak[r] = l;
        }
    }
}

/* one loop: its extremes, last sample of x, last sample outside the band, certified stable */
static void one_loop(const double *phi, const double *gamma, const double *c,
                     const double *delta, int n, int p, long long K, int L, double step,
                     double band, const char *need, struct work *w, double *bhi, double *blo,
                     double *hi_out,
                     double *lo_out, double *x_final, long long *last, unsigned char *certain)
{
    const int m = n + 1, mp = ((m + VW - 1) / VW) * VW;
    const long long B = (K + L - 1) / L;
    const int tail = (int)(K - (B - 1) * L);
    const int nfull = (int)(B - 1);
    const int bp = full_stride(B);
    double *sq = w->square, *spare = w->tmp;
    memset(sq, 0, sizeof(double) * m * mp);
    memset(spare, 0, sizeof(double) * m * mp);
    for (int r = 0; r < n; r++) {
        memcpy(sq + (size_t)r * mp, phi + (size_t)r * n, sizeof(double) * n);
        sq[(size_t)r * mp + n] = gamma[r];
    }
    sq[(size_t)n * mp + n] = 1.0;
    /* rows q = i p + r: (C~ Phi~^i)[r], transposed, by doubling; sq ends as Phi~^L */
    double *rows = w->rows;
    const int ld = ((L * p + 2 * VW - 2) / VW) * VW;
    for (int r = 0; r < p; r++) {
        for (int j = 0; j < n; j++) rows[(size_t)j * ld + r] = c[(size_t)r * n + j];
        rows[(size_t)n * ld + r] = delta[r];
    }
    int have = p;
    while (have < L * p) {
        int stepn = have < L * p - have ? have : L * p - have;
        rows_double(rows, ld, have, stepn, sq, mp, 1, m, m, 0);
        have += stepn;
        square_swap(&sq, &spare, m, mp);
    }
    /* the block starts z_b = Phi~^(L b) e, transposed (column b of zt), by doubling: the
       columns hb .. are sq = Phi~^(L hb) times the columns 0 .. */
    double *zt = w->zt;
    const int zs = zt_stride(B, bp);
    for (int j = 0; j < n; j++) zt[(size_t)j * zs] = 0.0;
    for (int b = 0; b < zs; b++) zt[(size_t)n * zs + b] = 1.0; /* the step's constant, e_n */
    int hb = 1;
    while (hb < B) {
        const int stepn = hb < B - hb ? hb : (int)B - hb;
        rows_double(zt, zs, hb, stepn, sq, 1, mp, m, n, 1);
        hb += stepn;
        if (hb < B) square_swap(&sq, &spare, m, mp);
    }
    /* the padding: copies of block 0 */
    for (int j = 0; j < m; j++)
        for (int b = (int)B; b < zs; b++) zt[(size_t)j * zs + b] = zt[(size_t)j * zs];
    /* certify stability on the powers of Phi (the top-left block of the powers of Phi~) */
    double norm = inf_norm(sq, n, mp);
    for (int q = 0; q < 40 && norm >= 0.5 && norm < 1e150; q++) {
        square_swap(&sq, &spare, m, mp);
        norm = inf_norm(sq, n, mp);
    }
    *certain = norm < 0.5;
    /* the last block, extended to L samples where the end may come early (its samples are
       the centre of the bounds), and its extremes */
    double zl[MAX_M];
    for (int j = 0; j < m; j++) zl[j] = zt[(size_t)j * zs + B - 1];
    const int early = need && step != 0.0 && *certain && nfull > 0;
    double *lastb = w->last_block;
    block_samples(rows, ld, (early ? L : tail) * p, zl, m, lastb);
    double thi[MAX_P], tlo[MAX_P];
    for (int r = 0; r < p; r++) {
        thi[r] = -INFINITY;
        tlo[r] = INFINITY;
        for (int i = 0; i < tail; i++) {
            const double y = lastb[(size_t)i * p + r];
            if (y > thi[r]) thi[r] = y;
            if (y < tlo[r]) tlo[r] = y;
            if (y != y) thi[r] = tlo[r] = NAN;
        }
    }
    *x_final = lastb[(size_t)(tail - 1) * p];
    /* the full blocks, tile by tile; with need, each output only until no later sample of it
       can matter (done[r]: its blocks formed; the outputs still formed all p of them, or one
       alone, and whose peaks are kept: act) */
    int done[MAX_P], act[MAX_P], na = p;
    for (int r = 0; r < p; r++) {
        done[r] = nfull;
        act[r] = r;
    }
    const int width = tile_width(p);
    double peak[MAX_P];
    struct early bounds = {.finite = 0}; /* set where the end may come early */
    if (early) {
        early_end_setup(rows, ld, zt, zs, m, p, L, nfull, bp, width, zl, lastb, w->bound, &bounds);
        for (int r = 0; r < p; r++) peak[r] = need[r] == 'x' ? fabs(step) : 0.0;
        peaks_over(thi, tlo, 1, 0, 1, p, need, step, peak);
    }
    for (int b0 = 0; b0 < nfull; b0 += width) {
        if (early) {
            int k = 0;
            for (int a = 0; a < na; a++) {
                const int r = act[a];
                if (output_can_end(&bounds, w->bound, bp, b0 / width, r, need[r], peak[r], step,
                                   band))
                    done[r] = b0;
                else
                    act[k++] = r;
            }
            na = k;
            if (!na) break;
        }
        product_extremes(rows, zt, zs, m, ld, p, L, bp, b0, b0 + width, bhi, blo, act, na);
        if (early)
            for (int a = 0; a < na; a++) {
                const int r = act[a];
                peaks_over(bhi + (size_t)r * bp, blo + (size_t)r * bp, bp, b0,
                           b0 + width < nfull ? b0 + width : nfull, 1, need + r, step, peak + r);
            }
    }
    for (int r = 0; r < p; r++) {
        double h = thi[r], l = tlo[r];
        for (int b = 0; b < done[r]; b++) {
            double vh = bhi[(size_t)r * bp + b], vl = blo[(size_t)r * bp + b];
            h = vh > h ? vh : h;
            l = vl < l ? vl : l;
            if (vh != vh || vl != vl) h = l = NAN;
        }
        if (thi[r] != thi[r]) h = l = NAN;
        hi_out[r] = h;
        lo_out[r] = l;
    }
    /* the last sample of x outside the band: in the last block whose extremes are outside */
    long long lb = -1;
    if (outside(thi[0], step, band) || outside(tlo[0], step, band)) lb = B - 1;
    for (long long b = done[0] - 1; lb < 0 && b >= 0; b--)
        if (outside(bhi[b], step, band) || outside(blo[b], step, band)) lb = b;
    *last = -1;
    if (done[0] < nfull && need[0] != 'x') {
        *last = -2; /* ended early with no eye on the band: not known */
    } else if (lb >= 0) {
        /* the samples of block lb (the last block's are formed already), then the last of x
           outside the band among them */
        const int count = lb == B - 1 ? tail : L;
        if (lb < B - 1) {
            double z[MAX_M];
            for (int j = 0; j < m; j++) z[j] = zt[(size_t)j * zs + lb];
            block_samples(rows, ld, L * p, z, m, lastb);
        }
        for (int i = count - 1; i >= 0; i--) {
            if (outside(lastb[(size_t)i * p], step, band)) {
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
    const int m = n + 1;
    const long long B = (a->K + L - 1) / L;
    const int bp = full_stride(B);
    struct work w;
    const size_t ld = (size_t)(((L * p + 2 * VW - 2) / VW) * VW);
    const size_t zs = (size_t)zt_stride(B, bp);
    w.rows = calloc(ld * (size_t)m, sizeof(double)); /* the padding read, never used */
    w.last_block = malloc(sizeof(double) * ld);
    w.bound = malloc(sizeof(double) * ((size_t)bp * p + 1));
    w.zt = calloc(zs * m + 1, sizeof(double));
    double *bhi = malloc(sizeof(double) * ((size_t)bp * p + 1));
    double *blo = malloc(sizeof(double) * ((size_t)bp * p + 1));
    int status = -1;
    if (w.rows && w.zt && w.last_block && w.bound && bhi && blo) {
        for (Py_ssize_t d = 0; d < a->N; d++)
            one_loop(a->phi + d * n * n, a->gamma + d * n, a->c + d * p * n, a->delta + d * p,
                     n, p, a->K, L, a->step, a->band, a->need, &w, bhi, blo, a->hi + d * p,
                     a->lo + d * p, a->x_final + d, a->last + d, a->certain + d);
        status = 0;
    }
    free(w.rows); free(w.zt); free(w.last_block); free(w.bound); free(bhi); free(blo);
    return status;
}
