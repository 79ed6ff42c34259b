/* errors.c: how the dlsm C API reports errors.
 *
 * Passes bad arguments on purpose and prints, for each case,
 *   case <name>: status = <DLSM_STATUS_... name> "<dlsm_status_str text>" (<int>): <message>
 * where <message> is the thread's last error message, fetched with the two-call pattern
 * (ask dlsm_last_error_message for the size, allocate, fetch). Also checks that
 * dlsm_lattice_free(NULL) / dlsm_law_free(NULL) are accepted and keep the last error, that a
 * failed call changes nothing, and that the header macros match the library's versions.
 * Prints "errors: OK" at the end only when every case returned the status it should. */
#include "dlsm.h"
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int n_bad = 0;

/* The enumerator name of a status (dlsm_status_str gives a readable text instead). */
static const char *status_name(dlsm_status st) {
    switch (st) {
    case DLSM_STATUS_OK: return "DLSM_STATUS_OK";
    case DLSM_STATUS_NULL_ARGUMENT: return "DLSM_STATUS_NULL_ARGUMENT";
    case DLSM_STATUS_INVALID_ARGUMENT: return "DLSM_STATUS_INVALID_ARGUMENT";
    case DLSM_STATUS_BUFFER_TOO_SMALL: return "DLSM_STATUS_BUFFER_TOO_SMALL";
    case DLSM_STATUS_INVALID_STATE: return "DLSM_STATUS_INVALID_STATE";
    case DLSM_STATUS_NUMERICAL: return "DLSM_STATUS_NUMERICAL";
    case DLSM_STATUS_INTERNAL: return "DLSM_STATUS_INTERNAL";
    default: return "DLSM_STATUS_UNKNOWN";
    }
}

/* The calling thread's last error message by the two-call pattern; free() the result.
 * Returns NULL (and counts a failure) if the pattern does not behave as documented. */
static char *last_error(void) {
    size_t need = 0;
    char *msg;
    if (dlsm_last_error_message(NULL, 0, &need) != DLSM_STATUS_BUFFER_TOO_SMALL || need == 0) {
        fprintf(stderr, "errors: sizing call of dlsm_last_error_message misbehaved\n");
        ++n_bad;
        return NULL;
    }
    msg = (char *)malloc(need);
    if (msg == NULL) return NULL;
    if (dlsm_last_error_message(msg, need, &need) != DLSM_STATUS_OK) {
        fprintf(stderr, "errors: fetching call of dlsm_last_error_message failed\n");
        ++n_bad;
        free(msg);
        return NULL;
    }
    return msg;
}

/* Print one case and check its status. Returns the message (free() it) for further checks. */
static char *report(const char *name, dlsm_status st, dlsm_status expected) {
    char *msg = last_error();
    printf("case %s: status = %s \"%s\" (%d): %s\n", name, status_name(st), dlsm_status_str(st),
           (int)st, msg != NULL ? msg : "<no message>");
    if (st != expected) {
        fprintf(stderr, "errors: case %s returned %s, expected %s\n", name, status_name(st),
                status_name(expected));
        ++n_bad;
    }
    if (st != DLSM_STATUS_OK && (msg == NULL || msg[0] == '\0')) {
        fprintf(stderr, "errors: case %s gave no message\n", name);
        ++n_bad;
    }
    return msg;
}

static void expect(dlsm_status st, dlsm_status expected, const char *name) {
    free(report(name, st, expected));
}

/* A setup call that must succeed. */
static int setup_ok(dlsm_status st, const char *what) {
    if (st == DLSM_STATUS_OK) return 1;
    {
        char *msg = last_error();
        fprintf(stderr, "errors: setup %s failed (%s): %s\n", what, dlsm_status_str(st),
                msg != NULL ? msg : "");
        free(msg);
    }
    ++n_bad;
    return 0;
}

static void check(int ok, const char *name, const char *detail) {
    printf("check %s: %s%s%s\n", name, ok ? "ok" : "FAILED", detail[0] ? ": " : "", detail);
    if (!ok) ++n_bad;
}

static int all_finite(const double *v, size_t n) {
    size_t i;
    for (i = 0; i < n; ++i)
        if (!isfinite(v[i])) return 0;
    return 1;
}

