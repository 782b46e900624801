/* The frequency responses of stagedecouple.loop.frequency, compiled.
 *
 * For one stage (the entries of M, C, K and L_m of model/plant.py's matrices) at the points
 * s = j w, and N virtual heights (real constants, or complex per frequency), the responses
 * [N, 2, 2, F] of loop/frequency.py's numpy path, bit for bit: the same operations in the
 * same order, rounded as numpy rounds them. numpy's complex product is fused (a c - b d
 * as fma(a, c, -(b d)), a d + b c as fma(a, d, b c)) where its SIMD loop is, plain where it is
 * not: the caller says which (``fused``, probed once on numpy itself). Its complex quotient
 * is Smith's, and a quotient's ratio and scale depend on the divisor alone: the three
 * quotients of A's adjugate by det A share them (two divisions a frequency, not six). The
 * fused products run in a unit for AVX-512, or AVX2 and FMA, where the CPU has it (x86-64
 * with GCC or clang), through libm's fma() elsewhere (the same numbers). Compiled with -ffp-contract=off: no sum
 * other than the explicit ones is fused. Plain C99 and the CPython buffer protocol (no
 * numpy headers); the GIL is released while it runs.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stdlib.h>

#if (defined(__GNUC__) || defined(__clang__)) && defined(__x86_64__)
#define FREQKERNEL_X86 1
#else
#define FREQKERNEL_X86 0
#endif

struct stage {
    double m00, m11, m01, c00, c11, k00, k11, l_m;
};

struct freq_args {
    struct stage st;
    const double *s;     /* [F] complex: (re, im) pairs, re = 0 */
    const double *h;     /* [N] real, or [N, hf] complex (hf = 1 or F) */
    double *out;         /* [N, 2, 2, F] complex */
    Py_ssize_t N, F, hf;
    int complex_h, fused;
};

#define INLINE static inline __attribute__((always_inline))

/* numpy's complex product (x r, x i) (y r, y i), fused or plain */
INLINE void cmul(double xr, double xi, double yr, double yi, int fused, double *r, double *i)
{
    if (fused) {
        *r = __builtin_fma(xr, yr, -(xi * yi));
        *i = __builtin_fma(xr, yi, xi * yr);
    } else {
        *r = xr * yr - xi * yi;
        *i = xr * yi + xi * yr;
    }
}

#define CHUNK 256 /* frequencies whose E A^-1 is formed at once, on the stack (16 kB) */

/* E A^-1 of the stage at s = j w (loop/frequency.py's _compliance) at the frequencies
   j0 .. j0 + count - 1, into comp: entry e = 2 row + column at comp[e][2 (j - j0)] */
