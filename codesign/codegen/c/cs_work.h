/* Work buffers of one CasADi-generated function: allocated once per thread and reused for
   every call, sized by the function's own _work() query (+1: CasADi may report 0). */
typedef int (*cs_work_query)(casadi_int*, casadi_int*, casadi_int*, casadi_int*);

typedef struct {
  const casadi_real** arg;
  casadi_real** res;
  casadi_int* iw;
  casadi_real* w;
} cs_work_t;

static cs_work_t cs_work_alloc(cs_work_query query) {
  casadi_int n_arg, n_res, n_iw, n_w;
  query(&n_arg, &n_res, &n_iw, &n_w);
  cs_work_t k;
  k.arg = malloc(sizeof(casadi_real*) * (n_arg + 1));
  k.res = malloc(sizeof(casadi_real*) * (n_res + 1));
  k.iw = malloc(sizeof(casadi_int) * (n_iw + 1));
  k.w = malloc(sizeof(casadi_real) * (n_w + 1));
  return k;
}

static void cs_work_free(cs_work_t k) {
  free(k.arg); free(k.res); free(k.iw); free(k.w);
}
