/* The step-test kernel for AVX2 and FMA: vectors of 4 doubles. */
#include "_stepkernel.h"

#if STEPKERNEL_X86
#pragma GCC target("avx2,fma")
#define VW 4
#define RUN_NAME stepkernel_run_avx2
#include "_stepkernel_body.h"
#else
typedef int stepkernel_avx2_unused; /* not x86-64 GCC: the baseline runs */
#endif