INLINE void compliance_chunk(const struct freq_args *a, Py_ssize_t j0, Py_ssize_t count,
                             double comp[4][2 * CHUNK], const int fused)
{
    const struct stage st_copy = a->st, *st = &st_copy;
    const double *restrict sp = a->s + 2 * j0;
    double *restrict c00 = comp[0], *restrict c01 = comp[1], *restrict c10 = comp[2],
                     *restrict c11 = comp[3];
    for (Py_ssize_t j = 0; j < count; j++) {
        const double sr = sp[2 * j], si = sp[2 * j + 1];
        double s2r, s2i;
        cmul(sr, si, sr, si, fused, &s2r, &s2i); /* np.square: the product of s by s */
        (void)s2i;
        /* a = M s^2 + C s + K, real M, C, K: (m s2r, m s2i) + (c sr, c si) + k; sr = 0 */
        const double a00r = (st->m00 * s2r + st->c00 * sr) + st->k00, a00i = st->c00 * si;
        const double a11r = (st->m11 * s2r + st->c11 * sr) + st->k11, a11i = st->c11 * si;
        const double a01r = st->m01 * s2r;
        double pr, pi;
        cmul(a00r, a00i, a11r, a11i, fused, &pr, &pi);
        const double dr = pr - a01r * a01r, di = pi; /* det = a00 a11 - a01 a10, a01 real */
        /* Smith's quotient by det, numpy's, without a branch (so that the loop vectorizes):
           (u, v) = (x r, x i) and ratio d i / d r where |d r| >= |d i|, else (x i, x r) and
           d r / d i: real part (u + v rat) scl, imaginary part (v - u rat) scl, negated in
           the second case (numpy's (x i rat - x r) scl is exactly its negative). The ratio
           and scale depend on det alone: one pair for the three quotients. det = 0 (no
           damped stage has it) gives NaN here, not numpy's infinities. */
        const int wide = fabs(dr) >= fabs(di);
        const double big = wide ? dr : di, small = wide ? di : dr;
        const double rat = small / big, scl = 1.0 / (big + small * rat);
        const double sign = wide ? 1.0 : -1.0;
#define QUOTIENT(xr, xi, qr, qi)                                                           \
    const double qr##u = wide ? (xr) : (xi), qr##v = wide ? (xi) : (xr);                   \
    const double qr = (qr##u + qr##v * rat) * scl, qi = sign * ((qr##v - qr##u * rat) * scl)
        QUOTIENT(a11r, a11i, q0r, q0i); /* inv00 */
        QUOTIENT(-a01r, -0.0, q1r, q1i); /* inv10 = inv01 */
        QUOTIENT(a00r, a00i, q2r, q2i); /* inv11 */
#undef QUOTIENT
        /* rows: (0, 0) inv00 + L_m inv10, (0, 1) L_m inv11 + inv10, (1, 0) inv10, (1, 1) inv11 */
        c00[2 * j] = q0r + st->l_m * q1r;
        c00[2 * j + 1] = q0i + st->l_m * q1i;
        c01[2 * j] = st->l_m * q2r + q1r;
        c01[2 * j + 1] = st->l_m * q2i + q1i;
        c10[2 * j] = q1r;
        c10[2 * j + 1] = q1i;
        c11[2 * j] = q2r;
        c11[2 * j + 1] = q2i;
    }
}

/* the responses, a chunk of frequencies at a time (E A^-1 stays in L1 while every design's
   columns are written): column 0 E A^-1 (1, L_fx)^T = h (row, 1) + (row, 0), column 1 (row, 1) */
INLINE void run_body(const struct freq_args *a, const int fused)
{
    const Py_ssize_t F = a->F;
    double comp[4][2 * CHUNK];
    for (Py_ssize_t j0 = 0; j0 < F; j0 += CHUNK) {
        const Py_ssize_t count = F - j0 < CHUNK ? F - j0 : CHUNK;
        compliance_chunk(a, j0, count, comp, fused);
        for (Py_ssize_t n = 0; n < a->N; n++) {
            for (int r = 0; r < 2; r++) {
                const double *restrict g0 = comp[2 * r], *restrict g1 = comp[2 * r + 1];
                double *restrict o0 = a->out + (((size_t)n * 4 + 2 * r) * F + j0) * 2;
                double *restrict o1 = o0 + 2 * F;
                if (!a->complex_h) {
                    const double h = a->h[n];
                    for (Py_ssize_t j = 0; j < 2 * count; j++) o0[j] = h * g1[j] + g0[j];
                } else {
                    const Py_ssize_t step = a->hf > 1 ? 2 : 0;
                    const double *h = a->h + ((size_t)n * a->hf + (step ? j0 : 0)) * 2;
                    for (Py_ssize_t j = 0; j < count; j++) {
                        double pr, pi;
                        cmul(h[step * j], h[step * j + 1], g1[2 * j], g1[2 * j + 1], fused,
                             &pr, &pi);
                        o0[2 * j] = pr + g0[2 * j];
                        o0[2 * j + 1] = pi + g0[2 * j + 1];
                    }
                }
                memcpy(o1, g1, (size_t)count * 2 * sizeof(double));
            }
        }
    }
}

/* the units: plain products; fused through libm's fma(); fused in AVX2 and FMA registers */
static void run_plain(const struct freq_args *a) { run_body(a, 0); }
static void run_fused(const struct freq_args *a) { run_body(a, 1); }
#if FREQKERNEL_X86
__attribute__((target("avx2,fma"))) static void run_fma(const struct freq_args *a)
{
    run_body(a, 1);
}
__attribute__((target("avx512f,avx512dq,avx512vl,avx2,fma"))) static void run_avx512(
    const struct freq_args *a)
{
    run_body(a, 1);
}
#endif

/* 2 if the AVX-512 unit runs here, 1 if the AVX2 and FMA one does, else 0 */
static int wide_unit(void)
{
#if FREQKERNEL_X86
    __builtin_cpu_init();
    if (!__builtin_cpu_supports("avx2") || !__builtin_cpu_supports("fma")) return 0;
    return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq")
                   && __builtin_cpu_supports("avx512vl")
               ? 2
               : 1;
#else
    return 0;
#endif
}

/* buf holds items doubles (complex: two each) */
static int sized(Py_buffer *buf, Py_ssize_t items, const char *name)
{
    if (buf->len != items * 8) {
        PyErr_Format(PyExc_ValueError, "response: %s has %zd bytes, expected %zd", name,
                     buf->len, items * 8);
        return 0;
    }
    return 1;
}

static PyObject *response(PyObject *self, PyObject *args)
{
    (void)self;
    struct freq_args a;
    Py_buffer s, h, out;
    if (!PyArg_ParseTuple(args, "(dddddddd)y*y*w*nnnpp", &a.st.m00, &a.st.m11, &a.st.m01,
                          &a.st.c00, &a.st.c11, &a.st.k00, &a.st.k11, &a.st.l_m, &s, &h, &out,
                          &a.N, &a.F, &a.hf, &a.complex_h, &a.fused))
        return NULL;
    PyObject *result = NULL;
    if (a.N < 0 || a.F < 1 || (a.complex_h && a.hf != 1 && a.hf != a.F)) {
        PyErr_SetString(PyExc_ValueError, "response: sizes out of range");
    } else if (sized(&s, 2 * a.F, "s")
               && sized(&h, a.complex_h ? 2 * a.N * a.hf : a.N, "heights")
               && sized(&out, 8 * a.N * a.F, "out")) {
        a.s = s.buf;
        a.h = h.buf;
        a.out = out.buf;
        {
            const int fma_unit = a.fused ? wide_unit() : 0;
            Py_BEGIN_ALLOW_THREADS
#if FREQKERNEL_X86
            if (fma_unit == 2)
                run_avx512(&a);
            else if (fma_unit == 1)
                run_fma(&a);
            else
#endif
            if (a.fused)
                run_fused(&a);
            else
                run_plain(&a);
            Py_END_ALLOW_THREADS
            (void)fma_unit;
            result = Py_NewRef(Py_None);
        }
    }
    PyBuffer_Release(&s);
    PyBuffer_Release(&h);
    PyBuffer_Release(&out);
    return result;
}

/* s = j 2 pi f of F frequencies as numpy's 2j * np.pi * f gives it (real part +0, imaginary
 * part 2 pi f rounded once: numpy's complex product of (f, 0) by (0, 2 pi), fused or not), and
 * whether every f is positive and finite: one pass where the numpy path takes three. */
static PyObject *frequencies(PyObject *self, PyObject *args)
{
    (void)self;
    Py_buffer f, s;
    Py_ssize_t F;
    if (!PyArg_ParseTuple(args, "y*w*n", &f, &s, &F))
        return NULL;
    PyObject *result = NULL;
    if (F < 1) {
        PyErr_SetString(PyExc_ValueError, "frequencies: sizes out of range");
    } else if (sized(&f, F, "f") && sized(&s, 2 * F, "s")) {
        const double *x = f.buf;
        double *o = s.buf;
        const double two_pi = 2.0 * 3.141592653589793; /* np.pi, doubled exactly */
        int ok = 1;
        for (Py_ssize_t i = 0; i < F; i++) {
            const double v = x[i];
            ok &= (v > 0.0) & (v < HUGE_VAL); /* NaN fails both */
            o[2 * i] = 0.0;
            o[2 * i + 1] = v * two_pi;
        }
        result = PyBool_FromLong(ok);
    }
    PyBuffer_Release(&f);
    PyBuffer_Release(&s);
    return result;
}

static PyMethodDef methods[] = {
    {"frequencies", frequencies, METH_VARARGS,
     "frequencies(f, s, F): s = 2j pi f written into s ([F] complex) from f ([F] float, Hz), "
     "as numpy computes it; True if every f is positive and finite."},
    {"response", response, METH_VARARGS,
     "response((m00, m11, m01, c00, c11, k00, k11, L_m), s, heights, out, N, F, hf, "
     "complex_h, fused): the responses of one stage at s = j w ([F] complex) for N heights "
     "(real [N], or complex [N, hf] with hf 1 or F), written into out ([N, 2, 2, F] complex); "
     "fused: numpy's complex products are fused multiply-adds."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_freqkernel",
                                    "The compiled frequency responses of one stage.", -1,
                                    methods};

PyMODINIT_FUNC PyInit__freqkernel(void) { return PyModule_Create(&module); }
