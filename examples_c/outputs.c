/* outputs.c: what a host reads per particle and per bond, and the VTK snapshot.
 *
 * A 9 x 9 x 9 block (d = 0.1 mm, E = 3.09 GPa, nu = 0.2, bulk alpha) is given the homogeneous
 * uniaxial-stress stretch u = e (x, -nu y, -nu z), e = 1e-4. The centre particle's stress
 * (dlsm_lattice_stresses, two-call pattern) must be sigma_xx = E e within 2 % and nothing
 * else; every bond's normal force (dlsm_lattice_bond_normal_forces) must be k_n u_n; every
 * bond's damage 0 and state virgin. A pre-crack then cuts the bonds crossing x = 4.5 d in the
 * lower half, and the snapshot is written with dlsm_lattice_write_vtk (the cut bonds are its
 * line cells); writing into a directory that does not exist must be refused with a message.
 * Printed:
 *   sigma_xx_over_Ee = <ratio> other_over_Ee = <largest other component over E e>
 *   bond_force_error = <largest |force - k_n u_n|, N>
 *   cut = <bonds> vtk_bytes = <size>
 *   bad path: <message>
 * and "outputs: OK" when every check held. */
#include "dlsm.h"
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#define N 9
#define D 1e-4
#define E 3.09e9
#define NU 0.2
#define STRETCH 1e-4
#define PATH "target/outputs_example.vtk"

/* The type of a bond's end in dlsm_lattice_bonds (ABI 2: every index is a size_t). */
typedef size_t bond_end;

static int failed(dlsm_status st, const char *what) {
    char msg[1024];
    size_t need = 0;
    if (st == DLSM_STATUS_OK) return 0;
    if (dlsm_last_error_message(msg, sizeof msg, &need) != DLSM_STATUS_OK) msg[0] = '\0';
    fprintf(stderr, "outputs: %s failed (%s): %s\n", what, dlsm_status_str(st), msg);
    return 1;
}

#define CHECK(call)                           \
    do {                                      \
        if (failed((call), #call)) goto fail; \
    } while (0)

int main(void) {
    dlsm_lattice *lat = NULL;
    double *x = NULL, *u = NULL, *sig = NULL, *force = NULL, *damage = NULL;
    bond_end *ij = NULL;
    dlsm_bond_state *states = NULL;
    size_t np = 0, nb = 0, need = 0, p, b, cut = 0;
    double kn = 0.0, worst_other = 0.0, worst_force = 0.0, ratio;
    int ok = 1;
    char msg[1024];
    FILE *f;
    long bytes;
    dlsm_status st;

    CHECK(dlsm_lattice_new_box(N, N, N, D, &lat));
    CHECK(dlsm_lattice_set_material(lat, E, NU, 1180.0, DLSM_ALPHA_BULK));
    CHECK(dlsm_lattice_micro_params(lat, &kn, NULL, NULL, NULL));
    CHECK(dlsm_lattice_num_particles(lat, &np));
    CHECK(dlsm_lattice_num_bonds(lat, &nb));
    x = malloc(3 * np * sizeof *x);
    u = malloc(3 * np * sizeof *u);
    ij = malloc(2 * nb * sizeof *ij);
    if (!x || !u || !ij) goto fail;
    CHECK(dlsm_lattice_positions(lat, x, 3 * np, &need));
    CHECK(dlsm_lattice_bonds(lat, ij, 2 * nb, &need));
    for (p = 0; p < np; p++) {
        u[3 * p] = STRETCH * x[3 * p];
        u[3 * p + 1] = -NU * STRETCH * x[3 * p + 1];
        u[3 * p + 2] = -NU * STRETCH * x[3 * p + 2];
    }
    CHECK(dlsm_lattice_set_displacements(lat, u, np));

    /* Two-call pattern: ask for the size, then fill. */
    st = dlsm_lattice_stresses(lat, NULL, 0, &need);
    if (st != DLSM_STATUS_BUFFER_TOO_SMALL || need != 6 * np) {
        fprintf(stderr, "outputs: size query gave %s, need = %zu\n", dlsm_status_str(st), need);
        goto fail;
    }
    sig = malloc(need * sizeof *sig);
    if (!sig) goto fail;
    CHECK(dlsm_lattice_stresses(lat, sig, need, &need));
    p = (N / 2) + N * ((N / 2) + N * (N / 2));
    ratio = sig[6 * p] / (E * STRETCH);
    for (b = 1; b < 6; b++) {
        double o = fabs(sig[6 * p + b]) / (E * STRETCH);
        if (o > worst_other) worst_other = o;
    }
    ok &= fabs(ratio - 1.0) < 0.02 && worst_other < 0.02;

    force = malloc(nb * sizeof *force);
    damage = malloc(nb * sizeof *damage);
    states = malloc(nb * sizeof *states);
    if (!force || !damage || !states) goto fail;
    CHECK(dlsm_lattice_bond_normal_forces(lat, force, nb, &need));
    CHECK(dlsm_lattice_bond_damage(lat, damage, nb, &need));
    CHECK(dlsm_lattice_bond_states(lat, states, nb, &need));
    for (b = 0; b < nb; b++) {
        size_t i = ij[2 * b], j = ij[2 * b + 1];
        double dx[3], l2 = 0.0, un = 0.0;
        int a;
        for (a = 0; a < 3; a++) {
            dx[a] = x[3 * j + a] - x[3 * i + a];
            l2 += dx[a] * dx[a];
        }
        for (a = 0; a < 3; a++) un += (u[3 * j + a] - u[3 * i + a]) * dx[a] / sqrt(l2);
        if (fabs(force[b] - kn * un) > worst_force) worst_force = fabs(force[b] - kn * un);
        ok &= damage[b] == 0.0 && states[b].broken == 0 && states[b].u_max == 0.0;
    }
    ok &= worst_force < 1e-9 * kn * STRETCH * D;
    printf("sigma_xx_over_Ee = %.6f other_over_Ee = %.2e bond_force_error = %.2e\n",
           ratio, worst_other, worst_force);

    {
        double lo[3] = {-1.0, -1.0, -1.0}, hi[3] = {1.0, 4.0 * D, 1.0};
        CHECK(dlsm_lattice_cut_rectangle(lat, DLSM_AXIS_X, 4.5 * D, lo, hi, &cut));
    }
    CHECK(dlsm_lattice_write_vtk(lat, PATH));
    f = fopen(PATH, "rb");
    if (!f) goto fail;
    fseek(f, 0, SEEK_END);
    bytes = ftell(f);
    fclose(f);
    remove(PATH);
    printf("cut = %zu vtk_bytes = %ld\n", cut, bytes);
    ok &= cut > 0 && bytes > (long)(100 * np);

    st = dlsm_lattice_write_vtk(lat, "target/no such directory/x.vtk");
    if (dlsm_last_error_message(msg, sizeof msg, &need) != DLSM_STATUS_OK) msg[0] = '\0';
    printf("bad path: %s\n", msg);
    ok &= st == DLSM_STATUS_INVALID_ARGUMENT;

    free(x), free(u), free(ij), free(sig), free(force), free(damage), free(states);
    dlsm_lattice_free(lat);
    if (!ok) {
        fprintf(stderr, "outputs: a check failed\n");
        return 1;
    }
    printf("outputs: OK\n");
    return 0;
fail:
    free(x), free(u), free(ij), free(sig), free(force), free(damage), free(states);
    dlsm_lattice_free(lat);
    return 1;
}