static void lattice_cases(void) {
    const double d = 1e-4;
    dlsm_lattice *lat = NULL, *unused = NULL;
    double small[3], dt_crit = 0.0, *pos = NULL, *u = NULL;
    size_t n = 0, count = 0, needed = 0, bad_idx[2], one[1] = {0};
    char *msg, detail[256];
    uint64_t steps = 1;

    /* Creation. */
    expect(dlsm_lattice_new_box(4, 4, 4, d, NULL), DLSM_STATUS_NULL_ARGUMENT, "new_box_null_out");
    expect(dlsm_lattice_new_box(4, 4, 4, NAN, &unused), DLSM_STATUS_INVALID_ARGUMENT,
           "new_box_nan_spacing");
    expect(dlsm_lattice_new_box(0, 4, 4, d, &unused), DLSM_STATUS_INVALID_ARGUMENT,
           "new_box_zero_size");
    expect(dlsm_lattice_new_from_points(NULL, 8, d, 0.0, &unused), DLSM_STATUS_NULL_ARGUMENT,
           "new_from_points_null_xyz");
    check(unused == NULL, "failed_creation_leaves_out_untouched", "");
    if (!setup_ok(dlsm_lattice_new_box(4, 4, 4, d, &lat), "dlsm_lattice_new_box")) return;
    if (!setup_ok(dlsm_lattice_num_particles(lat, &n), "dlsm_lattice_num_particles")) goto done;

    /* Material, enums, time step, damping. */
    expect(dlsm_lattice_set_material(lat, 3.09e9, 0.5, 1180.0, DLSM_ALPHA_BULK),
           DLSM_STATUS_INVALID_ARGUMENT, "set_material_poisson_0_5");
    expect(dlsm_lattice_set_material(lat, 3.09e9, 0.35, 1180.0, 7), DLSM_STATUS_INVALID_ARGUMENT,
           "set_material_bad_alpha_convention");
    expect(dlsm_lattice_set_shear_model(lat, -1), DLSM_STATUS_INVALID_ARGUMENT,
           "set_shear_model_bad_enum");
    expect(dlsm_lattice_set_damaged_shear(lat, 3), DLSM_STATUS_INVALID_ARGUMENT,
           "set_damaged_shear_bad_enum");
    expect(dlsm_lattice_set_fit_update(lat, 3), DLSM_STATUS_INVALID_ARGUMENT,
           "set_fit_update_bad_enum");
    /* Every rule is accepted while no bond has left the fit. */
    if (!setup_ok(dlsm_lattice_set_fit_update(lat, DLSM_FIT_UPDATE_FREEZE),
                  "dlsm_lattice_set_fit_update(FREEZE)") ||
        !setup_ok(dlsm_lattice_set_fit_update(lat, DLSM_FIT_UPDATE_FREEZE_MIDSTEP),
                  "dlsm_lattice_set_fit_update(FREEZE_MIDSTEP)"))
        goto done;
    expect(dlsm_lattice_set_law_variable(lat, 3), DLSM_STATUS_INVALID_ARGUMENT,
           "set_law_variable_bad_enum");
    if (!setup_ok(dlsm_lattice_set_law_variable(lat, DLSM_LAW_VARIABLE_TENSILE_NORM),
                  "dlsm_lattice_set_law_variable(TENSILE_NORM)") ||
        !setup_ok(dlsm_lattice_set_law_variable(lat, DLSM_LAW_VARIABLE_NORM),
                  "dlsm_lattice_set_law_variable(NORM)"))
        goto done;
    expect(dlsm_lattice_energy_created(lat, NULL), DLSM_STATUS_NULL_ARGUMENT,
           "energy_created_null_out");
    expect(dlsm_lattice_set_energy_payback(lat, 2), DLSM_STATUS_INVALID_ARGUMENT,
           "set_energy_payback_not_a_flag");
    expect(dlsm_lattice_energy_payback(NULL, NULL, NULL, NULL), DLSM_STATUS_NULL_ARGUMENT,
           "energy_payback_null_lattice");
    if (!setup_ok(dlsm_lattice_critical_dt(lat, &dt_crit), "dlsm_lattice_critical_dt")) goto done;
    expect(dlsm_lattice_set_dt(lat, 2.0 * dt_crit), DLSM_STATUS_INVALID_ARGUMENT,
           "set_dt_above_critical");
    expect(dlsm_lattice_set_dt(lat, NAN), DLSM_STATUS_INVALID_ARGUMENT, "set_dt_nan");
    expect(dlsm_lattice_set_damping(lat, 0.0, 1.0), DLSM_STATUS_INVALID_ARGUMENT,
           "set_damping_local_1");
    expect(dlsm_lattice_critical_dt(lat, NULL), DLSM_STATUS_NULL_ARGUMENT, "critical_dt_null_out");

    /* Undersized buffer: the message states the size needed (3 N doubles). */
    msg = report("positions_buffer_too_small", dlsm_lattice_positions(lat, small, 3, &needed),
                 DLSM_STATUS_BUFFER_TOO_SMALL);
    snprintf(detail, sizeof detail, "%zu", 3 * n);
    check(msg != NULL && strstr(msg, detail) != NULL, "buffer_message_states_size", detail);
    free(msg);
    snprintf(detail, sizeof detail, "needed = %zu", needed);
    check(needed == 3 * n, "buffer_too_small_sets_needed", detail);
    expect(dlsm_lattice_positions(lat, NULL, 3 * n, &needed), DLSM_STATUS_NULL_ARGUMENT,
           "positions_null_buffer");
    expect(dlsm_lattice_positions(lat, small, 3, NULL), DLSM_STATUS_NULL_ARGUMENT,
           "positions_null_needed");
    /* ABI 2 booleans are int32_t 0 or 1: anything else is refused. */
    expect(dlsm_lattice_set_fracture(lat, 2), DLSM_STATUS_INVALID_ARGUMENT,
           "set_fracture_not_a_flag");

    /* The two-call pattern of a selection: capacity 0 gives the count. */
    msg = report("select_face_count", dlsm_lattice_select_face(lat, DLSM_AXIS_X, 1, NULL, 0, &count),
                 DLSM_STATUS_BUFFER_TOO_SMALL);
    snprintf(detail, sizeof detail, "count = %zu", count);
    check(count == 16, "select_face_count_written", detail);
    free(msg);
    expect(dlsm_lattice_select_face(lat, 3, 0, NULL, 0, &count), DLSM_STATUS_INVALID_ARGUMENT,
           "select_face_bad_axis");
    expect(dlsm_lattice_select_face(lat, DLSM_AXIS_X, 2, NULL, 0, &count),
           DLSM_STATUS_INVALID_ARGUMENT, "select_face_bad_upper");

    /* Prescriptions: bad axis, bad kind, NaN value, index out of range. */
    expect(dlsm_lattice_prescribe(lat, one, 1, -1, DLSM_BC_VALUE, 0.0),
           DLSM_STATUS_INVALID_ARGUMENT, "prescribe_bad_axis");
    expect(dlsm_lattice_prescribe(lat, one, 1, DLSM_AXIS_X, 5, 0.0), DLSM_STATUS_INVALID_ARGUMENT,
           "prescribe_bad_kind");
    expect(dlsm_lattice_prescribe(lat, one, 1, DLSM_AXIS_X, DLSM_BC_VALUE, NAN),
           DLSM_STATUS_INVALID_ARGUMENT, "prescribe_nan_value");
    expect(dlsm_lattice_prescribe(lat, NULL, 1, DLSM_AXIS_X, DLSM_BC_VALUE, 0.0),
           DLSM_STATUS_NULL_ARGUMENT, "prescribe_null_particles");
    /* Particle 0 is valid and listed first: a VALUE would move it at once, so a failed call
     * that still touched it would show in the displacements. */
    bad_idx[0] = 0;
    bad_idx[1] = n + 5;
    expect(dlsm_lattice_prescribe(lat, bad_idx, 2, DLSM_AXIS_X, DLSM_BC_VALUE, 1e-6),
           DLSM_STATUS_INVALID_ARGUMENT, "prescribe_index_out_of_range");
    u = (double *)malloc(3 * n * sizeof *u);
    pos = (double *)malloc(3 * n * sizeof *pos);
    if (u == NULL || pos == NULL) goto done;
    if (!setup_ok(dlsm_lattice_displacements(lat, u, 3 * n, &needed), "dlsm_lattice_displacements"))
        goto done;
    check(u[0] == 0.0, "failed_prescribe_changed_nothing", "");
    expect(dlsm_lattice_set_displacements(lat, u, n - 1), DLSM_STATUS_INVALID_ARGUMENT,
           "set_displacements_wrong_count");

    /* A NULL lattice. */
    expect(dlsm_lattice_step(NULL, 1), DLSM_STATUS_NULL_ARGUMENT, "step_null_lattice");

    /* Runaway: velocities that move every particle by 0.2 spacing in one step. */
    {
        double dt = 0.0;
        size_t i;
        if (!setup_ok(dlsm_lattice_get_dt(lat, &dt), "dlsm_lattice_get_dt")) goto done;
        for (i = 0; i < 3 * n; ++i) u[i] = (i % 3 == 0) ? 0.2 * d / dt : 0.0;
        if (!setup_ok(dlsm_lattice_set_velocities(lat, u, n), "dlsm_lattice_set_velocities"))
            goto done;
        expect(dlsm_lattice_step(lat, 10), DLSM_STATUS_NUMERICAL, "step_instability");
        if (!setup_ok(dlsm_lattice_displacements(lat, pos, 3 * n, &needed), "dlsm_lattice_displacements") ||
            !setup_ok(dlsm_lattice_steps(lat, &steps), "dlsm_lattice_steps"))
            goto done;
        snprintf(detail, sizeof detail, "steps = %llu", (unsigned long long)steps);
        check(all_finite(pos, 3 * n) && steps == 0, "state_finite_after_instability", detail);
        for (i = 0; i < 3 * n; ++i) u[i] = 0.0;
        if (!setup_ok(dlsm_lattice_set_velocities(lat, u, n), "dlsm_lattice_set_velocities") ||
            !setup_ok(dlsm_lattice_set_displacements(lat, u, n), "dlsm_lattice_set_displacements"))
            goto done;
    }

    /* A static solve given one iteration only: no convergence. */
    {
        size_t face[16], i;
        if (!setup_ok(dlsm_lattice_select_face(lat, DLSM_AXIS_X, 0, face, 16, &count),
                      "dlsm_lattice_select_face"))
            goto done;
        for (i = 0; i < 3; ++i)
            if (!setup_ok(dlsm_lattice_prescribe(lat, face, count, (int32_t)i, DLSM_BC_VALUE, 0.0),
                          "dlsm_lattice_prescribe"))
                goto done;
        if (!setup_ok(dlsm_lattice_select_face(lat, DLSM_AXIS_X, 1, face, 16, &count),
                      "dlsm_lattice_select_face") ||
            !setup_ok(dlsm_lattice_prescribe(lat, face, count, DLSM_AXIS_X, DLSM_BC_VALUE, 1e-7),
                      "dlsm_lattice_prescribe"))
            goto done;
        expect(dlsm_lattice_static_solve(lat, 1e-12, 1, NULL, NULL), DLSM_STATUS_NUMERICAL,
               "static_solve_not_converged");
    }

    /* _free(NULL) is accepted and keeps the last error. */
    {
        char *before, *after;
        (void)dlsm_lattice_set_dt(lat, -1.0);
        before = last_error();
        dlsm_lattice_free(NULL);
        dlsm_law_free(NULL);
        after = last_error();
        check(before != NULL && after != NULL && before[0] != '\0' && strcmp(before, after) == 0,
              "free_null_keeps_last_error", after != NULL ? after : "");
        free(before);
        free(after);
    }

    /* A loaded cut: the rectangle is required, the axis checked, and nothing is cut on failure. */
    {
        const double lo[3] = {-1.0, 0.0, -1.0}, hi[3] = {1.0, 0.0, 1.0};
        size_t n_cut = 99, cut_total = 99;
        double energy = -1.0;
        expect(dlsm_lattice_cut_rectangle_loaded(lat, DLSM_AXIS_Y, 1.5 * d, NULL, hi, &n_cut,
                                                 &energy),
               DLSM_STATUS_NULL_ARGUMENT, "cut_loaded_null_lo");
        expect(dlsm_lattice_cut_rectangle_loaded(lat, 3, 1.5 * d, lo, hi, &n_cut, &energy),
               DLSM_STATUS_INVALID_ARGUMENT, "cut_loaded_bad_axis");
        expect(dlsm_lattice_cut_rectangle_loaded(lat, DLSM_AXIS_Y, NAN, lo, hi, &n_cut, &energy),
               DLSM_STATUS_INVALID_ARGUMENT, "cut_loaded_nan_plane");
        check(n_cut == 99 && energy == -1.0, "cut_loaded_outputs_untouched_on_failure", "");
        if (dlsm_lattice_num_cut(lat, &cut_total) == DLSM_STATUS_OK) {
            check(cut_total == 0, "cut_loaded_nothing_cut_on_failure", "");
        }
    }

done:
    dlsm_lattice_free(lat);
    free(u);
    free(pos);
}

