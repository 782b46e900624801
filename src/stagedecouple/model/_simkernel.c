/* The sample loop of stagedecouple.model.simulation, compiled.
 *
 * For each of N sampled systems x[k+1] = A x[k] + B u[k], y[k] = C x[k] + D u[k], x[0] = 0,
 * the outputs y[0 .. K-1]: the very loop over the samples, in C, several systems side by
 * side in the lanes of a vector (_simkernel_body.h). The numpy path of simulation.py sums in
 * another order (blocks of samples); this is the sample loop's arithmetic, to the rounding
 * of the fused multiply-adds of the AVX2 unit. Compiled for the baseline (2 lanes) and, with
 * GCC or clang on x86-64 Linux, for AVX2 and FMA (4 lanes), the widest the CPU runs chosen at run
 * time. Plain C99 with GCC's vector extension and the CPython buffer protocol (no numpy
 * headers); the GIL is released while it runs.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stdlib.h>
#include <string.h>

#if defined(__GNUC__) && defined(__x86_64__) && defined(__linux__)  /* GCC and clang */
#define SIMKERNEL_X86 1
#else
#define SIMKERNEL_X86 0
#endif

struct sim_args {
    const double *a, *b, *c, *d, *u; /* [N, n, n], [N, n, m], [N, p, n], [N, p, m], [N, m, K] */
    double *y;                        /* [N, p, K] */
    Py_ssize_t N, K;
    int n, m, p;
};

#define CHUNK 256 /* samples whose inputs and outputs are gathered at once, lanes side by side */

#define VW 2
#define SIM_VEC vec2
#define SIM_ROWS rows_base
#define SIM_TILE tile_base
#define SIM_GROUPS groups_base
#define SIM_NAME simulate_base
#include "_simkernel_body.h"
#undef VW
#undef SIM_NAME

#if SIMKERNEL_X86
#if defined(__clang__)  /* clang ignores GCC's target pragma: an attribute region instead */
#pragma clang attribute push(__attribute__((target("avx2,fma"))), apply_to = function)
#else
#pragma GCC push_options
#pragma GCC target("avx2,fma")
#endif
#define VW 4
#define SIM_VEC vec4
#define SIM_ROWS rows_avx2
#define SIM_TILE tile_avx2
#define SIM_GROUPS groups_avx2
#define SIM_NAME simulate_avx2
#include "_simkernel_body.h"
#undef VW
#undef SIM_NAME
#if defined(__clang__)
#pragma clang attribute pop
#else
#pragma GCC pop_options
#endif
#endif

/* 1 if the AVX2 unit runs here (and was built) */
static int avx2(void)
{
#if SIMKERNEL_X86
    __builtin_cpu_init();
    return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
#else
    return 0;
#endif
}

/* run the unit named want ("baseline", "avx2"; NULL: the widest here); 0, -1 out of memory,
   -2 if this CPU does not run want */
static int run(const struct sim_args *a, const char *want)
{
    const int wide = avx2() && (!want || !strcmp(want, "avx2"));
    if (!wide && want && strcmp(want, "baseline")) return -2;
    const size_t n = (size_t)a->n, m = (size_t)a->m, p = (size_t)a->p;
    const size_t vectors = 2 * ((n + p) * (n + m) + 2 * (n + m + p) + CHUNK * (m + p));
    void *work = NULL;
    if (posix_memalign(&work, 64, (vectors ? vectors : 1) * 4 * sizeof(double))) return -1;
#if SIMKERNEL_X86
    if (wide)
        simulate_avx2(a, work);
    else
#endif
        simulate_base(a, work);
    free(work);
    return 0;
}

static int sized(Py_buffer *buf, Py_ssize_t items, const char *name)
{
    if (buf->itemsize != 8 || buf->len != items * 8) {
        PyErr_Format(PyExc_ValueError, "simulate: %s has %zd bytes, expected %zd", name,
                     buf->len, items * 8);
        return 0;
    }
    return 1;
}

static PyObject *simulate(PyObject *self, PyObject *args)
{
    (void)self;
    Py_buffer a, b, c, d, u, y;
    Py_ssize_t N, n, m, p, K;
    const char *want = NULL;
    if (!PyArg_ParseTuple(args, "y*y*y*y*y*w*nnnnn|s", &a, &b, &c, &d, &u, &y, &N, &n, &m,
                          &p, &K, &want))
        return NULL;
    PyObject *result = NULL;
    if (N < 0 || n < 0 || m < 0 || p < 0 || K < 0 || n > 4096 || m > 4096 || p > 4096) {
        PyErr_SetString(PyExc_ValueError, "simulate: sizes out of range");
    } else if (sized(&a, N * n * n, "a") && sized(&b, N * n * m, "b")
               && sized(&c, N * p * n, "c") && sized(&d, N * p * m, "d")
               && sized(&u, N * m * K, "u") && sized(&y, N * p * K, "y")) {
        const struct sim_args s = {a.buf, b.buf, c.buf, d.buf, u.buf, y.buf, N, K,
                                   (int)n, (int)m, (int)p};
        int status;
        Py_BEGIN_ALLOW_THREADS
        status = run(&s, want);
        Py_END_ALLOW_THREADS
        if (status == -1)
            PyErr_NoMemory();
        else if (status == -2)
            PyErr_Format(PyExc_ValueError, "simulate: this CPU does not run target %s", want);
        else
            result = Py_NewRef(Py_None);
    }
    Py_buffer *all[] = {&a, &b, &c, &d, &u, &y};
    for (size_t i = 0; i < sizeof all / sizeof all[0]; i++) PyBuffer_Release(all[i]);
    return result;
}

static PyObject *target(PyObject *self, PyObject *args)
{
    (void)self;
    (void)args;
    return PyUnicode_FromString(avx2() ? "avx2" : "baseline");
}

static PyMethodDef methods[] = {
    {"simulate", simulate, METH_VARARGS,
     "simulate(a, b, c, d, u, y, N, n, m, p, K[, target]): the outputs of N sampled systems "
     "from rest, written into y ([N, p, K] doubles), by the loop over the samples; target "
     "('baseline', 'avx2') names a narrower unit than target() to run instead."},
    {"target", target, METH_NOARGS,
     "target(): the unit that runs here: 'avx2' or 'baseline'."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {PyModuleDef_HEAD_INIT, "_simkernel",
                                    "The compiled sample loop of sampled systems.", -1,
                                    methods};

PyMODINIT_FUNC PyInit__simkernel(void) { return PyModule_Create(&module); }
