/* law_newton.c: an implicit host's Newton iteration at one integration point, using the
 * consistent tangent of dlsm_law_eval_point.
 *
 * A one-bond bar: node 0 fixed, node 1 at the unknown displacement x, an RD-F cohesive bond
 * (PMMA, dlsm_law_new_from_material) between them, and an elastic bar of stiffness
 * K_BAR = 2 k_n from node 1 to an end pulled at V_END (U = V_END t). Each step solves the
 * quasi-static balance
 *     R(x) = F(x; old, dt) - K_BAR (U - x) = 0
 * by Newton, x <- x - R / (F'(x) + K_BAR), evaluating the law from the same `old` record (the
 * converged one of the previous step) and the same dt at every iteration, and keeping the new
 * record only once converged. The first iterate is the last step's velocity times dt (starting
 * at x = u_prev would start on the kink where the rate is clipped at 0). F' is DLSM_TANGENT_CONSISTENT: dF/du at that history and dt, the
 * rate (u - u_prev) / dt included, so the iteration converges quadratically in every phase.
 * A step the law flags (DLSM_LAW_POINT_RATE_JUMP past MAX_RATE_JUMP, or _PHASES_CROSSED) is
 * retried with dt * 0.8 dt_ratio, the library's suggestion with a safety factor (down to
 * DT0 / 64); the step grows back by 2x a step up to DT0.
 *
 * Printed: one line per step (time, end displacement, x, phase, iterations, the residuals
 * |R| in N), then the convergence order p = log(r_{k+1} / r_k) / log(r_k / r_{k-1}) over the
 * iterations that stay in one phase with r_{k-1} below 1 % of the peak force (the asymptotic
 * range) and r_{k+1} above 1e-12 of it (1000 times the round-off of R):
 *   orders = T order_min = P order_median = Q
 * and the total iterations with the consistent tangent, then what the same host gets with the
 * secant and the elastic stiffness (`iterations_secant = J`, or the step where it did not
 * converge):
 *   iterations_consistent = I
 * The example fails (exit 1) unless order_min >= 1.8 over at least 10 triples. */
#include "dlsm.h"
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#define KN 2.204e5        /* N/m, the PMMA lattice's k_n */
#define K_BAR (2.0 * KN)  /* N/m: stiffer than the softening slope, so no snap-back */
#define V_END 20.0        /* m/s */
#define DT0 5e-9          /* s */
#define MAX_RATE_JUMP 0.2 /* the host's limit on the rate's change in one step */
#define MAX_ITER 60
#define MAX_STEPS 4000
#define MAX_ORDERS 4096

static void check(dlsm_status st, const char *what) {
    char msg[1024];
    size_t need = 0;
    if (st == DLSM_STATUS_OK) return;
    if (dlsm_last_error_message(msg, sizeof msg, &need) != DLSM_STATUS_OK) msg[0] = '\0';
    fprintf(stderr, "law_newton: %s failed (%s): %s\n", what, dlsm_status_str(st), msg);
    exit(1);
}

