/* Block functions (codesign.codegen.simd): CS_LANES poses a call, each work variable of a
   stretch a local of its loop over the lanes. Vectorised here whatever the library's flags
   (GCC: -O1 with the loop vectoriser, which -O3 adds to at four times the compile time for
   the same speed; no FP-trap semantics, so the loops' selects vectorise; no contraction into
   FMA: each lane's value is the scalar code's IEEE result bit for bit), for the vector unit of
   the machine that compiles it (@TARGET_NOTE@; the target is part of the cache key). */
#include <math.h>
#define CS_LANES @LANES@
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC optimize ("O1", "tree-loop-vectorize", "no-trapping-math", "fp-contract=off")
@TARGET@
#define CS_SIMD _Pragma("GCC ivdep")
#elif defined(__clang__)
#pragma clang fp contract(off)
#define CS_SIMD _Pragma("clang loop vectorize(enable)")
#else
#define CS_SIMD
#endif

/* One thread's rows: `rows` rows of CS_LANES doubles, 64-byte aligned (zeroed). */
static double* cs_lanes_alloc(long long rows) {
  size_t bytes = ((size_t)(rows + 1) * CS_LANES * sizeof(double) + 63) / 64 * 64;
  double* p = aligned_alloc(64, bytes);
  if (p) memset(p, 0, bytes);
  return p;
}
