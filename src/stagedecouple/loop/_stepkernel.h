/* What the units of the compiled step-test kernel share: sizes, the arguments, the entry points.
 *
 * The kernel body (_stepkernel_body.h) is compiled three times: for AVX-512
 * (_stepkernel_avx512.c), for AVX2 and FMA (_stepkernel_avx2.c) and for the
 * baseline of the compiler's target (_stepkernel.c, which also chooses among them at run
 * time). The two x86 units are GCC or clang on x86-64 Linux only (GCC's target pragma,
 * clang's attribute region: clang ignores the pragma); elsewhere they compile to nothing
 * and the baseline runs.
 */
#ifndef STAGEDECOUPLE_STEPKERNEL_H
#define STAGEDECOUPLE_STEPKERNEL_H

#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <limits.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#define MAX_M 40     /* states + 1 */
#define MAX_P 16     /* outputs (more than 8: in groups of the tile code, MAX_K at a time) */
#define MAX_MP 40    /* MAX_M rounded up to every VW (2, 4, 8) */

#if defined(__GNUC__) && defined(__x86_64__) && defined(__linux__)  /* GCC and clang */
#define STEPKERNEL_X86 1
#else
#define STEPKERNEL_X86 0
#endif

/* the units this build has: "baseline" always, "avx2" and "avx512" with STEPKERNEL_X86 */
#if STEPKERNEL_X86
#define STEPKERNEL_UNITS "baseline", "avx2", "avx512"
#define STEPKERNEL_TUPLE_FORMAT "sss"
#else
#define STEPKERNEL_UNITS "baseline"
#define STEPKERNEL_TUPLE_FORMAT "s"
#endif

/* the step test of N loops x[k+1] = phi x[k] + gamma, y[k] = c x[k] + delta over K samples in
   blocks of L, and where its five results go (p outputs; step and band: the settling test) */
struct step_args {
    const double *phi, *gamma, *c, *delta;
    Py_ssize_t N, n, p, L;
    long long K;
    double step, band;
    const char *need; /* p codes, or NULL: what may end the test early (step_extremes) */
    double *hi, *lo, *x_final;
    long long *last;
    unsigned char *certain;
};

int stepkernel_run_base(const struct step_args *a);
#if STEPKERNEL_X86
int stepkernel_run_avx2(const struct step_args *a);
int stepkernel_run_avx512(const struct step_args *a);
#endif

#endif