static void law_cases(void) {
    const double kn = 2.204e5, E = 3.09e9, smax = 75e6, gf = 300.0, l = 1e-4, d2 = 0.536;
    const dlsm_rate_params rdf = {40.0, 5.0, 4.0, 0.2, 0.0};
    const dlsm_rate_params zero_ref = {0.0, 5.0, 4.0, 0.2, 0.0};
    dlsm_law *law = NULL;

    /* l* = 0.4 mm: delta1 = s / u* comes out above delta2, so Eqs. 12-14 have no solution. */
    expect(dlsm_law_new_from_material(DLSM_LAW_RDF, kn, E, smax, gf, 4e-4, 0.0, d2, &rdf, &law),
           DLSM_STATUS_INVALID_ARGUMENT, "law_delta1_ge_delta2");
    expect(dlsm_law_new_from_material(DLSM_LAW_RDF, kn, E, smax, -gf, l, 0.0, d2, &rdf, &law),
           DLSM_STATUS_INVALID_ARGUMENT, "law_negative_gf");
    expect(dlsm_law_new_from_material(DLSM_LAW_RDF, kn, E, NAN, gf, l, 0.0, d2, &rdf, &law),
           DLSM_STATUS_INVALID_ARGUMENT, "law_nan_sigma_max");
    expect(dlsm_law_new_from_material(DLSM_LAW_RDF, kn, E, smax, gf, l, 0.0, d2, &zero_ref, &law),
           DLSM_STATUS_INVALID_ARGUMENT, "law_zero_reference_rate");
    expect(dlsm_law_new_from_material(9, kn, E, smax, gf, l, 0.0, d2, &rdf, &law),
           DLSM_STATUS_INVALID_ARGUMENT, "law_bad_kind");
    expect(dlsm_law_new_from_material(DLSM_LAW_RDF, kn, E, smax, gf, l, 0.0, d2, NULL, &law),
           DLSM_STATUS_NULL_ARGUMENT, "law_null_rate");
    check(law == NULL, "failed_law_creation_leaves_out_untouched", "");
    dlsm_law_free(law);
}

int main(void) {
    char detail[256];
    const uint32_t header_version =
        DLSM_VERSION_MAJOR * 10000u + DLSM_VERSION_MINOR * 100u + DLSM_VERSION_PATCH;
    snprintf(detail, sizeof detail, "header %u.%u.%u (%u) ABI %u, library %u ABI %u",
             (unsigned)DLSM_VERSION_MAJOR, (unsigned)DLSM_VERSION_MINOR,
             (unsigned)DLSM_VERSION_PATCH, (unsigned)header_version, (unsigned)DLSM_ABI_VERSION,
             (unsigned)dlsm_version(), (unsigned)dlsm_abi_version());
    check(header_version == dlsm_version() && DLSM_ABI_VERSION == dlsm_abi_version(),
          "header_matches_library", detail);

    lattice_cases();
    law_cases();

    if (n_bad != 0) {
        printf("errors: %d check(s) FAILED\n", n_bad);
        return 1;
    }
    printf("errors: OK\n");
    return 0;
}
