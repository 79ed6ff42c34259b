/* plate_springs.c: how stiff a thin lattice plate is, how fast its surface waves run, and the
 * springs that make it PMMA, through the C API alone.
 *
 * 1. One layer with k_s = 0: dlsm_plate_moduli against the exact C11 = C22 = 2 k_n / d,
 *    C12 = C66 = k_n / d (one x, one y and two diagonal springs per particle).
 * 2. The paper's PMMA plate, 320 x 160 x 2 at d = 0.1 mm, with Eq. 2's springs (model-wide
 *    alpha, the default of `dlsm pmma`): its moduli, E_y / E and nu, and its Rayleigh speed
 *    along x (dlsm_plate_rayleigh_speed) against PMMA's own in plane stress.
 * 3. dlsm_plate_matched_springs for two layers: the plate then has E and nu exactly, and is
 *    applied to a lattice with dlsm_lattice_set_stiffness.
 * 4. Bad input is refused with the documented status, and the PMMA scene's switch
 *    (dlsm_pmma_config_set_springs) takes its two values only.
 * Printed:
 *   c_r_pmma_m_s = <PMMA, plane stress>
 *   eq2: kn_N_m = .. ks_N_m = .. ey_over_e = .. nu = .. c66_over_g = .. c_r_m_s = ..
 *   matched: kn_N_m = .. ks_N_m = .. ey_over_e = .. nu = .. c66_over_g = .. c_r_m_s = ..
 */
#include "dlsm.h"
#include <math.h>
#include <stdio.h>

static const double E = 3.09e9, NU = 0.35, RHO = 1180.0, D = 1e-4;

static int failed(dlsm_status st, const char *what) {
    char msg[1024];
    size_t need = 0;
    if (st == DLSM_STATUS_OK) return 0;
    if (dlsm_last_error_message(msg, sizeof msg, &need) != DLSM_STATUS_OK) msg[0] = '\0';
    fprintf(stderr, "plate_springs: %s failed (%s): %s\n", what, dlsm_status_str(st), msg);
    return 1;
}

