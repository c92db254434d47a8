/* The sample metric driver of `codesign codegen` (standalone: no Python needed). */
static int cmp_double(const void* a, const void* b) {
  double x = *(const double*)a, y = *(const double*)b;
  return (x > y) - (x < y);
}

/* Median and mean over the n poses of the maximal reflected mass (kg), and their gradients
   with respect to the design vector p (the median's gradient is that of its middle pose(s)). */
long long codesign_metric(const double* Q, long long n, const double* p, double* median,
                          double* grad_median, double* mean, double* grad_mean) {
  const casadi_int nq = pose_data_sparsity_in(0)[0];   /* joints: rows of Q */
  const casadi_int ny = pose_data_sparsity_out(0)[0];
  const casadi_int nc = coef_jac_sparsity_out(0)[0];
  const casadi_int np_ = coef_jac_sparsity_in(0)[0];
  if (n < 1) return -1;
  double* c = malloc(sizeof(double) * nc);
  double* dc = malloc(sizeof(double) * nc * np_);       /* column-major nc x np */
  double* m = malloc(sizeof(double) * n);
  double* y = malloc(sizeof(double) * ny);
  double* gc_mean = calloc(nc, sizeof(double));
  double* dm = malloc(sizeof(double) * nc);
  double* dmrm = malloc(sizeof(double) * nc);
  double mv, mrmv;
  cs_work_t kc = cs_work_alloc(coef_jac_work), kd = cs_work_alloc(pose_data_work),
            kg = cs_work_alloc(pose_mass_grad_work);
  kc.arg[0] = p; kc.res[0] = c; kc.res[1] = dc;
  coef_jac(kc.arg, kc.res, kc.iw, kc.w, 0);
  double sum = 0.0;
  for (long long i = 0; i < n; ++i) {
    kd.arg[0] = Q + nq * i; kd.res[0] = y;
    pose_data(kd.arg, kd.res, kd.iw, kd.w, 0);
    kg.arg[0] = y; kg.arg[1] = c; kg.res[0] = &mv; kg.res[1] = &mrmv; kg.res[2] = dm; kg.res[3] = dmrm;
    pose_mass_grad(kg.arg, kg.res, kg.iw, kg.w, 0);
    m[i] = mv; sum += mv;
    for (casadi_int j = 0; j < nc; ++j) gc_mean[j] += dm[j] / (double)n;
  }
  *mean = sum / (double)n;
  double* sorted = malloc(sizeof(double) * n);
  memcpy(sorted, m, sizeof(double) * n);
  qsort(sorted, n, sizeof(double), cmp_double);
  double lo = sorted[(n - 1) / 2], hi = sorted[n / 2];
  *median = 0.5 * (lo + hi);
  double* gc_med = calloc(nc, sizeof(double));
  int found_lo = 0, found_hi = 0;
  for (long long i = 0; i < n && !(found_lo && found_hi); ++i) {
    double wgt = 0.0;
    if (!found_lo && m[i] == lo) { wgt += 0.5; found_lo = 1; }
    if (!found_hi && m[i] == hi && (lo != hi || wgt == 0.0 || n % 2 == 1)) { wgt += 0.5; found_hi = 1; }
    if (wgt == 0.0) continue;
    kd.arg[0] = Q + nq * i; kd.res[0] = y;
    pose_data(kd.arg, kd.res, kd.iw, kd.w, 0);
    kg.arg[0] = y; kg.arg[1] = c; kg.res[0] = &mv; kg.res[1] = &mrmv; kg.res[2] = dm; kg.res[3] = dmrm;
    pose_mass_grad(kg.arg, kg.res, kg.iw, kg.w, 0);
    for (casadi_int j = 0; j < nc; ++j) gc_med[j] += wgt * dm[j];
  }
  for (casadi_int k = 0; k < np_; ++k) {
    double gm = 0.0, ga = 0.0;
    for (casadi_int j = 0; j < nc; ++j) { gm += gc_med[j] * dc[j + nc * k]; ga += gc_mean[j] * dc[j + nc * k]; }
    if (grad_median) grad_median[k] = gm;
    if (grad_mean) grad_mean[k] = ga;
  }
  free(c); free(dc); free(m); free(y); free(gc_mean); free(gc_med); free(dm); free(dmrm); free(sorted);
  cs_work_free(kc); cs_work_free(kd); cs_work_free(kg);
  return n;
}
