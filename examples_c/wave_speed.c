/* wave_speed.c: the P-wave speed of a PMMA lattice, measured through the C API.
 *
 * A 61 x 21 x 21 slab at d = 0.1 mm with the bulk alpha convention. Every particle has
 * uy = uz = 0 prescribed, so a plane wave along x is an exact solution even with free lateral
 * faces. The x = 0 face is driven in ux with the smooth step
 *   u(t) = A (1 - cos(pi min(t / rise, 1))) / 2,  A = 1e-8 m,  rise = 16 d / (2050 m/s),
 * re-prescribed every step. The speed is the distance between two centre-line stations
 * (x = 10 d and x = 50 d) over the difference of the times at which each first reaches A / 2
 * (linear interpolation inside the step). Printed:
 *   c_p_sim_m_s = <measured>
 *   c_p_theory_m_s = <sqrt(E (1 - nu) / (rho (1 + nu) (1 - 2 nu)))>
 * and "wave_speed: OK" when they agree within 3 %. */
#include "dlsm.h"
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#define NX 61
#define NY 21
#define NZ 21
#define STATION_1 10
#define STATION_2 50

static const double PI = 3.14159265358979323846;

/* On failure: print the status and the thread's last error message, and say so. */
static int failed(dlsm_status st, const char *what) {
    char msg[1024];
    size_t need = 0;
    if (st == DLSM_STATUS_OK) return 0;
    if (dlsm_last_error_message(msg, sizeof msg, &need) != DLSM_STATUS_OK) msg[0] = '\0';
    fprintf(stderr, "wave_speed: %s failed (%s): %s\n", what, dlsm_status_str(st), msg);
    return 1;
}

#define CHECK(call)                        \
    do {                                   \
        if (failed((call), #call)) goto fail; \
    } while (0)

static size_t centre_line(size_t ix) { return ix + NX * (NY / 2 + NY * (NZ / 2)); }

int main(void) {
    const double d = 1e-4, E = 3.09e9, nu = 0.35, rho = 1180.0;
    const double amp = 1e-8;
    const double rise = 16.0 * d / 2050.0;
    const double c_theory = sqrt(E * (1.0 - nu) / (rho * (1.0 + nu) * (1.0 - 2.0 * nu)));
    const size_t stations[2] = {STATION_1, STATION_2};
    dlsm_lattice *lat = NULL;
    size_t *all = NULL, *face = NULL;
    double *u = NULL;
    size_t n = 0, n_face = 0, i, needed = 0;
    double dt_crit = 0.0, dt = 0.0, t = 0.0;
    double t_cross[2] = {-1.0, -1.0}, prev[2] = {0.0, 0.0};
    uint64_t steps = 0;
    double c_sim;
    int k;

    CHECK(dlsm_lattice_new_box(NX, NY, NZ, d, &lat));
    CHECK(dlsm_lattice_set_material(lat, E, nu, rho, DLSM_ALPHA_BULK));
    CHECK(dlsm_lattice_set_threads(lat, 2));
    CHECK(dlsm_lattice_num_particles(lat, &n));
    all = (size_t *)malloc(n * sizeof *all);
    u = (double *)malloc(3 * n * sizeof *u);
    if (all == NULL || u == NULL) {
        fprintf(stderr, "wave_speed: out of memory\n");
        goto fail;
    }
    for (i = 0; i < n; ++i) all[i] = i;
    /* Plane strain in y and z everywhere: uy = uz = 0 on every particle. */
    CHECK(dlsm_lattice_prescribe(lat, all, n, DLSM_AXIS_Y, DLSM_BC_VALUE, 0.0));
    CHECK(dlsm_lattice_prescribe(lat, all, n, DLSM_AXIS_Z, DLSM_BC_VALUE, 0.0));

    /* The driven face, by the two-call pattern: ask for the count (a capacity of 0 returns
     * DLSM_STATUS_BUFFER_TOO_SMALL with the count), then fetch. */
    {
        const dlsm_status st = dlsm_lattice_select_face(lat, DLSM_AXIS_X, 0, NULL, 0, &n_face);
        if (st != DLSM_STATUS_BUFFER_TOO_SMALL) {
            if (!failed(st, "dlsm_lattice_select_face (count)"))
                fprintf(stderr, "wave_speed: the x = 0 face is empty\n");
            goto fail;
        }
    }
    face = (size_t *)malloc(n_face * sizeof *face);
    if (face == NULL) {
        fprintf(stderr, "wave_speed: out of memory\n");
        goto fail;
    }
    CHECK(dlsm_lattice_select_face(lat, DLSM_AXIS_X, 0, face, n_face, &n_face));
    if (n_face != NY * NZ) {
        fprintf(stderr, "wave_speed: the x = 0 face has %zu particles, expected %d\n", n_face,
                NY * NZ);
        goto fail;
    }

    CHECK(dlsm_lattice_critical_dt(lat, &dt_crit));
    dt = 0.5 * dt_crit;
    CHECK(dlsm_lattice_set_dt(lat, dt));

    while (t_cross[1] < 0.0) {
        double s, val;
        CHECK(dlsm_lattice_time(lat, &t));
        if (t > 1e-5) {
            fprintf(stderr, "wave_speed: the wave never arrived (t = %g s)\n", t);
            goto fail;
        }
        /* The face value at the end of this step. */
        s = (t + dt) / rise;
        if (s > 1.0) s = 1.0;
        val = amp * 0.5 * (1.0 - cos(PI * s));
        CHECK(dlsm_lattice_prescribe(lat, face, n_face, DLSM_AXIS_X, DLSM_BC_VALUE, val));
        CHECK(dlsm_lattice_step(lat, 1));
        CHECK(dlsm_lattice_displacements(lat, u, 3 * n, &needed));
        for (k = 0; k < 2; ++k) {
            const double x = u[3 * centre_line(stations[k])];
            if (t_cross[k] < 0.0 && x >= 0.5 * amp) {
                /* Crossing inside the step that ended at t + dt. */
                const double f = (0.5 * amp - prev[k]) / (x - prev[k]);
                t_cross[k] = t + f * dt;
            }
            prev[k] = x;
        }
    }
    CHECK(dlsm_lattice_steps(lat, &steps));

    c_sim = (double)(STATION_2 - STATION_1) * d / (t_cross[1] - t_cross[0]);
    printf("particles = %zu dt_s = %.6e steps = %llu\n", n, dt, (unsigned long long)steps);
    printf("t_station_1_s = %.6e t_station_2_s = %.6e\n", t_cross[0], t_cross[1]);
    printf("c_p_sim_m_s = %.1f\n", c_sim);
    printf("c_p_theory_m_s = %.1f\n", c_theory);
    if (fabs(c_sim - c_theory) > 0.03 * c_theory) {
        fprintf(stderr, "wave_speed: measured %.1f m/s is more than 3 %% from %.1f m/s\n", c_sim,
                c_theory);
        goto fail;
    }
    dlsm_lattice_free(lat);
    free(all);
    free(face);
    free(u);
    printf("wave_speed: OK\n");
    return 0;

fail:
    dlsm_lattice_free(lat);
    free(all);
    free(face);
    free(u);
    return 1;
}
