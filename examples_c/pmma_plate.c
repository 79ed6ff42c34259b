/* pmma_plate.c: one load of the paper's PMMA strip test through the C API, twice: stage by
 * stage with the lattice functions (what a host that drives the run itself would do), then in
 * one call with dlsm_pmma_run. Both follow the same recipe, so their crack speeds agree (within
 * a few per cent, below).
 *
 * The scene at a small resolution: RD-F, Delta = 0.04e-3 m on an 8e-3 x 4e-3 m plate, one
 * layer at d = 1e-4 m (80 x 40 particles), a 1e-3 m edge crack. The stored energy per unit
 * crack area is W = 2 E Delta^2 / h = 2472 N/m (Eq. 17), the paper's second load (its
 * Delta = 0.08e-3 m on a 16e-3 m plate); the paper's Delta on this half-height plate would
 * strain it past the failure strain. The strain-fit and damaged-shear rules of `dlsm pmma`
 * (DLSM_FIT_WEIGHT_ULTIMATE, DLSM_DAMAGED_SHEAR_OFF). Time step 0.9 x critical, speed window
 * 2e-3 .. 7e-3 m, at most 100e-6 s simulated (the crack runs at about 430 m/s here and
 * reaches the far edge after about 16e-6 s).
 *
 * By hand: dlsm_pmma_build -> fracture off -> static solve (tol 1e-8, 50000 iterations) ->
 * dt = 0.9 x critical -> fracture on -> steps in blocks of 10; after each block the new broken
 * bonds are read (the broken-bond log from the first unread record on), the tip is the largest midpoint x of those within d/4 of
 * the crack plane (starting at the crack length), and (t, tip) is recorded when it advances.
 * Stops when the tip passes the last column less 1.5 d, when it has not advanced for 20e-6 s
 * (arrest), or after 100e-6 s. The speed is the least-squares slope of tip against t over the
 * samples with the tip in the window. Printed:
 *   particles = <n> bonds = <n> y_mid_m = <y> dt_s = <dt>
 *   static_iterations = <n> residual = <r> steps = <n> samples = <n> tip_mm = <final tip>
 *     v_c_m_s = <speed by hand>
 *   stored_J = <strain energy after the static stage> created_J = <dlsm_lattice_energy_created>
 *     created_pct = <100 created / stored>
 *   v_run_m_s = <speed of dlsm_pmma_run> status = <ok|unstable|runaway|timeout|short>
 *     run_steps = <n> final_tip_mm = <x> v_exp_m_s = <Eq. 1> w_eq17_N_m = <W>
 *     energy_error_pct = <x> arrested = <0|1>
 *   negative_dissipation_pct = <x> energy_created_pct = <x> g_lattice_N_m = <x>
 *     split_length_mm = <x>   (fields of the result's version 2)
 *   rel_diff = <|v_c - v_run| / v_run>
 * after "check refusals: ok" (an elastic law, a bad dlsm_pmma_breakable, dlsm_pmma_precrack,
 * dlsm_fit_weight, dlsm_damaged_shear or dlsm_pmma_rate_window (or a rate window of 0 or NaN
 * seconds) and a wrong struct_size are refused, outputs untouched;
 * a result of version 1's size is filled up to `status` only).
 * and "pmma_plate: OK" when both speeds are finite, positive and within 5 % of each other,
 * dlsm_pmma_run ended with status ok, and the energy created (the negative shear springs that
 * DLSM_DAMAGED_SHEAR_OFF drops) is >= 0 and below 10 % of the stored energy. The two speeds
 * may differ by a few per cent: their static stages agree only to the solver's tolerance
 * (dlsm_pmma_run solves at a reference load and scales the field), and the crack's path
 * amplifies such differences, most at the lowest load, where the crack runs slowest: here
 * 0.3 %; at the paper's lowest load (Delta = 0.03e-3 m on this plate, W = 1390 N/m) 6.2 %
 * with the default fit rule (2.8 % with DLSM_FIT_UPDATE_FREEZE, the earlier default). */
#include "dlsm.h"
#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define BLOCK 10

