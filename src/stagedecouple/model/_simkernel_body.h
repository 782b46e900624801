/* The sample loop of _simkernel.c, for one vector width.
 *
 * Included twice by _simkernel.c, each time defining VW (doubles a vector: the register
 * width of the unit, 2 for the baseline, 4 for AVX2) and SIM_VEC, SIM_TILE, SIM_ROWS,
 * SIM_GROUPS and SIM_NAME (the names it defines). Lane l of vector h of every entry is system
 * g + h VW + l: G groups (1 or 2) of VW systems run side by side, the lanes doing VW
 * systems' work and the groups' sums, independent, hiding each other's latency.
 */

typedef double SIM_VEC __attribute__((vector_size(VW * sizeof(double))));

#define SIM_INLINE static inline __attribute__((always_inline))

/* SIM_TILE: out[q + r] = M[q + r] . v for r < R, each sum in a register (one sum alone waits
   on the adder's latency at every term); M rows x cols, entry (q, j) of group h at
   (q cols + j) G + h, v[j G + h], out[q G + h]. R and G constants where it is inlined. */
SIM_INLINE void SIM_TILE(const SIM_VEC *M, const SIM_VEC *v, Py_ssize_t stride, Py_ssize_t q,
                         SIM_VEC *out, const int G, const int R)
{
    const SIM_VEC zero = {0.0};
    SIM_VEC acc[4][2];
    for (int r = 0; r < R; r++)
        for (int h = 0; h < G; h++) acc[r][h] = zero;
    const SIM_VEC *f = M + q * stride;
    for (Py_ssize_t j = 0; j < stride; j += G)
        for (int r = 0; r < R; r++)
            for (int h = 0; h < G; h++) acc[r][h] += f[r * stride + j + h] * v[j + h];
    for (int r = 0; r < R; r++)
        for (int h = 0; h < G; h++) out[(q + r) * G + h] = acc[r][h];
}

/* SIM_ROWS: out[q] = M[q] . v for q < rows: four rows of the G groups at a time, so that
   four chains of multiply-adds run side by side; the rows left two, then one, at a time */
SIM_INLINE void SIM_ROWS(const SIM_VEC *M, const SIM_VEC *v, Py_ssize_t cols, Py_ssize_t rows,
                         SIM_VEC *out, const int G)
{
    const Py_ssize_t stride = cols * G; /* from a row to the next */
    Py_ssize_t q = 0;
    for (; q + 4 <= rows; q += 4) SIM_TILE(M, v, stride, q, out, G, 4);
    if (q + 2 <= rows) {
        SIM_TILE(M, v, stride, q, out, G, 2);
        q += 2;
    }
    if (q < rows) SIM_TILE(M, v, stride, q, out, G, 1);
}

/* SIM_GROUPS: the systems g .. g + G VW - 1 (past N: the last one again, not written). With
   v = [x[k]; u[k]] (n + m) and M = [[A, B], [C, D]] ((n + p) x (n + m)), M v = [x[k+1]; y[k]]:
   one product a sample. */
SIM_INLINE void SIM_GROUPS(const struct sim_args *a, SIM_VEC *work, Py_ssize_t g, const int G)
{
    const int n = a->n, m = a->m, p = a->p, cols = n + m, rows = n + p, L = G * VW;
    const Py_ssize_t N = a->N, K = a->K;
    SIM_VEC *M = work, *v = M + (size_t)rows * cols * G, *w = v + (size_t)(n + m + p) * G;
    SIM_VEC *uc = w + (size_t)(n + m + p) * G, *yc = uc + (size_t)CHUNK * m * G;
    const SIM_VEC zero = {0.0};
    Py_ssize_t sys[2 * VW];
    const int lanes = N - g < L ? (int)(N - g) : L;
    for (int l = 0; l < L; l++) sys[l] = l < lanes ? g + l : N - 1;
    for (int l = 0; l < L; l++) {
        const Py_ssize_t s = sys[l];
        const int h = l / VW, k = l % VW;
        for (int i = 0; i < n; i++) {
            for (int j = 0; j < n; j++) M[(i * cols + j) * G + h][k] = a->a[(s * n + i) * n + j];
            for (int j = 0; j < m; j++)
                M[(i * cols + n + j) * G + h][k] = a->b[(s * n + i) * m + j];
        }
        for (int r = 0; r < p; r++) {
            for (int j = 0; j < n; j++)
                M[((n + r) * cols + j) * G + h][k] = a->c[(s * p + r) * n + j];
            for (int j = 0; j < m; j++)
                M[((n + r) * cols + n + j) * G + h][k] = a->d[(s * p + r) * m + j];
        }
    }
    for (int j = 0; j < n * G; j++) v[j] = zero;
    for (Py_ssize_t k0 = 0; k0 < K; k0 += CHUNK) {
        const int count = K - k0 < CHUNK ? (int)(K - k0) : CHUNK;
        /* the chunk's inputs, lanes side by side: uc[(i m + s) G + h][k] */
        for (int l = 0; l < L; l++)
            for (int s = 0; s < m; s++) {
                const double *row = a->u + (sys[l] * m + s) * K + k0;
                for (int i = 0; i < count; i++) uc[(i * m + s) * G + l / VW][l % VW] = row[i];
            }
        for (int i = 0; i < count; i++) {
            for (int q = 0; q < m * G; q++) v[n * G + q] = uc[i * m * G + q];
            SIM_ROWS(M, v, cols, rows, w, G);
            for (int q = 0; q < p * G; q++) yc[i * p * G + q] = w[n * G + q];
            SIM_VEC *swap = v;
            v = w;
            w = swap;
        }
        for (int l = 0; l < lanes; l++)
            for (int r = 0; r < p; r++) {
                double *row = a->y + (sys[l] * p + r) * K + k0;
                for (int i = 0; i < count; i++) row[i] = yc[(i * p + r) * G + l / VW][l % VW];
            }
    }
}

/* the systems of *a: two groups at a time while more than one is left */
static void SIM_NAME(const struct sim_args *a, SIM_VEC *work)
{
    for (Py_ssize_t g = 0; g < a->N;) {
        if (a->N - g > VW) {
            SIM_GROUPS(a, work, g, 2);
            g += 2 * VW;
        } else {
            SIM_GROUPS(a, work, g, 1);
            g += VW;
        }
    }
}

#undef SIM_VEC
#undef SIM_ROWS
#undef SIM_TILE
#undef SIM_GROUPS
#undef SIM_INLINE
