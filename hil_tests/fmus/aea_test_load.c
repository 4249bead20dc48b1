/* A small co-simulation FMU for the rig's import tests (FMI 2.0 with -DAEA_FMI=2,
 * FMI 3.0 with -DAEA_FMI=3), built by hil_tests/fmu_build.py with gcc.
 *
 * An electrical load on an SSPC channel: at full supply it draws p_nominal_w,
 * resistive below (p ~ (v_supply / v_nominal_v)^2), reduced by mode_step per
 * operative mode step (the ECS mode 0..4 a partner ECS follows), with a first-order
 * lag tau_s (0: none). fail_at_s >= 0 makes doStep fail once the step reaches it.
 *
 * The FMI types and signatures are declared here (the standard's headers are not
 * installed on the build machines); they follow fmi2FunctionTypes.h and
 * fmi3FunctionTypes.h. */
#include <math.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

enum { VR_V = 0, VR_MODE = 1, VR_P = 2, VR_PNOM = 3, VR_VNOM = 4, VR_TAU = 5,
       VR_MSTEP = 6, VR_FAIL = 7, VR_STEPS = 8 };

typedef struct {
    double v, mode, p, pnom, vnom, tau, mstep, fail;
    int steps;
    void *env;
    void *logger;
} Model;

static void init_model(Model *m) {
    m->v = 0.0; m->mode = 0.0; m->p = 0.0; m->pnom = 1500.0; m->vnom = 270.0;
    m->tau = 0.0; m->mstep = 0.15; m->fail = -1.0; m->steps = 0;
}

static double *real_ref(Model *m, unsigned vr) {
    switch (vr) {
    case VR_V: return &m->v;
    case VR_MODE: return &m->mode;
    case VR_P: return &m->p;
    case VR_PNOM: return &m->pnom;
    case VR_VNOM: return &m->vnom;
    case VR_TAU: return &m->tau;
    case VR_MSTEP: return &m->mstep;
    case VR_FAIL: return &m->fail;
    default: return NULL;
    }
}

static double target_w(const Model *m) {
    double r = m->v / m->vnom;
    double k = 1.0 - m->mstep * m->mode;
    if (k < 0.0) k = 0.0;
    return m->pnom * r * r * k;
}

/* 0 OK, 3 Error */
static int step(Model *m, double t, double h) {
    if (m->fail >= 0.0 && t + h > m->fail) return 3;
    double y = target_w(m);
    if (m->tau > 0.0) m->p += (y - m->p) * (1.0 - exp(-h / m->tau));
    else m->p = y;
    m->steps += 1;
    return 0;
}

#if AEA_FMI == 2
typedef void (*Logger2)(void *, const char *, int, const char *, const char *, ...);
typedef struct {
    Logger2 logger;
    void *(*alloc)(size_t, size_t);
    void (*free)(void *);
    void (*step_finished)(void *, int);
    void *env;
} Callbacks2;