#define CHECK(call)                           \
    do {                                      \
        if (failed((call), #call)) goto fail; \
    } while (0)

#define EXPECT(call, status)                                                              \
    do {                                                                                  \
        const dlsm_status st_ = (call);                                                   \
        if (st_ != (status)) {                                                            \
            fprintf(stderr, "plate_springs: %s returned %s, expected %s\n", #call,        \
                    dlsm_status_str(st_), dlsm_status_str(status));                       \
            ok = 0;                                                                       \
        }                                                                                 \
    } while (0)

/* Uniaxial-stress E_y and nu_yx of plane-stress moduli C11, C22, C12, C66. */
static double youngs_y(const double *c) { return c[1] - c[2] * c[2] / c[0]; }

static void print_plate(const char *name, double kn, double ks, const double *c, double c_r) {
    printf("%s: kn_N_m = %.6e ks_N_m = %.6e ey_over_e = %.6f nu = %.6f c66_over_g = %.4f "
           "c_r_m_s = %.2f\n",
           name, kn, ks, youngs_y(c) / E, c[2] / c[0], c[3] * 2.0 * (1.0 + NU) / E, c_r);
}

int main(void) {
    dlsm_lattice *lat = NULL;
    double c[4], iso[4], kn = 0.0, ks = 0.0, c_r = 0.0, c_r_pmma = 0.0, dt0 = 0.0, dt1 = 0.0;
    double kn_set = 0.0, ks_set = 0.0;
    int ok = 1, k;

    /* 1. One layer, k_s = 0: exact. */
    {
        const double want[4] = {2.0, 2.0, 1.0, 1.0};
        CHECK(dlsm_plate_moduli(1, D, 2.0e5, 0.0, c));
        for (k = 0; k < 4; ++k) {
            if (!(fabs(c[k] / (2.0e5 / D) - want[k]) < 1e-9)) {
                fprintf(stderr, "plate_springs: one layer, k_s = 0: C[%d] = %g, expected %g\n", k,
                        c[k], want[k] * 2.0e5 / D);
                ok = 0;
            }
        }
    }

    /* PMMA itself in plane stress. */
    iso[0] = iso[1] = E / (1.0 - NU * NU);
    iso[2] = NU * iso[0];
    iso[3] = E / (2.0 * (1.0 + NU));
    CHECK(dlsm_plate_rayleigh_speed(iso, RHO, &c_r_pmma));
    printf("c_r_pmma_m_s = %.2f\n", c_r_pmma);

    /* 2. The two-layer PMMA plate with Eq. 2's springs (model-wide alpha). */
    CHECK(dlsm_lattice_new_box(320, 160, 2, D, &lat));
    CHECK(dlsm_lattice_set_material(lat, E, NU, RHO, DLSM_ALPHA_MODEL));
    CHECK(dlsm_lattice_micro_params(lat, &kn, &ks, NULL, NULL));
    CHECK(dlsm_plate_moduli(2, D, kn, ks, c));
    CHECK(dlsm_plate_rayleigh_speed(c, RHO, &c_r));
    print_plate("eq2", kn, ks, c, c_r);

    /* 3. Matched springs, set on the lattice. */
    CHECK(dlsm_lattice_critical_dt(lat, &dt0));
    CHECK(dlsm_plate_matched_springs(E, NU, 2, D, &kn, &ks));
    CHECK(dlsm_lattice_set_stiffness(lat, kn, ks));
    CHECK(dlsm_lattice_micro_params(lat, &kn_set, &ks_set, NULL, NULL));
    CHECK(dlsm_lattice_critical_dt(lat, &dt1));
    CHECK(dlsm_plate_moduli(2, D, kn, ks, c));
    CHECK(dlsm_plate_rayleigh_speed(c, RHO, &c_r));
    print_plate("matched", kn, ks, c, c_r);
    printf("critical_dt_eq2_s = %.4e critical_dt_matched_s = %.4e\n", dt0, dt1);
    if (kn_set != kn || ks_set != ks || !(dt1 > dt0)) {
        fprintf(stderr, "plate_springs: dlsm_lattice_set_stiffness did not take (or the softer "
                        "springs did not lengthen the critical step)\n");
        ok = 0;
    }
    if (!(fabs(youngs_y(c) / E - 1.0) < 1e-6 && fabs(c[2] / c[0] - NU) < 1e-6)) {
        fprintf(stderr, "plate_springs: the matched plate is not E, nu\n");
        ok = 0;
    }

    /* 4. Refusals. */
    EXPECT(dlsm_plate_moduli(0, D, kn, ks, c), DLSM_STATUS_INVALID_ARGUMENT);
    EXPECT(dlsm_plate_moduli(2, -D, kn, ks, c), DLSM_STATUS_INVALID_ARGUMENT);
    EXPECT(dlsm_plate_moduli(2, D, -kn, ks, c), DLSM_STATUS_INVALID_ARGUMENT);
    EXPECT(dlsm_plate_moduli(2, D, kn, NAN, c), DLSM_STATUS_INVALID_ARGUMENT);
    EXPECT(dlsm_plate_moduli(2, D, kn, ks, NULL), DLSM_STATUS_NULL_ARGUMENT);
    EXPECT(dlsm_plate_rayleigh_speed(c, 0.0, &c_r), DLSM_STATUS_INVALID_ARGUMENT);
    EXPECT(dlsm_plate_rayleigh_speed(c, RHO, NULL), DLSM_STATUS_NULL_ARGUMENT);
    EXPECT(dlsm_plate_rayleigh_speed(NULL, RHO, &c_r), DLSM_STATUS_NULL_ARGUMENT);
    EXPECT(dlsm_plate_matched_springs(E, 0.7, 2, D, &kn, &ks), DLSM_STATUS_INVALID_ARGUMENT);
    EXPECT(dlsm_plate_matched_springs(E, NU, 0, D, &kn, &ks), DLSM_STATUS_INVALID_ARGUMENT);
    EXPECT(dlsm_plate_matched_springs(E, NU, 2, D, NULL, &ks), DLSM_STATUS_NULL_ARGUMENT);
    EXPECT(dlsm_lattice_set_stiffness(lat, 0.0, ks), DLSM_STATUS_INVALID_ARGUMENT);
    EXPECT(dlsm_lattice_set_stiffness(NULL, kn, ks), DLSM_STATUS_NULL_ARGUMENT);
    /* The PMMA scene's switch between the two. */
    {
        dlsm_pmma_config *cfg = NULL;
        CHECK(dlsm_pmma_config_new(DLSM_LAW_RDF, 1e-4, &cfg));
        EXPECT(dlsm_pmma_config_set_springs(cfg, DLSM_PMMA_SPRINGS_PLATE), DLSM_STATUS_OK);
        EXPECT(dlsm_pmma_config_set_springs(cfg, 7), DLSM_STATUS_INVALID_ARGUMENT);
        EXPECT(dlsm_pmma_config_set_springs(NULL, DLSM_PMMA_SPRINGS_EQ2),
               DLSM_STATUS_NULL_ARGUMENT);
        dlsm_pmma_config_free(cfg);
    }

    dlsm_lattice_free(lat);
    if (!ok) return 1;
    printf("plate_springs: OK\n");
    return 0;

fail:
    dlsm_lattice_free(lat);
    return 1;
}
