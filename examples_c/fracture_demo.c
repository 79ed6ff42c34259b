/* fracture_demo.c: a notched PMMA block pulled apart through the C API.
 *
 * A 30 x 16 x 2 lattice at d = 0.1 mm (PMMA, the default material). A pre-crack cuts the bonds
 * crossing the plane y = ymid = 7.5e-4 m (between rows 7 and 8) for x <= 6.5e-4 m; only the
 * bonds crossing that plane may break; they follow the RD-F law built from the PMMA material
 * inputs (sigma_max = 75 MPa, G_f = 300 N/m, delta2 = 0.536, delta1 derived; Eq. 15 parameters
 * 40 m/s, 5 m/s, 4, 0.2). The top row moves at +1 m/s in y, the bottom row at -1 m/s,
 * dt = 0.5 x critical. Steps run in blocks of 50 until every breakable bond is broken or cut
 * (at most 60000 steps). After each block the new broken bonds are read through the cursor
 * with a buffer of 7 and the energy audit
 *   external_work - (kinetic + elastic + dissipated - start)
 * is taken relative to the largest external work seen (start: the energies after set-up; the
 * rows start moving, so there is kinetic energy at t = 0). Printed:
 *   breakable = <n> particles = <n> bonds = <n>
 *   broken = <n> cut = <c> fetched = <n_fetched> duplicates = <d> audit_pct = <x>
 *     first_break_x_m = <x of the first broken bond's midpoint>
 *   steps = <n> time_s = <t> dissipated_J = <w> external_J = <w> max_damage = <d>
 * and "fracture_demo: OK" when every bond broken was fetched exactly once and lies on the
 * breakable plane. */
#include "dlsm.h"
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define NX 30
#define NY 16
#define NZ 2
#define BLOCK 50
#define MAX_STEPS 60000

/* On failure: print the status and the thread's last error message, and say so. */
static int failed(dlsm_status st, const char *what) {
    char msg[1024];
    size_t need = 0;
    if (st == DLSM_STATUS_OK) return 0;
    if (dlsm_last_error_message(msg, sizeof msg, &need) != DLSM_STATUS_OK) msg[0] = '\0';
    fprintf(stderr, "fracture_demo: %s failed (%s): %s\n", what, dlsm_status_str(st), msg);
    return 1;
}

