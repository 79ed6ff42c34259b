/* mpi_plate.c: a host that owns MPI hands half of its ranks to dlsm (needs dlsm built with the
 * cargo feature `mpi`; compiled with mpicc and run under mpirun by .ci/mpi, skipped by
 * tests/c_examples.rs).
 *
 * The host initialises MPI, splits MPI_COMM_WORLD into two halves (the first ceil(W/2) ranks
 * and the rest) and gives the first half to dlsm as MPI_Comm_c2f(half) through
 * dlsm_lattice_distribute; the other half stands for the host's own work and only meets the
 * first at the final barrier. Each dlsm rank builds the same notched PMMA plate, 64 x 64 x 2
 * particles at d = 0.16 mm (8192 particles: two 4096-particle blocks, so at most two dlsm
 * ranks), a pre-crack of 10 d on the plane y = ymid, the crossing bonds breakable under RD-F,
 * the top and bottom rows pulled at 2 m/s; and a second, serial copy of it. Both step
 * 600 steps at dt = 0.5 x critical; the energies and the broken-bond count of the two must be
 * the same bits. Then the bad inputs: MPI_COMM_NULL (DLSM_STATUS_INVALID_ARGUMENT with a
 * message), a second distribute of the distributed lattice (DLSM_STATUS_INVALID_STATE).
 * Printed on the first rank: ranks = <W> dlsm_ranks = <R> broken = <n> kinetic_J = <x>
 * and "mpi_plate: OK" when every check passed on every rank. MPI_Finalize after the lattices
 * are freed. */
#include "dlsm.h"
#include <mpi.h>
#include <stdio.h>
#include <string.h>

#define NX 64
#define NY 64
#define NZ 2
#define STEPS 600

static int failed(dlsm_status st, const char *what) {
    char msg[1024];
    size_t need = 0;
    if (st == DLSM_STATUS_OK) return 0;
    if (dlsm_last_error_message(msg, sizeof msg, &need) != DLSM_STATUS_OK) msg[0] = '\0';
    fprintf(stderr, "mpi_plate: %s failed (%s): %s\n", what, dlsm_status_str(st), msg);
    return 1;
}