/* On failure: print the status and the thread's last error message, and say so. */
static int failed(dlsm_status st, const char *what) {
    char msg[1024];
    size_t need = 0;
    if (st == DLSM_STATUS_OK) return 0;
    if (dlsm_last_error_message(msg, sizeof msg, &need) != DLSM_STATUS_OK) msg[0] = '\0';
    fprintf(stderr, "pmma_plate: %s failed (%s): %s\n", what, dlsm_status_str(st), msg);
    return 1;
}

#define CHECK(call)                           \
    do {                                      \
        if (failed((call), #call)) goto fail; \
    } while (0)

static const char *pmma_status_name(int32_t s) {
    switch (s) {
    case DLSM_PMMA_STATUS_OK: return "ok";
    case DLSM_PMMA_STATUS_UNSTABLE: return "unstable";
    case DLSM_PMMA_STATUS_RUNAWAY: return "runaway";
    case DLSM_PMMA_STATUS_TIMEOUT: return "timeout";
    case DLSM_PMMA_STATUS_SHORT: return "short";
    default: return "unknown";
    }
}

/* Least-squares slope of tip against t over the samples with a <= tip <= b; NAN with fewer
 * than 3 such samples. */
static double fit_speed(const double *t, const double *tip, size_t n, double a, double b) {
    double mt = 0.0, mx = 0.0, sxx = 0.0, sxy = 0.0;
    size_t i, k = 0;
    for (i = 0; i < n; i++)
        if (tip[i] >= a && tip[i] <= b) {
            mt += t[i];
            mx += tip[i];
            k++;
        }
    if (k < 3) return NAN;
    mt /= (double)k;
    mx /= (double)k;
    for (i = 0; i < n; i++)
        if (tip[i] >= a && tip[i] <= b) {
            sxx += (t[i] - mt) * (t[i] - mt);
            sxy += (t[i] - mt) * (tip[i] - mx);
        }
    return sxx > 0.0 ? sxy / sxx : NAN;
}

int main(void) {
    const double d = 1e-4, delta = 0.04e-3;
    const double length = 8e-3, height = 4e-3, crack = 1e-3;
    const double win_a = 2e-3, win_b = 7e-3, max_time = 100e-6, arrest_time = 20e-6;
    const double dt_fraction = 0.9;
    dlsm_pmma_config *cfg = NULL;
    dlsm_lattice *lat = NULL;
    double *pos = NULL, *ts = NULL, *tips = NULL;
    dlsm_broken_bond *chunk = NULL;
    dlsm_pmma_result res;
    size_t n_particles = 0, n_bonds = 0, iterations = 0, n_samples = 0, cap = 0, i;
    size_t n_read = 0, pending = 0, chunk_cap = 0, needed = 0;
    uint64_t steps = 0;
    double y_mid = 0.0, residual = 0.0, dt_crit = 0.0, dt = 0.0, x_max = -INFINITY;
    double x_end, tip = crack, t = 0.0, last_advance_t = 0.0, v_c, v_run, rel_diff;
    double stored = 0.0, created = -1.0;
    char msg[1024];
    size_t need = 0;
    int ok = 1;

    /* Refusals first: an elastic law never breaks; a bad enum; a result of another size. */
    if (dlsm_pmma_config_new(DLSM_LAW_ELASTIC, delta, &cfg) != DLSM_STATUS_INVALID_ARGUMENT ||
        cfg != NULL) {
        fprintf(stderr, "pmma_plate: an elastic law was not refused\n");
        goto fail;
    }
    CHECK(dlsm_pmma_config_new(DLSM_LAW_RDF, delta, &cfg));
    if (dlsm_pmma_config_set_breakable(cfg, 3) != DLSM_STATUS_INVALID_ARGUMENT) {
        fprintf(stderr, "pmma_plate: breakable = 3 was not refused\n");
        goto fail;
    }
    if (dlsm_pmma_config_set_precrack(cfg, 2) != DLSM_STATUS_INVALID_ARGUMENT) {
        fprintf(stderr, "pmma_plate: precrack = 2 was not refused\n");
        goto fail;
    }
    if (dlsm_pmma_config_set_fit_weight(cfg, 3) != DLSM_STATUS_INVALID_ARGUMENT ||
        dlsm_pmma_config_set_damaged_shear(cfg, 3) != DLSM_STATUS_INVALID_ARGUMENT) {
        fprintf(stderr, "pmma_plate: fit weight 3 or damaged shear 3 was not refused\n");
        goto fail;
    }
    if (dlsm_pmma_config_set_energy_payback(cfg, 2) != DLSM_STATUS_INVALID_ARGUMENT) {
        fprintf(stderr, "pmma_plate: energy payback 2 was not refused\n");
        goto fail;
    }
    if (dlsm_pmma_config_set_rate_window(cfg, 3, 1e-7) != DLSM_STATUS_INVALID_ARGUMENT ||
        dlsm_pmma_config_set_rate_window(cfg, DLSM_PMMA_RATE_WINDOW_SECONDS, 0.0) !=
            DLSM_STATUS_INVALID_ARGUMENT ||
        dlsm_pmma_config_set_rate_window(cfg, DLSM_PMMA_RATE_WINDOW_SECONDS, NAN) !=
            DLSM_STATUS_INVALID_ARGUMENT) {
        fprintf(stderr, "pmma_plate: rate window kind 3, 0 s or NaN s was not refused\n");
        goto fail;
    }
    res.struct_size = sizeof res - 1;
    res.steps = 12345;
    if (dlsm_pmma_run(cfg, &res) != DLSM_STATUS_INVALID_ARGUMENT || res.steps != 12345) {
        fprintf(stderr, "pmma_plate: a wrong struct_size was not refused, or *result changed\n");
        goto fail;
    }
    /* A perturbation is checked when set (finite, >= 0) and against the spacing when run. */
    if (dlsm_pmma_config_set_perturbation(cfg, 1, -1e-13) != DLSM_STATUS_INVALID_ARGUMENT ||
        dlsm_pmma_config_set_perturbation(cfg, 1, NAN) != DLSM_STATUS_INVALID_ARGUMENT) {
        fprintf(stderr, "pmma_plate: a negative or NaN perturbation was not refused\n");
        goto fail;
    }
    CHECK(dlsm_pmma_config_set_perturbation(cfg, 1, 0.02 * d));
    res.struct_size = sizeof res;
    if (dlsm_pmma_run(cfg, &res) != DLSM_STATUS_INVALID_ARGUMENT ||
        dlsm_last_error_message(msg, sizeof msg, &need) != DLSM_STATUS_OK ||
        strstr(msg, "perturbation amplitude") == NULL) {
        fprintf(stderr, "pmma_plate: a perturbation of 2 %% of the spacing was not refused\n");
        goto fail;
    }
    CHECK(dlsm_pmma_config_set_perturbation(cfg, 1, 0.0));
    printf("check refusals: ok\n");

    /* The configuration: shared by both runs. */
    CHECK(dlsm_pmma_config_set_spacing(cfg, d));
    CHECK(dlsm_pmma_config_set_layers(cfg, 1));
    CHECK(dlsm_pmma_config_set_plate(cfg, length, height, crack));
    CHECK(dlsm_pmma_config_set_window(cfg, win_a, win_b));
    CHECK(dlsm_pmma_config_set_dt_fraction(cfg, dt_fraction));
    CHECK(dlsm_pmma_config_set_max_time(cfg, max_time));
    CHECK(dlsm_pmma_config_set_threads(cfg, 1));
    CHECK(dlsm_pmma_config_set_precrack(cfg, DLSM_PMMA_PRECRACK_STATIC));
    CHECK(dlsm_pmma_config_set_fit_weight(cfg, DLSM_FIT_WEIGHT_ULTIMATE));
    CHECK(dlsm_pmma_config_set_damaged_shear(cfg, DLSM_DAMAGED_SHEAR_OFF));
    CHECK(dlsm_pmma_config_set_energy_payback(cfg, 0));
    CHECK(dlsm_pmma_config_set_rate_window(cfg, DLSM_PMMA_RATE_WINDOW_SHEAR_CROSSING, 0.0));

    /* ---- stage by stage ---- */
    CHECK(dlsm_pmma_build(cfg, &lat, &y_mid));
    CHECK(dlsm_lattice_num_particles(lat, &n_particles));
    CHECK(dlsm_lattice_num_bonds(lat, &n_bonds));
    pos = (double *)malloc(3 * n_particles * sizeof *pos);
    if (pos == NULL) {
        fprintf(stderr, "pmma_plate: out of memory\n");
        goto fail;
    }
    CHECK(dlsm_lattice_positions(lat, pos, 3 * n_particles, &needed));
    for (i = 0; i < n_particles; i++)
        if (pos[3 * i] > x_max) x_max = pos[3 * i];
    x_end = x_max - 1.5 * d;

    /* Static preload with fracture off, then the dynamic stage. */
    CHECK(dlsm_lattice_set_fracture(lat, 0));
    CHECK(dlsm_lattice_static_solve(lat, 1e-8, 50000, &iterations, &residual));
    CHECK(dlsm_lattice_energy_audit(lat, NULL, &stored, NULL, NULL, NULL));
    CHECK(dlsm_lattice_critical_dt(lat, &dt_crit));
    CHECK(dlsm_lattice_set_dt(lat, dt_fraction * dt_crit));
    CHECK(dlsm_lattice_get_dt(lat, &dt));
    CHECK(dlsm_lattice_set_fracture(lat, 1));
    printf("particles = %zu bonds = %zu y_mid_m = %.6e dt_s = %.6e\n", n_particles, n_bonds,
           y_mid, dt);

    cap = 1024;
    ts = (double *)malloc(cap * sizeof *ts);
    tips = (double *)malloc(cap * sizeof *tips);
    if (ts == NULL || tips == NULL) {
        fprintf(stderr, "pmma_plate: out of memory\n");
        goto fail;
    }
    ts[0] = 0.0;
    tips[0] = tip;
    n_samples = 1;
    for (;;) {
        double new_tip = tip;
        CHECK(dlsm_lattice_step(lat, BLOCK));
        CHECK(dlsm_lattice_time(lat, &t));
        {
            /* The two-call pattern: the number of new records, then the records. */
            const dlsm_status st = dlsm_lattice_broken_bonds(lat, n_read, NULL, 0, &pending);
            if (st != DLSM_STATUS_OK && st != DLSM_STATUS_BUFFER_TOO_SMALL) CHECK(st);
        }
        if (pending > chunk_cap) {
            dlsm_broken_bond *grown = (dlsm_broken_bond *)realloc(chunk, pending * sizeof *chunk);
            if (grown == NULL) {
                fprintf(stderr, "pmma_plate: out of memory\n");
                goto fail;
            }
            chunk = grown;
            chunk_cap = pending;
        }
        if (pending > 0) {
            CHECK(dlsm_lattice_broken_bonds(lat, n_read, chunk, chunk_cap, &pending));
            for (i = 0; i < pending; i++)
                if (fabs(chunk[i].midpoint[1] - y_mid) < 0.25 * d && chunk[i].midpoint[0] > new_tip)
                    new_tip = chunk[i].midpoint[0];
            n_read += pending;
        }
        if (new_tip > tip) {
            tip = new_tip;
            last_advance_t = t;
            if (n_samples == cap) {
                double *a, *b;
                cap *= 2;
                a = (double *)realloc(ts, cap * sizeof *ts);
                if (a != NULL) ts = a;
                b = (double *)realloc(tips, cap * sizeof *tips);
                if (b != NULL) tips = b;
                if (a == NULL || b == NULL) {
                    fprintf(stderr, "pmma_plate: out of memory\n");
                    goto fail;
                }
            }
            ts[n_samples] = t;
            tips[n_samples] = tip;
            n_samples++;
        }
        if (tip >= x_end || t - last_advance_t > arrest_time || t > max_time) break;
    }
    CHECK(dlsm_lattice_steps(lat, &steps));
    v_c = fit_speed(ts, tips, n_samples, win_a, win_b);
    printf("static_iterations = %zu residual = %.3e steps = %llu samples = %zu tip_mm = %.4f "
           "v_c_m_s = %.4f\n",
           iterations, residual, (unsigned long long)steps, n_samples, 1e3 * tip, v_c);
    CHECK(dlsm_lattice_energy_created(lat, &created));
    printf("stored_J = %.6e created_J = %.6e created_pct = %.4f\n", stored, created,
           100.0 * created / stored);
    dlsm_lattice_free(lat);
    lat = NULL;

    /* ---- the same experiment in one call ---- */
    res.struct_size = sizeof res;
    CHECK(dlsm_pmma_run(cfg, &res));
    v_run = res.v_sim;
    /* A caller compiled against version 1 of the result (up to `status`) gets only that part. */
    {
        dlsm_pmma_result v1;
        v1.struct_size = offsetof(dlsm_pmma_result, negative_dissipation_pct);
        v1.negative_dissipation_pct = -1.0;
        v1.speed_before = -1.0;
        CHECK(dlsm_pmma_run(cfg, &v1));
        if (v1.v_sim != res.v_sim || v1.steps != res.steps ||
            v1.negative_dissipation_pct != -1.0 || v1.speed_before != -1.0) {
            fprintf(stderr, "pmma_plate: a version-1 result was not filled as version 1\n");
            ok = 0;
        }
    }
    /* Version 2 ends at `speed_before`: `c_rayleigh` stays as the caller left it. */
    {
        dlsm_pmma_result v2;
        v2.struct_size = offsetof(dlsm_pmma_result, c_rayleigh);
        v2.c_rayleigh = -1.0;
        CHECK(dlsm_pmma_run(cfg, &v2));
        if (v2.v_sim != res.v_sim || v2.energy_created_pct != res.energy_created_pct ||
            v2.speed_before != res.speed_before || v2.c_rayleigh != -1.0) {
            fprintf(stderr, "pmma_plate: a version-2 result was not filled as version 2\n");
            ok = 0;
        }
    }
    /* Version 3 ends at `c_rayleigh`: the path speeds stay as the caller left them. */
    {
        dlsm_pmma_result v3;
        v3.struct_size = offsetof(dlsm_pmma_result, v_path);
        v3.v_path = -1.0;
        v3.final_path = -1.0;
        CHECK(dlsm_pmma_run(cfg, &v3));
        if (v3.v_sim != res.v_sim || v3.c_rayleigh != res.c_rayleigh || v3.v_path != -1.0 ||
            v3.final_path != -1.0) {
            fprintf(stderr, "pmma_plate: a version-3 result was not filled as version 3\n");
            ok = 0;
        }
    }
    /* Version 4 ends at `final_path`: the branches stay as the caller left them. */
    {
        dlsm_pmma_result v4;
        v4.struct_size = offsetof(dlsm_pmma_result, branch_above);
        v4.branch_above = -1.0;
        v4.branch_below_speed = -1.0;
        CHECK(dlsm_pmma_run(cfg, &v4));
        if (v4.v_sim != res.v_sim || v4.final_path != res.final_path || v4.branch_above != -1.0 ||
            v4.branch_below_speed != -1.0) {
            fprintf(stderr, "pmma_plate: a version-4 result was not filled as version 4\n");
            ok = 0;
        }
    }
    /* Version 5 ends at `branch_below_from_x` (NaN here, without a branch): the payback
       fields stay as the caller left them. */
    {
        dlsm_pmma_result v5;
        v5.struct_size = offsetof(dlsm_pmma_result, energy_paid_pct);
        v5.energy_paid_pct = -1.0;
        CHECK(dlsm_pmma_run(cfg, &v5));
        if (v5.v_sim != res.v_sim || v5.branch_below != res.branch_below ||
            v5.energy_paid_pct != -1.0 || res.energy_paid_pct != 0.0) {
            fprintf(stderr, "pmma_plate: a version-5 result was not filled as version 5\n");
            ok = 0;
        }
    }
    /* Version 5: with only the crack plane breakable there is no branch. */
    if (!(res.branch_above == 0.0 && res.branch_below == 0.0 && isnan(res.branch_above_speed) &&
          isnan(res.branch_below_speed))) {
        fprintf(stderr, "pmma_plate: branches %g m (%g m/s) and %g m (%g m/s) on the crack plane\n",
                res.branch_above, res.branch_above_speed, res.branch_below,
                res.branch_below_speed);
        ok = 0;
    }
    /* Version 4: the crack measured along its path; on the crack plane that is the advance
     * in x, so v_path is v_sim (its window may differ by a sample at an edge, by rounding)
     * and final_path is final_tip less the crack length. */
    printf("v_path_m_s = %.4f v_path_front_m_s = %.4f final_path_mm = %.4f\n", res.v_path,
           res.v_path_front, 1e3 * res.final_path);
    if (!(fabs(res.v_path - res.v_sim) <= 5e-3 * res.v_sim &&
          fabs(res.final_path - (res.final_tip - crack)) <= 1e-9)) {
        fprintf(stderr, "pmma_plate: v_path %g m/s against v_sim %g, final_path %g m against "
                        "final_tip - crack %g\n",
                res.v_path, res.v_sim, res.final_path, res.final_tip - crack);
        ok = 0;
    }
    /* Version 3: the plate's own Rayleigh speed, as dlsm_plate_moduli and
     * dlsm_plate_rayleigh_speed give it for this plate's springs. */
    {
        double kn = 0.0, ks = 0.0, moduli[4], c_r = 0.0;
        dlsm_lattice *plate = NULL;
        CHECK(dlsm_pmma_build(cfg, &plate, NULL));
        CHECK(dlsm_lattice_micro_params(plate, &kn, &ks, NULL, NULL));
        dlsm_lattice_free(plate);
        CHECK(dlsm_plate_moduli(1, d, kn, ks, moduli));
        CHECK(dlsm_plate_rayleigh_speed(moduli, 1180.0, &c_r));
        printf("c_rayleigh_m_s = %.2f c_r_from_moduli_m_s = %.2f\n", res.c_rayleigh, c_r);
        if (!(res.c_rayleigh == c_r && c_r > 1.2 * 906.0)) {
            fprintf(stderr, "pmma_plate: c_rayleigh %g m/s, from the moduli %g m/s (one layer "
                            "should be far above PMMA's 906 m/s)\n",
                    res.c_rayleigh, c_r);
            ok = 0;
        }
    }
    printf("v_run_m_s = %.4f status = %s run_steps = %llu final_tip_mm = %.4f v_exp_m_s = %.2f "
           "w_eq17_N_m = %.1f energy_error_pct = %.3f arrested = %d\n",
           v_run, pmma_status_name(res.status), (unsigned long long)res.steps,
           1e3 * res.final_tip, res.v_exp, res.w_eq17, res.energy_error_pct, (int)res.arrested);
    printf("negative_dissipation_pct = %.4f energy_created_pct = %.4f g_lattice_N_m = %.1f "
           "split_length_mm = %.2f\n",
           res.negative_dissipation_pct, res.energy_created_pct, res.g_lattice,
           1e3 * res.split_length);
    if (!(res.negative_dissipation_pct >= 0.0 &&
          res.energy_created_pct >= res.negative_dissipation_pct && res.g_lattice > 0.0 &&
          res.split_length == 0.0)) {
        fprintf(stderr, "pmma_plate: the version-2 fields are off\n");
        ok = 0;
    }
    rel_diff = fabs(v_c - v_run) / fabs(v_run);
    printf("rel_diff = %.3e\n", rel_diff);

    if (!(isfinite(v_c) && v_c > 0.0 && isfinite(v_run) && v_run > 0.0)) {
        fprintf(stderr, "pmma_plate: the speeds are not finite and positive\n");
        ok = 0;
    } else if (!(rel_diff <= 0.05)) {
        fprintf(stderr, "pmma_plate: v_c = %g m/s and v_run = %g m/s differ by more than 5 %%\n",
                v_c, v_run);
        ok = 0;
    }
    /* The dropped negative shear springs of DLSM_DAMAGED_SHEAR_OFF release a little energy. */
    if (!(stored > 0.0 && created >= 0.0 && created < 0.1 * stored)) {
        fprintf(stderr, "pmma_plate: created %g J against %g J stored\n", created, stored);
        ok = 0;
    }
    if (res.status != DLSM_PMMA_STATUS_OK) {
        fprintf(stderr, "pmma_plate: dlsm_pmma_run ended with status %s\n",
                pmma_status_name(res.status));
        ok = 0;
    }

    free(pos);
    free(ts);
    free(tips);
    free(chunk);
    dlsm_pmma_config_free(cfg);
    if (!ok) return 1;
    printf("pmma_plate: OK\n");
    return 0;

fail:
    dlsm_lattice_free(lat);
    dlsm_pmma_config_free(cfg);
    free(pos);
    free(ts);
    free(tips);
    free(chunk);
    return 1;
}
