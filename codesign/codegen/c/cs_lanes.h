/* Block functions (codesign.codegen.simd): CS_LANES poses a call, each work variable a row of
   CS_LANES doubles. Optimised for the vector unit here whatever the library's flags (-O3, no
   FP-trap semantics: the loops then vectorise; no contraction into FMA: each lane's value is the
   scalar code's IEEE result bit for bit), and on x86-64 also compiled for AVX2, taken when the
   CPU has it (__builtin_cpu_supports). */
#include <math.h>
#define CS_LANES @LANES@
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC optimize ("O3", "no-trapping-math", "fp-contract=off")
#define CS_SIMD _Pragma("GCC ivdep")
#elif defined(__clang__)
#pragma clang fp contract(off)
#define CS_SIMD _Pragma("clang loop vectorize(enable)")
#else
#define CS_SIMD
#endif
#if (defined(__GNUC__) || defined(__clang__)) && defined(__x86_64__)
#define CS_X86_AVX2 1
#define CS_AVX2 __attribute__((target("avx2")))
#else
#define CS_X86_AVX2 0
#endif

typedef void (*cs_blk_t)(const double* restrict, const double* restrict, const double* restrict, double* restrict,
                         double* restrict);

/* One thread's rows: `rows` rows of CS_LANES doubles, 64-byte aligned (zeroed). */
static double* cs_lanes_alloc(long long rows) {
  size_t bytes = ((size_t)(rows + 1) * CS_LANES * sizeof(double) + 63) / 64 * 64;
  double* p = aligned_alloc(64, bytes);
  if (p) memset(p, 0, bytes);
  return p;
}
