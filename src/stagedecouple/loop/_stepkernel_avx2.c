/* The step-test kernel for AVX2 and FMA (x86-64-v3): vectors of 4 doubles. */
#include "_stepkernel.h"

#if STEPKERNEL_X86
#pragma GCC target("arch=x86-64-v3")
#define VW 4
#define RUN_NAME stepkernel_run_avx2
#include "_stepkernel_body.h"
#else
typedef int stepkernel_avx2_unused; /* not x86-64 GCC: the baseline runs */
#endif
