/* checkpoint_restart.c: save a fracturing lattice mid-run and continue from the checkpoint.
 *
 * The notched 30 x 16 x 2 PMMA block of fracture_demo.c (RD-F law, only the centre plane
 * breakable, rows pulled apart at 1 m/s each, dt = 0.5 x critical) runs 1500 steps and is
 * saved, to a file (dlsm_lattice_save) and to a buffer (dlsm_lattice_save_to_buffer, two-call
 * pattern). The original then runs 1500 steps more; a lattice loaded from the file and one
 * loaded from the buffer (continued at 2 threads) run the same 1500 steps. All three must
 * end with the same displacements, velocities, broken-bond count and energies, bit for bit.
 * Then damaged checkpoints are loaded: one byte flipped, the buffer cut short, and a
 * nonexistent file; each must be refused with DLSM_STATUS_INVALID_ARGUMENT and a message.
 * Printed:
 *   bytes = <checkpoint size> broken_at_save = <n> broken_at_end = <n>
 *   same_file = <0/1> same_buffer_2threads = <0/1>
 *   flipped: <message>   truncated: <message>   missing: <message>
 * and "checkpoint_restart: OK" when every check held. */
#include "dlsm.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define NX 30
#define NY 16
#define NZ 2
#define FIRST 1500
#define REST 1500
#define PATH "target/checkpoint_restart_example.ckpt"

static int failed(dlsm_status st, const char *what) {
    char msg[1024];
    size_t need = 0;
    if (st == DLSM_STATUS_OK) return 0;
    if (dlsm_last_error_message(msg, sizeof msg, &need) != DLSM_STATUS_OK) msg[0] = '\0';
    fprintf(stderr, "checkpoint_restart: %s failed (%s): %s\n", what, dlsm_status_str(st), msg);
    return 1;
}

