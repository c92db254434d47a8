/* Smooth lower quantiles of the rows of a matrix: the root search of
   codesign.metric.smoothing.smooth_quantile_rows (its reference, in numpy), step for step, in C.
   A row's t solves sum_k K((t - y_k) / h) = share * n, K the quintic smoothstep CDF on [-1, 1];
   its gradient is G_k = K'((t - y_k) / h) / sum_j K'((t - y_j) / h). The NLP's task rows need
   one per row per design: in numpy the search's some ten rounds of array operations cost about
   1 ms for 24 rows of 32 task poses, here some microseconds. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

static int cs_q_cmp(const void* a, const void* b) {
  double x = *(const double*)a, y = *(const double*)b;
  return (x > y) - (x < y);
}

/* count of sorted s[0..n) strictly below v (bisect_left) and at most v (bisect_right) */
static long long cs_q_left(const double* s, long long n, double v) {
  long long lo = 0, hi = n;
  while (lo < hi) { long long m = (lo + hi) / 2; if (s[m] < v) lo = m + 1; else hi = m; }
  return lo;
}
static long long cs_q_right(const double* s, long long n, double v) {
  long long lo = 0, hi = n;
  while (lo < hi) { long long m = (lo + hi) / 2; if (s[m] <= v) lo = m + 1; else hi = m; }
  return lo;
}

/* np.quantile's 'linear' method at share on the sorted row s (smoothing._linear_quantile) */
static double cs_q_linear(const double* s, long long n, double share) {
  double vi = (double)(n - 1) * share;
  if (vi >= (double)(n - 1)) return s[n - 1];
  long long j = (long long)floor(vi);
  double g = vi - (double)j, a = s[j], b = s[j + 1], diff = b - a;
  return g >= 0.5 ? b - diff * (1 - g) : a + diff * g;
}

/* Y: R rows of n values (row-major); t: R roots; G: R x n gradients. Rows whose weights all
   vanish (the root an interval: values h apart on both sides) get G = 0 and their index in
   flat[]; the return value is their number (the caller takes the one-row path for them).
   Returns -1 if a work buffer cannot be allocated. */
long long cs_smooth_quantile_rows(const double* Y, long long R, long long n, double share, double h,
                                  double* t_out, double* G, long long* flat) {
  double* s = malloc(sizeof(double) * (size_t)(n > 0 ? n : 1));
  if (!s) return -1;
  const double target = share * (double)n, tol = 1e-13 * (double)n;
  long long nflat = 0;
  for (long long r = 0; r < R; ++r) {
    const double* y = Y + r * n;
    memcpy(s, y, sizeof(double) * (size_t)n);
    qsort(s, (size_t)n, sizeof(double), cs_q_cmp);
    double lo = s[0] - h, hi = s[n - 1] + h;
    double t = cs_q_linear(s, n, share);
    if (!(lo < t && t < hi)) t = 0.5 * (lo + hi);
    /* steps while no value lies within h of t: every K is 0 or 1, the step the bracket's middle */
    int done = 0, k = 0, left;
    for (k = 0; k < 200; ++k) {
      long long below = cs_q_left(s, n, t - 2.0 * h), end = cs_q_right(s, n, t + 2.0 * h);
      int inside = 0;
      for (long long i = below; i < end; ++i) {
        double u = (t - s[i]) / h;
        if (-1.0 < u && u < 1.0) { inside = 1; break; }
        below += u >= 1.0;
      }
      if (inside) break;
      double f = (double)below - target;
      if (fabs(f) < tol) { done = 1; break; }
      if (f > 0) hi = t; else lo = t;
      t = 0.5 * (lo + hi);
      if (hi - lo < 1e-15 * fmax(1.0, fabs(t))) { done = 1; ++k; break; }
    }
    left = done || k >= 200 ? 0 : 200 - k;
    /* Newton steps kept inside the shrinking bracket (bisection where Newton would leave it) */
    while (left > 0) {
      double f = -target, d = 0.0;
      for (long long i = 0; i < n; ++i) {
        double x = fmin(fmax((t - y[i]) / h, -1.0), 1.0);
        double x2 = x * x;
        f += 0.5 + x * (15.0 - 10.0 * x2 + 3.0 * (x2 * x2)) / 16.0;
        d += 15.0 / 16.0 * (1.0 - x2) * (1.0 - x2);
      }
      if (fabs(f) < tol) break;
      if (f > 0) hi = t; else lo = t;
      d /= h;
      double mid = 0.5 * (lo + hi);
      double step = d > 0 ? t - f / d : mid;
      t = lo < step && step < hi ? step : mid;
      --left;
      if (hi - lo < 1e-15 * fmax(1.0, fabs(t))) break;
    }
    t_out[r] = t;
    double* g = G + r * n, sum = 0.0;
    for (long long i = 0; i < n; ++i) {
      double u = (t - y[i]) / h;
      g[i] = fabs(u) < 1.0 ? 15.0 / 16.0 * (1.0 - u * u) * (1.0 - u * u) : 0.0;
      sum += g[i];
    }
    if (sum > 0) {
      for (long long i = 0; i < n; ++i) g[i] /= sum;
    } else {
      for (long long i = 0; i < n; ++i) g[i] = 0.0;
      flat[nflat++] = r;
    }
  }
  free(s);
  return nflat;
}
