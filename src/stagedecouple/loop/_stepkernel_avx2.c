/* The step-test kernel for AVX2 and FMA: vectors of 4 doubles. */
#include "_stepkernel.h"

#if STEPKERNEL_X86
#if defined(__clang__)
#pragma clang attribute push(__attribute__((target("avx2,fma"))), apply_to = function)
#else
#pragma GCC target("avx2,fma")
#endif
#define VW 4
#define RUN_NAME stepkernel_run_avx2
#include "_stepkernel_body.h"
#if defined(__clang__)
#pragma clang attribute pop
#endif
#else
typedef int stepkernel_avx2_unused; /* not x86-64 GCC or clang: the baseline runs */
#endif