#define CHECK(call)                           \
    do {                                      \
        if (failed((call), #call)) goto fail; \
    } while (0)

static int pull_face(dlsm_lattice *lat, int32_t upper, double vel) {
    size_t n = 0, *face = NULL;
    int rc = 1;
    if (dlsm_lattice_select_face(lat, DLSM_AXIS_Y, upper, NULL, 0, &n) !=
        DLSM_STATUS_BUFFER_TOO_SMALL)
        return 1;
    face = (size_t *)malloc(n * sizeof *face);
    if (face == NULL) return 1;
    if (!failed(dlsm_lattice_select_face(lat, DLSM_AXIS_Y, upper, face, n, &n), "select") &&
        !failed(dlsm_lattice_prescribe(lat, face, n, DLSM_AXIS_Y, DLSM_BC_VELOCITY, vel),
                "prescribe"))
        rc = 0;
    free(face);
    return rc;
}

/* The state compared: displacements, velocities (3N each), then 5 energies and the count of
 * broken bonds. */
static int snapshot(dlsm_lattice *lat, size_t n, double *out) {
    size_t broken = 0, needed = 0;
    if (failed(dlsm_lattice_displacements(lat, out, 3 * n, &needed), "displacements") ||
        failed(dlsm_lattice_velocities(lat, out + 3 * n, 3 * n, &needed), "velocities") ||
        failed(dlsm_lattice_energy_audit(lat, out + 6 * n, out + 6 * n + 1, out + 6 * n + 2,
                                         out + 6 * n + 3, out + 6 * n + 4),
               "energy_audit") ||
        failed(dlsm_lattice_num_broken(lat, &broken), "num_broken"))
        return 1;
    out[6 * n + 5] = (double)broken;
    return 0;
}

/* Load `len` bytes of `buf` expecting a refusal; print its message under `label`. */
static int refused(const uint8_t *buf, size_t len, const char *label, const char *want) {
    dlsm_lattice *bad = NULL;
    char msg[1024];
    size_t need = 0;
    dlsm_status st = dlsm_lattice_load_from_buffer(buf, len, &bad);
    if (st != DLSM_STATUS_INVALID_ARGUMENT || bad != NULL) {
        fprintf(stderr, "checkpoint_restart: %s checkpoint gave %s\n", label, dlsm_status_str(st));
        dlsm_lattice_free(bad);
        return 0;
    }
    if (dlsm_last_error_message(msg, sizeof msg, &need) != DLSM_STATUS_OK) return 0;
    printf("%s: %s\n", label, msg);
    return strstr(msg, want) != NULL;
}

int main(void) {
    const double d = 1e-4, ymid = 7.5e-4, vel = 1.0;
    const double notch_lo[3] = {-1.0, 0.0, -1.0}, notch_hi[3] = {6.5e-4, 0.0, 1.0};
    const dlsm_rate_params rdf = {40.0, 5.0, 4.0, 0.2, 0.0};
    dlsm_lattice *lat = NULL, *from_file = NULL, *from_buf = NULL, *missing = NULL;
    dlsm_law *law = NULL;
    uint8_t *buf = NULL, *copy = NULL;
    double *s0 = NULL, *s1 = NULL, *s2 = NULL;
    size_t n = 0, n_cut = 0, bytes = 0, again = 0, broken_at_save = 0, m;
    double dt_crit = 0.0;
    char msg[1024];
    int ok = 1, same_file, same_buf;

    CHECK(dlsm_lattice_new_box(NX, NY, NZ, d, &lat));
    CHECK(dlsm_lattice_num_particles(lat, &n));
    CHECK(dlsm_lattice_cut_rectangle(lat, DLSM_AXIS_Y, ymid, notch_lo, notch_hi, &n_cut));
    CHECK(dlsm_lattice_set_breakable_plane(lat, DLSM_AXIS_Y, ymid));
    CHECK(dlsm_lattice_new_law(lat, DLSM_LAW_RDF, 75e6, 300.0, 0.0, 0.536, &rdf, &law));
    CHECK(dlsm_lattice_set_law(lat, law));
    dlsm_law_free(law);
    law = NULL;
    CHECK(dlsm_lattice_set_fracture(lat, 1));
    if (pull_face(lat, 0, -vel) || pull_face(lat, 1, vel)) goto fail;
    CHECK(dlsm_lattice_critical_dt(lat, &dt_crit));
    CHECK(dlsm_lattice_set_dt(lat, 0.5 * dt_crit));
    CHECK(dlsm_lattice_step(lat, FIRST));
    CHECK(dlsm_lattice_num_broken(lat, &broken_at_save));

    /* Save: to a file, and to a buffer sized by a first call. */
    CHECK(dlsm_lattice_save(lat, PATH));
    if (dlsm_lattice_save_to_buffer(lat, NULL, 0, &bytes) != DLSM_STATUS_BUFFER_TOO_SMALL) {
        fprintf(stderr, "checkpoint_restart: the size query did not say BUFFER_TOO_SMALL\n");
        goto fail;
    }
    m = 6 * n + 6;
    buf = (uint8_t *)malloc(bytes);
    copy = (uint8_t *)malloc(bytes);
    s0 = (double *)malloc(m * sizeof *s0);
    s1 = (double *)malloc(m * sizeof *s1);
    s2 = (double *)malloc(m * sizeof *s2);
    if (buf == NULL || copy == NULL || s0 == NULL || s1 == NULL || s2 == NULL) goto fail;
    CHECK(dlsm_lattice_save_to_buffer(lat, buf, bytes, &again));

    /* The original goes on; the two loaded lattices run the same steps. */
    CHECK(dlsm_lattice_step(lat, REST));
    CHECK(dlsm_lattice_load(PATH, &from_file));
    CHECK(dlsm_lattice_step(from_file, REST));
    CHECK(dlsm_lattice_load_from_buffer(buf, bytes, &from_buf));
    CHECK(dlsm_lattice_set_threads(from_buf, 2));
    CHECK(dlsm_lattice_step(from_buf, REST));
    if (snapshot(lat, n, s0) || snapshot(from_file, n, s1) || snapshot(from_buf, n, s2))
        goto fail;
    same_file = memcmp(s0, s1, m * sizeof *s0) == 0;
    same_buf = memcmp(s0, s2, m * sizeof *s0) == 0;
    printf("bytes = %zu broken_at_save = %zu broken_at_end = %.0f\n", bytes, broken_at_save,
           s0[6 * n + 5]);
    printf("same_file = %d same_buffer_2threads = %d\n", same_file, same_buf);
    ok = ok && again == bytes && same_file && same_buf && broken_at_save > 0 &&
         s0[6 * n + 5] > (double)broken_at_save;

    /* Damaged checkpoints: refused with a status and a message, never a crash. */
    memcpy(copy, buf, bytes);
    copy[bytes / 2] ^= 0xff;
    ok = refused(copy, bytes, "flipped", "checksum mismatch") && ok;
    ok = refused(buf, bytes - 1, "truncated", "truncated at byte") && ok;
    if (dlsm_lattice_load("target/no_such_checkpoint.ckpt", &missing) !=
            DLSM_STATUS_INVALID_ARGUMENT ||
        missing != NULL) {
        ok = 0;
    } else if (dlsm_last_error_message(msg, sizeof msg, &again) == DLSM_STATUS_OK) {
        printf("missing: %s\n", msg);
    }
    remove(PATH);

    dlsm_lattice_free(lat);
    dlsm_lattice_free(from_file);
    dlsm_lattice_free(from_buf);
    free(buf);
    free(copy);
    free(s0);
    free(s1);
    free(s2);
    if (!ok) {
        fprintf(stderr, "checkpoint_restart: a check failed\n");
        return 1;
    }
    printf("checkpoint_restart: OK\n");
    return 0;

fail:
    dlsm_lattice_free(lat);
    dlsm_lattice_free(from_file);
    dlsm_lattice_free(from_buf);
    free(buf);
    free(copy);
    free(s0);
    free(s1);
    free(s2);
    return 1;
}