#define CHECK(call)                           \
    do {                                      \
        if (failed((call), #call)) goto fail; \
    } while (0)

static int cmp_u64(const void *a, const void *b) {
    const uint64_t x = *(const uint64_t *)a, y = *(const uint64_t *)b;
    return (x > y) - (x < y);
}

/* Select a y face (two-call pattern) and prescribe its y velocity (m/s). */
static int pull_face(dlsm_lattice *lat, int32_t upper, double vel) {
    size_t n = 0, *face = NULL;
    dlsm_status st = dlsm_lattice_select_face(lat, DLSM_AXIS_Y, upper, NULL, 0, &n);
    int rc = 1;
    if (st != DLSM_STATUS_BUFFER_TOO_SMALL) {
        if (!failed(st, "dlsm_lattice_select_face (count)"))
            fprintf(stderr, "fracture_demo: the y face is empty\n");
        return 1;
    }
    face = (size_t *)malloc(n * sizeof *face);
    if (face == NULL) {
        fprintf(stderr, "fracture_demo: out of memory\n");
        return 1;
    }
    if (!failed(dlsm_lattice_select_face(lat, DLSM_AXIS_Y, upper, face, n, &n),
                "dlsm_lattice_select_face") &&
        !failed(dlsm_lattice_prescribe(lat, face, n, DLSM_AXIS_Y, DLSM_BC_VELOCITY, vel),
                "dlsm_lattice_prescribe"))
        rc = 0;
    free(face);
    return rc;
}

int main(void) {
    const double d = 1e-4, ymid = 7.5e-4, vel = 1.0;
    const double notch_lo[3] = {-1.0, 0.0, -1.0}, notch_hi[3] = {6.5e-4, 0.0, 1.0};
    const dlsm_rate_params rdf = {40.0, 5.0, 4.0, 0.2, 0.0};
    dlsm_lattice *lat = NULL;
    dlsm_law *law = NULL;
    int32_t *breakable = NULL, *broken_mask = NULL;
    double *damage = NULL;
    dlsm_broken_bond *fetched = NULL;
    uint64_t *keys = NULL;
    size_t n_particles = 0, n_bonds = 0, n_breakable = 0, n_cut = 0, n_cut_total = 0;
    size_t n_broken = 0, n_fetched = 0, n_dup = 0, n_off_plane = 0, b, needed = 0;
    uint64_t steps = 0;
    double dt_crit = 0.0, k0 = 0.0, el0 = 0.0, start = 0.0;
    double kin = 0.0, el = 0.0, diss = 0.0, ext = 0.0, damp = 0.0;
    double w_max = 0.0, worst = 0.0, audit_pct, t = 0.0, max_damage = 0.0;
    int ok = 1;

    CHECK(dlsm_lattice_new_box(NX, NY, NZ, d, &lat));
    CHECK(dlsm_lattice_num_particles(lat, &n_particles));
    CHECK(dlsm_lattice_num_bonds(lat, &n_bonds));

    /* The notch, then the breakable plane, then the law. */
    CHECK(dlsm_lattice_cut_rectangle(lat, DLSM_AXIS_Y, ymid, notch_lo, notch_hi, &n_cut));
    CHECK(dlsm_lattice_set_breakable_plane(lat, DLSM_AXIS_Y, ymid));
    CHECK(dlsm_lattice_new_law(lat, DLSM_LAW_RDF, 75e6, 300.0, 0.0, 0.536, &rdf, &law));
    CHECK(dlsm_lattice_set_law(lat, law));
    dlsm_law_free(law); /* the lattice keeps its own copy */
    law = NULL;
    CHECK(dlsm_lattice_set_fracture(lat, 1));

    if (pull_face(lat, 0, -vel) || pull_face(lat, 1, vel)) goto fail;
    CHECK(dlsm_lattice_critical_dt(lat, &dt_crit));
    CHECK(dlsm_lattice_set_dt(lat, 0.5 * dt_crit));

    breakable = (int32_t *)malloc(n_bonds * sizeof *breakable);
    broken_mask = (int32_t *)malloc(n_bonds * sizeof *broken_mask);
    damage = (double *)malloc(n_particles * sizeof *damage);
    fetched = (dlsm_broken_bond *)malloc(n_bonds * sizeof *fetched);
    if (breakable == NULL || broken_mask == NULL || damage == NULL || fetched == NULL) {
        fprintf(stderr, "fracture_demo: out of memory\n");
        goto fail;
    }
    CHECK(dlsm_lattice_breakable_mask(lat, breakable, n_bonds, &needed));
    for (b = 0; b < n_bonds; ++b) n_breakable += (size_t)breakable[b];
    printf("breakable = %zu particles = %zu bonds = %zu\n", n_breakable, n_particles, n_bonds);

    CHECK(dlsm_lattice_energy_audit(lat, &k0, &el0, NULL, NULL, NULL));
    start = k0 + el0;

    while (steps < MAX_STEPS) {
        size_t done = 0, pending = 0;
        dlsm_status st;
        double bal;
        CHECK(dlsm_lattice_step(lat, BLOCK));
        steps += BLOCK;

        /* The two-call pattern: how many records are new since the last read (the log from
         * record n_fetched on), then read them into the rest of `fetched`. */
        st = dlsm_lattice_broken_bonds(lat, n_fetched, NULL, 0, &pending);
        if (st != DLSM_STATUS_OK && st != DLSM_STATUS_BUFFER_TOO_SMALL) CHECK(st);
        if (pending > 0) {
            if (n_fetched + pending > n_bonds) {
                fprintf(stderr, "fracture_demo: more bonds broke than the lattice has\n");
                goto fail;
            }
            CHECK(dlsm_lattice_broken_bonds(lat, n_fetched, fetched + n_fetched,
                                            n_bonds - n_fetched, &done));
            n_fetched += done;
        }
        if (done != pending) {
            fprintf(stderr, "fracture_demo: %zu bonds were pending but %zu were read\n", pending,
                    done);
            ok = 0;
        }

        CHECK(dlsm_lattice_energy_audit(lat, &kin, &el, &diss, &ext, &damp));
        bal = ext - (kin + el + diss - start);
        if (ext > w_max) w_max = ext;
        if (fabs(bal) > worst) worst = fabs(bal);

        /* Separated when every breakable bond is broken or cut. */
        CHECK(dlsm_lattice_broken_mask(lat, broken_mask, n_bonds, &needed));
        done = 0;
        for (b = 0; b < n_bonds; ++b) done += (size_t)(breakable[b] && broken_mask[b]);
        if (done >= n_breakable) break;
    }

    CHECK(dlsm_lattice_num_broken(lat, &n_broken));
    CHECK(dlsm_lattice_num_cut(lat, &n_cut_total));
    CHECK(dlsm_lattice_time(lat, &t));
    CHECK(dlsm_lattice_damage(lat, damage, n_particles, &needed));
    for (b = 0; b < n_particles; ++b)
        if (damage[b] > max_damage) max_damage = damage[b];

    /* Each bond once, each on the plane. */
    keys = (uint64_t *)malloc((n_fetched > 0 ? n_fetched : 1) * sizeof *keys);
    if (keys == NULL) {
        fprintf(stderr, "fracture_demo: out of memory\n");
        goto fail;
    }
    for (b = 0; b < n_fetched; ++b) {
        keys[b] = ((uint64_t)fetched[b].i << 32) | fetched[b].j;
        if (!(fabs(fetched[b].midpoint[1] - ymid) <= 1e-12)) ++n_off_plane;
    }
    qsort(keys, n_fetched, sizeof *keys, cmp_u64);
    for (b = 1; b < n_fetched; ++b) n_dup += (keys[b] == keys[b - 1]);

    audit_pct = w_max > 0.0 ? 100.0 * worst / w_max : -1.0;
    printf("broken = %zu cut = %zu fetched = %zu duplicates = %zu audit_pct = %.4f "
           "first_break_x_m = %.6e\n",
           n_broken, n_cut_total, n_fetched, n_dup, audit_pct,
           n_fetched > 0 ? fetched[0].midpoint[0] : -1.0);
    printf("steps = %llu time_s = %.6e dissipated_J = %.6e external_J = %.6e max_damage = %.4f\n",
           (unsigned long long)steps, t, diss, ext, max_damage);

    if (n_cut != n_cut_total) {
        fprintf(stderr, "fracture_demo: the notch cut %zu bonds but num_cut is %zu\n", n_cut,
                n_cut_total);
        ok = 0;
    }
    if (n_broken + n_cut_total != n_breakable) {
        fprintf(stderr, "fracture_demo: the block did not separate (%zu + %zu of %zu)\n",
                n_broken, n_cut_total, n_breakable);
        ok = 0;
    }
    if (n_fetched != n_broken || n_dup != 0 || n_off_plane != 0) {
        fprintf(stderr, "fracture_demo: fetched %zu of %zu, %zu duplicates, %zu off the plane\n",
                n_fetched, n_broken, n_dup, n_off_plane);
        ok = 0;
    }
    if (!(audit_pct >= 0.0)) {
        fprintf(stderr, "fracture_demo: no external work was done\n");
        ok = 0;
    }

    free(keys);
    free(fetched);
    free(damage);
    free(broken_mask);
    free(breakable);
    dlsm_lattice_free(lat);
    if (!ok) return 1;
    printf("fracture_demo: OK\n");
    return 0;

fail:
    free(keys);
    free(fetched);
    free(damage);
    free(broken_mask);
    free(breakable);
    dlsm_law_free(law);
    dlsm_lattice_free(lat);
    return 1;
}
