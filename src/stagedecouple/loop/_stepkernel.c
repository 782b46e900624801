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
 * The early end (need): the samples of every block from b on lie within a bound of the
 * samples of the last block (the distance of the block starts from the last one, through
 * the largest row entries); once that bound leaves an output's peak where it is (and x
 * inside the band), that output's blocks after it are not formed, each output at its own
 * tile (one_loop's early_end_setup and output_can_end). Only for a loop certified stable;
 * its metrics are those of every sample.
 *
 * Stability: rho(Phi)^M <= ||Phi^M||_inf for every M, so ||Phi^M||_inf < 1/2 for some
 * M = L 2^q (the powers the doubling forms anyway, squared further up to 2^40) proves
 * the loop stable. A loop not proven stable is flagged; the caller decides it by its
 * eigenvalues (and discards its numbers if it is unstable).
 *
 * The body is in _stepkernel_body.h, compiled for AVX-512, for AVX2 and for the baseline;
 * the widest the CPU has runs (target() names it; step_extremes can be asked for a
 * narrower one, for the tests). Plain C99 with GCC's vector extension (clang has it too)
 * and the CPython buffer protocol only (no numpy headers); the GIL is released while it runs.
 */
#include "_stepkernel.h"

#define VW 2         /* the baseline's registers: SSE2, NEON */
#define RUN_NAME stepkernel_run_base
#include "_stepkernel_body.h"

/* the unit named want (NULL: the widest this CPU runs), its name in *name; NULL if this CPU
   cannot run want. The features are those each unit is compiled for (names GCC and clang
   have known for years; the ISA levels "x86-64-v3" only from GCC 12). */
typedef int (*runner)(const struct step_args *);
static runner chosen(const char *want, const char **name)
{
#if STEPKERNEL_X86
    __builtin_cpu_init();
    const int avx2 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
    const int avx512 = avx2 && __builtin_cpu_supports("avx512f")
                       && __builtin_cpu_supports("avx512dq") && __builtin_cpu_supports("avx512bw")
                       && __builtin_cpu_supports("avx512vl");
    if ((!want || !strcmp(want, "avx512")) && avx512) {
        *name = "avx512";
        return stepkernel_run_avx512;
    }
    if ((!want || !strcmp(want, "avx2")) && avx2) {
        *name = "avx2";
        return stepkernel_run_avx2;
    }
#endif
    *name = "baseline";
    return !want || !strcmp(want, "baseline") ? stepkernel_run_base : NULL;
}

static int sized(Py_buffer *buf, Py_ssize_t items, Py_ssize_t itemsize, const char *name)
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
    const char *need = NULL, *want = NULL, *name;
    if (!PyArg_ParseTuple(args, "y*y*y*y*nnnLnddw*w*w*w*w*|zs", &phi, &gamma, &c, &delta, &N,
                          &n, &p, &K, &L, &step, &band, &hi, &lo, &xf, &last, &certain, &need,
                          &want))
        return NULL;
    PyObject *result = NULL;
    Py_buffer *all[] = {&phi, &gamma, &c, &delta, &hi, &lo, &xf, &last, &certain};
    if (N < 0 || n < 1 || n + 1 > MAX_M || p < 1 || p > MAX_P || K < 1 || L < 1 || (L & (L - 1))
        || L > 4096 || (K + L - 1) / L > INT_MAX / 64) {
        PyErr_SetString(PyExc_ValueError, "step_extremes: sizes out of range");
        goto done;
    }
    if (!sized(&phi, N * n * n, 8, "phi") || !sized(&gamma, N * n, 8, "gamma")
        || !sized(&c, N * p * n, 8, "c") || !sized(&delta, N * p, 8, "delta")
        || !sized(&hi, N * p, 8, "hi") || !sized(&lo, N * p, 8, "lo")
        || !sized(&xf, N, 8, "x_final") || !sized(&last, N, 8, "last")
        || !sized(&certain, N, 1, "certain"))
        goto done;
    if (need && (strlen(need) != (size_t)p || (need[0] != 'a' && need[0] != 'x')
                 || strspn(need + 1, "a") != (size_t)p - 1)) {
        PyErr_SetString(PyExc_ValueError, "step_extremes: need is p codes, 'a' or (first) 'x'");
        goto done;
    }
    runner run = chosen(want, &name);
    if (!run) {
        PyErr_Format(PyExc_ValueError, "step_extremes: this CPU does not run target %s", want);
        goto done;
    }
    {
        const struct step_args a = {phi.buf, gamma.buf, c.buf, delta.buf, N, n, p, L, K, step,
                                    band, need, hi.buf, lo.buf, xf.buf, last.buf, certain.buf};
        int status;
        Py_BEGIN_ALLOW_THREADS
        status = run(&a);
        Py_END_ALLOW_THREADS
        if (status) {
            PyErr_NoMemory();
            goto done;
        }
        result = Py_None;
        Py_INCREF(result);
    }
done:
    for (size_t i = 0; i < sizeof all / sizeof all[0]; i++) PyBuffer_Release(all[i]);
    return result;
}

static PyObject *target(PyObject *self, PyObject *args)
{
    (void)self;
    (void)args;
    const char *name;
    chosen(NULL, &name);
    return PyUnicode_FromString(name);
}

static PyObject *targets(PyObject *self, PyObject *args)
{
    (void)self;
    (void)args;
    return Py_BuildValue("(" STEPKERNEL_TUPLE_FORMAT ")", STEPKERNEL_UNITS);
}

static PyMethodDef methods[] = {
    {"step_extremes", step_extremes, METH_VARARGS,
     "step_extremes(phi, gamma, c, delta, N, n, p, K, L, step, band, hi, lo, x_final, last, "
     "certain[, need[, target]]): the extremes of the step test of N loops, written into the "
     "five buffers hi .. certain; need (None: every extreme exactly) lets a certified loop's "
     "test end where no later sample can change its peaks: p codes, 'a' for the peak of |y|, "
     "'x' (the first) for how far y passes the step and its settling; target names a narrower "
     "unit than target() to run instead."},
    {"target", target, METH_NOARGS,
     "target(): the unit the kernel runs with here: 'avx512', 'avx2' or 'baseline'."},
    {"targets", targets, METH_NOARGS,
     "targets(): the units this build has, narrowest first (the x86 ones with GCC or "
     "clang on x86-64 Linux)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_stepkernel",
                                    "The compiled fused step-test kernel.", -1, methods};

PyMODINIT_FUNC PyInit__stepkernel(void) { return PyModule_Create(&module); }