static int cmp_double(const void *a, const void *b) {
    const double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static double orders[MAX_ORDERS];
static int n_orders = 0;

/* Pull the bar until the bond has been broken for 5 steps; return the total Newton
 * iterations. With `record`, print each step and collect the convergence orders (and fail on a
 * step that does not converge); without, return -(step + 1) for the first such step. */
static long run(const dlsm_law *law, int32_t tangent, double f_scale, int record) {
    dlsm_bond_state old;
    double t = 0.0, x = 0.0, v = 0.0, dt = DT0;
    long total = 0, retries = 0;
    int steps, after_break = 0;
    check(dlsm_law_state_init(&old), "dlsm_law_state_init");
    for (steps = 0; steps < MAX_STEPS && after_break < 5; ++steps) {
        const double U = V_END * (t + dt);
        const double tol = 1e-12 * f_scale;
        double r[MAX_ITER + 1];
        int32_t phase[MAX_ITER + 1];
        /* Predictor: the last step's opening velocity (the rate of the converged step). */
        double xi = x + v * dt;
        int k, converged = 0;
        dlsm_bond_state trial;
        dlsm_law_point_result res;
        res.struct_size = sizeof res;
        for (k = 0; k <= MAX_ITER; ++k) {
            check(dlsm_law_eval_point(law, &old, xi, dt, tangent, MAX_RATE_JUMP, &trial, &res),
                  "dlsm_law_eval_point");
            r[k] = res.force - K_BAR * (U - xi);
            phase[k] = res.phase;
            if (fabs(r[k]) <= tol) {
                converged = 1;
                break;
            }
            xi -= r[k] / (res.tangent + K_BAR);
        }
        if (!converged) {
            if (!record) return -(long)(steps + 1);
            fprintf(stderr, "law_newton: step %d did not converge in %d iterations\n", steps,
                    MAX_ITER);
            exit(1);
        }
        total += k;
        if (res.flags != 0 && dt > DT0 / 64.0) {
            /* Not integrated reliably: retry the step with the suggested ratio, times a
             * safety factor (the ratio brings the rate jump to its limit by a linear
             * estimate; without the factor the retries creep up to it). */
            if (record)
                printf("step %4d dt %.3e flags %d: retry with dt_ratio %.3f\n", steps, dt,
                       (int)res.flags, res.dt_ratio);
            dt *= 0.8 * res.dt_ratio;
            ++retries;
            continue;
        }
        if (record) {
            int j;
            printf("step %4d t %.4e U %.4e x %.6e phase %d iters %d |R|:", steps, t + dt, U, xi,
                   (int)res.phase, k);
            for (j = 0; j <= k; ++j) printf(" %.2e", fabs(r[j]));
            printf("\n");
            /* Orders from iterations in the converged phase and well above round-off. */
            for (j = 1; j + 1 <= k; ++j) {
                const double a = fabs(r[j - 1]), b = fabs(r[j]), c = fabs(r[j + 1]);
                if (phase[j - 1] != res.phase || phase[j] != res.phase ||
                    phase[j + 1] != res.phase)
                    continue;
                /* In the asymptotic range (a below 1 % of the peak force) and above
                 * round-off (c above 1e-12 of it, 1000 times the round-off of R). */
                if (a > 1e-2 * f_scale || c < 1e-12 * f_scale || b >= a ||
                    n_orders >= MAX_ORDERS)
                    continue;
                orders[n_orders++] = log(c / b) / log(b / a);
            }
        }
        old = trial;
        v = (xi - x) / dt;
        x = xi;
        t += dt;
        if (dt < DT0) dt = fmin(2.0 * dt, DT0);
        if (old.broken) ++after_break;
    }
    if (record) printf("retries = %ld\n", retries);
    if (!old.broken) {
        fprintf(stderr, "law_newton: the bond did not break\n");
        exit(1);
    }
    return total;
}

int main(void) {
    const dlsm_rate_params rate = {40.0, 5.0, 4.0, 0.2, 0.0};
    dlsm_law *law = NULL;
    double peak = 0.0;
    long it_consistent, it_secant, it_elastic;
    check(dlsm_law_new_from_material(DLSM_LAW_RDF, KN, 3.09e9, 75e6, 300.0, 1e-4, 0.0, 0.536,
                                     &rate, &law),
          "dlsm_law_new_from_material");
    check(dlsm_law_params(law, NULL, NULL, NULL, NULL, NULL, NULL, &peak), "dlsm_law_params");
    it_consistent = run(law, DLSM_TANGENT_CONSISTENT, peak, 1);
    it_secant = run(law, DLSM_TANGENT_SECANT, peak, 0);
    it_elastic = run(law, DLSM_TANGENT_ELASTIC, peak, 0);
    dlsm_law_free(law);
    if (n_orders < 10) {
        fprintf(stderr, "law_newton: only %d convergence orders measured\n", n_orders);
        return 1;
    }
    qsort(orders, (size_t)n_orders, sizeof orders[0], cmp_double);
    printf("orders = %d order_min = %.3f order_median = %.3f\n", n_orders, orders[0],
           orders[n_orders / 2]);
    printf("iterations_consistent = %ld\n", it_consistent);
    /* The rate-blind stiffnesses underestimate dR/dx where RD-F's rate term dominates (the
     * consistent tangent reaches tens of k_n at this dt): their iteration overshoots. */
    if (it_secant < 0)
        printf("secant: step %ld did not converge in %d iterations\n", -it_secant - 1, MAX_ITER);
    else
        printf("iterations_secant = %ld\n", it_secant);
    if (it_elastic < 0)
        printf("elastic: step %ld did not converge in %d iterations\n", -it_elastic - 1,
               MAX_ITER);
    else
        printf("iterations_elastic = %ld\n", it_elastic);
    if (!(orders[0] >= 1.8)) {
        fprintf(stderr, "law_newton: convergence is not quadratic (order %.3f)\n", orders[0]);
        return 1;
    }
    printf("law_newton: OK\n");
    return 0;
}