#define CHECK(call)                           \
    do {                                      \
        if (failed((call), #call)) goto fail; \
    } while (0)

static int pull_face(dlsm_lattice *lat, int upper, double vel) {
    size_t n = 0, face[NX * NZ];
    if (dlsm_lattice_select_face(lat, DLSM_AXIS_Y, upper, face, NX * NZ, &n) != DLSM_STATUS_OK)
        return 1;
    return failed(dlsm_lattice_prescribe(lat, face, n, DLSM_AXIS_Y, DLSM_BC_VELOCITY, vel),
                  "dlsm_lattice_prescribe");
}

/* The notched plate, serial. */
static dlsm_lattice *plate(void) {
    const double d = 0.16e-3, ymid = 0.5 * (NY - 1) * d;
    const double lo[3] = {-1.0, 0.0, -1.0}, hi[3] = {10.0 * d, 0.0, 1.0};
    const dlsm_rate_params rdf = {40.0, 5.0, 4.0, 0.2, 0.0};
    dlsm_lattice *lat = NULL;
    dlsm_law *law = NULL;
    size_t cut = 0;
    double dt_crit = 0.0;
    CHECK(dlsm_lattice_new_box(NX, NY, NZ, d, &lat));
    CHECK(dlsm_lattice_cut_rectangle(lat, DLSM_AXIS_Y, ymid, lo, hi, &cut));
    CHECK(dlsm_lattice_set_breakable_plane(lat, DLSM_AXIS_Y, ymid));
    CHECK(dlsm_lattice_new_law(lat, DLSM_LAW_RDF, 75e6, 300.0, 0.0, 0.536, &rdf, &law));
    CHECK(dlsm_lattice_set_law(lat, law));
    dlsm_law_free(law);
    CHECK(dlsm_lattice_set_fracture(lat, 1));
    if (pull_face(lat, 0, -2.0) || pull_face(lat, 1, 2.0)) goto fail;
    CHECK(dlsm_lattice_critical_dt(lat, &dt_crit));
    CHECK(dlsm_lattice_set_dt(lat, 0.5 * dt_crit));
    return lat;
fail:
    dlsm_lattice_free(lat);
    return NULL;
}

/* The energies and the broken count, to compare bit for bit. */
static int state(dlsm_lattice *lat, double e[5], size_t *broken) {
    return failed(dlsm_lattice_energy_audit(lat, &e[0], &e[1], &e[2], &e[3], &e[4]),
                  "dlsm_lattice_energy_audit") ||
           failed(dlsm_lattice_num_broken(lat, broken), "dlsm_lattice_num_broken");
}

int main(int argc, char **argv) {
    int world_rank = 0, world_size = 1, ok = 1, all_ok = 0, half_size = 0, available = 0;
    MPI_Comm half = MPI_COMM_NULL;
    dlsm_lattice *dist = NULL, *serial = NULL;
    MPI_Init(&argc, &argv);
    MPI_Comm_rank(MPI_COMM_WORLD, &world_rank);
    MPI_Comm_size(MPI_COMM_WORLD, &world_size);
    const int first_half = world_rank < (world_size + 1) / 2;
    MPI_Comm_split(MPI_COMM_WORLD, first_half ? 0 : 1, world_rank, &half);
    MPI_Comm_size(half, &half_size);
    if (dlsm_mpi_available(&available) != DLSM_STATUS_OK || available != 1) {
        fprintf(stderr, "mpi_plate: dlsm was built without MPI\n");
        ok = 0;
    } else if (first_half) {
        size_t rank = 9, ranks = 0, first = 0, end = 0, b_dist = 0, b_serial = 1;
        double e_dist[5], e_serial[5];
        dlsm_status st;
        char msg[512];
        size_t need = 0;
        dist = plate();
        serial = plate();
        if (dist == NULL || serial == NULL) goto fail;
        CHECK(dlsm_lattice_distribute(dist, MPI_Comm_c2f(half)));
        CHECK(dlsm_lattice_get_rank(dist, &rank, &ranks, &first, &end));
        if (ranks != (size_t)half_size || first >= end) {
            fprintf(stderr, "mpi_plate: rank %zu of %zu, slab %zu..%zu\n", rank, ranks, first, end);
            goto fail;
        }
        CHECK(dlsm_lattice_step(dist, STEPS));
        CHECK(dlsm_lattice_step(serial, STEPS));
        if (state(dist, e_dist, &b_dist) || state(serial, e_serial, &b_serial)) goto fail;
        if (memcmp(e_dist, e_serial, sizeof e_dist) != 0 || b_dist != b_serial) {
            fprintf(stderr, "mpi_plate: distributed and serial differ (broken %zu / %zu)\n",
                    b_dist, b_serial);
            goto fail;
        }
        /* Bad input: MPI_COMM_NULL, and a second distribute. */
        st = dlsm_lattice_distribute(serial, MPI_Comm_c2f(MPI_COMM_NULL));
        dlsm_last_error_message(msg, sizeof msg, &need);
        if (st != DLSM_STATUS_INVALID_ARGUMENT || strstr(msg, "MPI_COMM_NULL") == NULL) {
            fprintf(stderr, "mpi_plate: MPI_COMM_NULL gave %s: %s\n", dlsm_status_str(st), msg);
            goto fail;
        }
        st = dlsm_lattice_distribute(dist, MPI_Comm_c2f(half));
        if (st != DLSM_STATUS_INVALID_STATE) {
            fprintf(stderr, "mpi_plate: a second distribute gave %s\n", dlsm_status_str(st));
            goto fail;
        }
        if (world_rank == 0)
            printf("ranks = %d dlsm_ranks = %zu broken = %zu kinetic_J = %.9e\n", world_size,
                   ranks, b_dist, e_dist[0]);
        goto done;
    fail:
        ok = 0;
    done:;
    }
    dlsm_lattice_free(dist);
    dlsm_lattice_free(serial);
    MPI_Comm_free(&half); /* the host's communicator: dlsm freed only its duplicate */
    MPI_Allreduce(&ok, &all_ok, 1, MPI_INT, MPI_MIN, MPI_COMM_WORLD);
    if (world_rank == 0 && all_ok) printf("mpi_plate: OK\n");
    MPI_Finalize();
    return all_ok ? 0 : 1;
}