void *fmi2Instantiate(const char *name, int type, const char *guid, const char *res,
                      const Callbacks2 *cb, int visible, int logging) {
    (void)name; (void)res; (void)visible; (void)logging;
    if (type != 1 || strcmp(guid, "{aea-test-load-2}") != 0) return NULL;
    Model *m = calloc(1, sizeof(Model));
    init_model(m);
    m->env = cb->env;
    m->logger = (void *)cb->logger;
    return m;
}
void fmi2FreeInstance(void *c) { free(c); }
int fmi2SetupExperiment(void *c, int tol_def, double tol, double t0, int stop_def, double stop) {
    (void)c; (void)tol_def; (void)tol; (void)t0; (void)stop_def; (void)stop; return 0;
}
int fmi2EnterInitializationMode(void *c) { (void)c; return 0; }
int fmi2ExitInitializationMode(void *c) { Model *m = c; m->p = target_w(m); return 0; }
int fmi2Terminate(void *c) { (void)c; return 0; }
int fmi2SetReal(void *c, const unsigned *vr, size_t n, const double *v) {
    for (size_t i = 0; i < n; i++) { double *r = real_ref(c, vr[i]); if (!r) return 3; *r = v[i]; }
    return 0;
}
int fmi2GetReal(void *c, const unsigned *vr, size_t n, double *v) {
    for (size_t i = 0; i < n; i++) { double *r = real_ref(c, vr[i]); if (!r) return 3; v[i] = *r; }
    return 0;
}
int fmi2SetInteger(void *c, const unsigned *vr, size_t n, const int *v) { (void)c; (void)vr; (void)v; return n ? 3 : 0; }
int fmi2SetBoolean(void *c, const unsigned *vr, size_t n, const int *v) { (void)c; (void)vr; (void)v; return n ? 3 : 0; }
int fmi2SetString(void *c, const unsigned *vr, size_t n, const char *const *v) { (void)c; (void)vr; (void)v; return n ? 3 : 0; }
int fmi2DoStep(void *c, double t, double h, int no_set) {
    (void)no_set;
    Model *m = c;
    int s = step(m, t, h);
    if (s != 0 && m->logger)
        ((Logger2)m->logger)(m->env, "aea_test_load", 3, "logStatusError", "fail_at_s reached at t = %g s", t);
    return s;
}
#else
typedef void (*Log3)(void *, int, const char *, const char *);

void *fmi3InstantiateCoSimulation(const char *name, const char *token, const char *res,
                                  bool visible, bool logging, bool event_mode, bool early,
                                  const unsigned *req, size_t nreq, void *env, Log3 log,
                                  void *intermediate) {
    (void)name; (void)res; (void)visible; (void)logging; (void)event_mode; (void)early;
    (void)req; (void)nreq; (void)intermediate;
    if (strcmp(token, "{aea-test-load-3}") != 0) return NULL;
    Model *m = calloc(1, sizeof(Model));
    init_model(m);
    m->env = env;
    m->logger = (void *)log;
    return m;
}
void fmi3FreeInstance(void *c) { free(c); }
int fmi3EnterInitializationMode(void *c, bool tol_def, double tol, double t0, bool stop_def, double stop) {
    (void)c; (void)tol_def; (void)tol; (void)t0; (void)stop_def; (void)stop; return 0;
}
int fmi3ExitInitializationMode(void *c) { Model *m = c; m->p = target_w(m); return 0; }
int fmi3Terminate(void *c) { (void)c; return 0; }
int fmi3SetFloat64(void *c, const unsigned *vr, size_t n, const double *v, size_t nv) {
    if (nv != n) return 3;
    for (size_t i = 0; i < n; i++) { double *r = real_ref(c, vr[i]); if (!r) return 3; *r = v[i]; }
    return 0;
}
int fmi3GetFloat64(void *c, const unsigned *vr, size_t n, double *v, size_t nv) {
    if (nv != n) return 3;
    for (size_t i = 0; i < n; i++) { double *r = real_ref(c, vr[i]); if (!r) return 3; v[i] = *r; }
    return 0;
}
int fmi3SetInt32(void *c, const unsigned *vr, size_t n, const int *v, size_t nv) { (void)c; (void)vr; (void)v; (void)nv; return n ? 3 : 0; }
int fmi3SetBoolean(void *c, const unsigned *vr, size_t n, const bool *v, size_t nv) { (void)c; (void)vr; (void)v; (void)nv; return n ? 3 : 0; }
int fmi3SetString(void *c, const unsigned *vr, size_t n, const char *const *v, size_t nv) { (void)c; (void)vr; (void)v; (void)nv; return n ? 3 : 0; }
int fmi3DoStep(void *c, double t, double h, bool no_set, bool *event, bool *terminate,
               bool *early, double *last) {
    (void)no_set;
    Model *m = c;
    *event = false; *terminate = false; *early = false; *last = t + h;
    int s = step(m, t, h);
    if (s != 0 && m->logger)
        ((Log3)m->logger)(m->env, 3, "logStatusError", "fail_at_s reached");
    return s;
}
#endif
