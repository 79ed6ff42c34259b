/* law_bar.c: a toy explicit 1-D bar of cohesive elements using the standalone dlsm_law API.
 *
 * N masses (PMMA particle mass) on a line, linked by N-1 RD-F cohesive elements built from the
 * PMMA material inputs. Mass 0 is fixed; mass N-1 is pulled at constant velocity V until an
 * element breaks. Leapfrog as in Eqs. 9-10. Printed per V:
 *   rate_m_s = V dissipated_J = W analytic_J = A broken_work_J = B held_J = H external_J = X
 *   kinetic_J = K steps = S element = E
 * W: work done on all elements minus the energy they still hold (H = sum f u / 2, secant
 * unloading); A: single-bond dlsm_law_work_to_break(V); B: work done on the element that broke;
 * X: work of the driver; K: kinetic energy (X = W + H + K up to the step error). Then the
 * single-bond drive
 *   single_rate = r work_J = W u_break_m = U increments = K
 * du = u_ult / 20000, dt = du / r, u_k = k du (k = 1, 2, ...) from a zeroed state, trapezoid
 * work 0.5 (f_prev + f)(u - u_prev) summed up to and including the step that breaks. */
#include "dlsm.h"
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#define N 50
#define NE (N - 1)
#define N_INC 20000.0
#define MAX_STEPS 50000000L

static void check(dlsm_status st, const char *what) {
    char msg[1024];
    size_t need = 0;
    if (st == DLSM_STATUS_OK) return;
    if (dlsm_last_error_message(msg, sizeof msg, &need) != DLSM_STATUS_OK) msg[0] = '\0';
    fprintf(stderr, "law_bar: %s failed (%s): %s\n", what, dlsm_status_str(st), msg);
    exit(1);
}

/* The constant-rate single-bond drive (the same as drive() in tests/law.rs). */
static double single_drive(const dlsm_law *law, double u_ult, double rate, double *u_break,
                           long *increments) {
    const double du = u_ult / N_INC;
    const double dt = du / rate;
    dlsm_bond_state s;
    double f_prev = 0.0, u_prev = 0.0, w = 0.0;
    long k;
    check(dlsm_law_state_init(&s), "dlsm_law_state_init");
    for (k = 1; k < MAX_STEPS; ++k) {
        const double u = (double)k * du;
        double f = 0.0;
        int32_t broke = 0;
        check(dlsm_law_eval(law, &s, u, dt, &f, NULL, NULL, &s, &broke), "dlsm_law_eval");
        w += 0.5 * (f_prev + f) * (u - u_prev);
        if (broke) {
            *u_break = u;
            *increments = k;
            return w;
        }
        f_prev = f;
        u_prev = u;
    }
    fprintf(stderr, "law_bar: single bond did not break at rate %g\n", rate);
    exit(1);
}

typedef struct {
    double dissipated, held, broken_work, external, kinetic;
    long steps;
    int element;
} bar_result;

/* Pull the bar at V until an element breaks. */
static bar_result bar_run(const dlsm_law *law, double m, double kn, double V) {
    static double x[N], v[N], u[NE], u_old[NE], f[NE], f_old[NE], work[NE];
    static dlsm_bond_state s[NE], s_new[NE];
    static int32_t broke[NE];
    const double dt = 0.2 * 2.0 * sqrt(m / kn);
    bar_result res = {0.0, 0.0, 0.0, 0.0, 0.0, 0, -1};
    double x_drv_old = 0.0;
    long step;
    int i, e;
    for (i = 0; i < N; ++i) x[i] = v[i] = 0.0;
    for (e = 0; e < NE; ++e) {
        u_old[e] = f_old[e] = work[e] = 0.0;
        check(dlsm_law_state_init(&s[e]), "dlsm_law_state_init");
    }
    for (step = 0; step < MAX_STEPS; ++step) {
        for (e = 0; e < NE; ++e) u[e] = x[e + 1] - x[e];
        check(dlsm_law_eval_batch(law, NE, s, u, dt, s_new, f, NULL, broke),
              "dlsm_law_eval_batch");
        /* Work of the driver on the last element, trapezoid like the element work. */
        res.external += 0.5 * (f_old[NE - 1] + f[NE - 1]) * (x[N - 1] - x_drv_old);
        x_drv_old = x[N - 1];
        for (e = 0; e < NE; ++e) {
            work[e] += 0.5 * (f_old[e] + f[e]) * (u[e] - u_old[e]);
            u_old[e] = u[e];
            f_old[e] = f[e];
            s[e] = s_new[e];
            if (broke[e] && res.element < 0) res.element = e;
        }
        if (res.element >= 0) {
            for (e = 0; e < NE; ++e) {
                const double held = s[e].broken ? 0.0 : 0.5 * f[e] * u[e];
                res.held += held;
                res.dissipated += work[e] - held;
            }
            for (i = 1; i < N - 1; ++i) res.kinetic += 0.5 * m * v[i] * v[i];
            res.broken_work = work[res.element];
            res.steps = step;
            return res;
        }
        /* Eq. 9 then Eq. 10 for the free masses; mass 0 fixed, mass N-1 driven. */
        for (i = 1; i < N - 1; ++i) {
            v[i] += (f[i] - f[i - 1]) / m * dt;
            x[i] += v[i] * dt;
        }
        x[N - 1] = V * (double)(step + 1) * dt;
    }
    fprintf(stderr, "law_bar: no element broke at V = %g\n", V);
    exit(1);
}

int main(void) {
    const double rates[5] = {0.1, 1.0, 10.0, 40.0, 100.0};
    const double kn = 2.204e5, m = 1.18e-9;
    const dlsm_rate_params rdf = {40.0, 5.0, 4.0, 0.2, 0.0};
    dlsm_law *law = NULL;
    double u_ult = 0.0, alpha = 0.0;
    int r;
    check(dlsm_law_new_from_material(DLSM_LAW_RDF, kn, 3.09e9, 75e6, 300.0, 1e-4, 0.0, 0.536,
                                     &rdf, &law),
          "dlsm_law_new_from_material");
    check(dlsm_law_params(law, &u_ult, NULL, NULL, NULL, NULL, &alpha, NULL), "dlsm_law_params");
    printf("u_ult_m = %.6e alpha = %.5f\n", u_ult, alpha);
    for (r = 0; r < 5; ++r) {
        double analytic = 0.0;
        const bar_result b = bar_run(law, m, kn, rates[r]);
        check(dlsm_law_work_to_break(law, rates[r], &analytic), "dlsm_law_work_to_break");
        printf("rate_m_s = %g dissipated_J = %.6e analytic_J = %.6e broken_work_J = %.6e "
               "held_J = %.6e external_J = %.6e kinetic_J = %.6e steps = %ld element = %d\n",
               rates[r], b.dissipated, analytic, b.broken_work, b.held, b.external, b.kinetic,
               b.steps, b.element);
    }
    for (r = 0; r < 5; ++r) {
        double u_break = 0.0;
        long k = 0;
        const double w = single_drive(law, u_ult, rates[r], &u_break, &k);
        printf("single_rate = %g work_J = %.17g u_break_m = %.17g increments = %ld\n", rates[r], w,
               u_break, k);
    }
    dlsm_law_free(law);
    printf("law_bar: OK\n");
    return 0;
}
