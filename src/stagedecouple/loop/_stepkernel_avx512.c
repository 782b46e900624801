/* The step-test kernel for AVX-512 (F, DQ, BW, VL) and FMA: vectors of 8 doubles. */
#include "_stepkernel.h"

#if STEPKERNEL_X86
#if defined(__clang__)
#pragma clang attribute push(__attribute__((target("avx512f,avx512dq,avx512bw,avx512vl,avx2,fma"))), apply_to = function)
#else
#pragma GCC target("avx512f,avx512dq,avx512bw,avx512vl,avx2,fma")
#endif
#define VW 8
#define RUN_NAME stepkernel_run_avx512
#include "_stepkernel_body.h"
#if defined(__clang__)
#pragma clang attribute pop
#endif
#else
typedef int stepkernel_avx512_unused; /* not x86-64 GCC or clang: the baseline runs */
#endif
