/* threads.c: concurrent use of the C API from two host threads (pthreads).
 *
 * 1. Two lattices, each used by one thread only, stepped at the same time: a notched block
 *    pulled apart with the RD-F law (two worker threads of its own for the first lattice, one
 *    for the second, at different pull speeds). Each ends bit for bit where the same lattice
 *    stepped alone on the main thread ends: displacements, velocities, the broken-bond log and
 *    the energy account.
 * 2. One law shared by two threads that evaluate batches of bonds with it at once
 *    (`dlsm_law_eval_batch` reads the law only): each thread's results equal the serial ones
 *    bit for bit.
 * 3. Freeing the lattices joins their worker threads: on Linux the process has one thread
 *    left (`/proc/self/task`), and had more while the lattices lived.
 *
 * What stays the caller's job (docs/reliability.md): one lattice is never used by two threads
 * at once; a law may be read by any number of threads, and freed by one when none uses it.
 */
#define _POSIX_C_SOURCE 200809L
#include "dlsm.h"

#include <dirent.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define NX 20
#define NY 12
#define NZ 2
#define STEPS 1500
#define BOND_BATCH 32
#define LAW_ROUNDS 400

static int failed(dlsm_status st, const char *what) {
    char msg[1024];
    size_t need = 0;
    if (st == DLSM_STATUS_OK) return 0;
    if (dlsm_last_error_message(msg, sizeof msg, &need) != DLSM_STATUS_OK) msg[0] = '\0';
    fprintf(stderr, "threads: %s failed (%s): %s\n", what, dlsm_status_str(st), msg);
    return 1;
}

#define CHECK(call)                           \
    do {                                      \
        if (failed((call), #call)) goto fail; \
    } while (0)

/* ---- 1. two lattices in two threads ---------------------------------------------------- */

/* What a run leaves: its state, its broken-bond log and its energies. */
typedef struct {
    size_t n, n_broken;
    double *u, *v;
    dlsm_broken_bond *log;
    double energy[5];
    uint64_t steps;
} outcome;

typedef struct {
    size_t threads; /* the lattice's own worker threads */
    double vel;     /* pull speed of each y face (m/s) */
    dlsm_lattice *lat;
    outcome out;
    int rc;
} job;

static void outcome_free(outcome *o) {
    free(o->u);
    free(o->v);
    free(o->log);
    memset(o, 0, sizeof *o);
}

static int pull_face(dlsm_lattice *lat, int32_t upper, double vel) {
    size_t n = 0, *face = NULL;
    int rc = 1;
    if (dlsm_lattice_select_face(lat, DLSM_AXIS_Y, upper, NULL, 0, &n) !=
        DLSM_STATUS_BUFFER_TOO_SMALL)
        return 1;
    face = (size_t *)malloc(n * sizeof *face);
    if (face == NULL) return 1;
    if (!failed(dlsm_lattice_select_face(lat, DLSM_AXIS_Y, upper, face, n, &n), "select_face") &&
        !failed(dlsm_lattice_prescribe(lat, face, n, DLSM_AXIS_Y, DLSM_BC_VELOCITY, vel),
                "prescribe"))
        rc = 0;
    free(face);
    return rc;
}

/* A notched block with the RD-F law, fracture on, both y faces pulled apart at `vel`. */
static int make_lattice(job *j) {
    const double d = 1e-4, ymid = 5.5e-4;
    const double lo[3] = {-1.0, 0.0, -1.0}, hi[3] = {5.5e-4, 0.0, 1.0};
    const dlsm_rate_params rdf = {40.0, 5.0, 4.0, 0.2, 0.0};
    dlsm_law *law = NULL;
    size_t n_cut = 0;
    double dt_crit = 0.0;
    j->lat = NULL;
    CHECK(dlsm_lattice_new_box(NX, NY, NZ, d, &j->lat));
    CHECK(dlsm_lattice_set_threads(j->lat, j->threads));
    CHECK(dlsm_lattice_cut_rectangle(j->lat, DLSM_AXIS_Y, ymid, lo, hi, &n_cut));
    CHECK(dlsm_lattice_set_breakable_plane(j->lat, DLSM_AXIS_Y, ymid));
    CHECK(dlsm_lattice_new_law(j->lat, DLSM_LAW_RDF, 75e6, 300.0, 0.0, 0.536, &rdf, &law));
    CHECK(dlsm_lattice_set_law(j->lat, law));
    dlsm_law_free(law);
    law = NULL;
    CHECK(dlsm_lattice_set_fracture(j->lat, 1));
    if (pull_face(j->lat, 0, -j->vel) || pull_face(j->lat, 1, j->vel)) goto fail;
    CHECK(dlsm_lattice_critical_dt(j->lat, &dt_crit));
    CHECK(dlsm_lattice_set_dt(j->lat, 0.5 * dt_crit));
    return 0;
fail:
    dlsm_law_free(law);
    dlsm_lattice_free(j->lat);
    j->lat = NULL;
    return 1;
}

/* Step the job's lattice and record its outcome (the lattice stays alive). */
static void *run_job(void *arg) {
    job *j = (job *)arg;
    outcome *o = &j->out;
    size_t written = 0, needed = 0;
    j->rc = 1;
    CHECK(dlsm_lattice_step(j->lat, STEPS));
    CHECK(dlsm_lattice_num_particles(j->lat, &o->n));
    CHECK(dlsm_lattice_num_broken(j->lat, &o->n_broken));
    CHECK(dlsm_lattice_steps(j->lat, &o->steps));
    o->u = (double *)malloc(3 * o->n * sizeof(double));
    o->v = (double *)malloc(3 * o->n * sizeof(double));
    o->log = (dlsm_broken_bond *)calloc(o->n_broken + 1, sizeof(dlsm_broken_bond));
    if (o->u == NULL || o->v == NULL || o->log == NULL) goto fail;
    CHECK(dlsm_lattice_displacements(j->lat, o->u, 3 * o->n, &needed));
    CHECK(dlsm_lattice_velocities(j->lat, o->v, 3 * o->n, &needed));
    CHECK(dlsm_lattice_broken_bonds(j->lat, 0, o->log, o->n_broken, &written));
    if (written != o->n_broken) goto fail;
    CHECK(dlsm_lattice_energy_audit(j->lat, &o->energy[0], &o->energy[1], &o->energy[2],
                                    &o->energy[3], &o->energy[4]));
    {
        /* The other parallel passes, for the thread count of part 3: each must run in the
         * lattice's own pool (rayon's global one would leave threads behind). */
        double *buf = (double *)malloc(6 * o->n * sizeof(double)), e[4];
        size_t it = 0;
        double res = 0.0;
        if (buf == NULL) goto fail;
        if (failed(dlsm_lattice_strains(j->lat, buf, 6 * o->n, &needed), "strains") ||
            failed(dlsm_lattice_internal_forces(j->lat, buf, 3 * o->n, &needed), "internal_forces") ||
            failed(dlsm_lattice_energies(j->lat, &e[0], &e[1], &e[2], &e[3]), "energies")) {
            free(buf);
            goto fail;
        }
        free(buf);
        CHECK(dlsm_lattice_set_fracture(j->lat, 0));
        (void)dlsm_lattice_static_solve(j->lat, 1e-3, 5, &it, &res); /* need not converge */
    }
    j->rc = 0;
fail:
    return NULL;
}

static int same_outcome(const outcome *a, const outcome *b) {
    return a->n == b->n && a->n_broken == b->n_broken && a->steps == b->steps &&
           memcmp(a->u, b->u, 3 * a->n * sizeof(double)) == 0 &&
           memcmp(a->v, b->v, 3 * a->n * sizeof(double)) == 0 &&
           memcmp(a->log, b->log, a->n_broken * sizeof(dlsm_broken_bond)) == 0 &&
           memcmp(a->energy, b->energy, sizeof a->energy) == 0;
}

/* ---- 2. one law, two threads ----------------------------------------------------------- */

typedef struct {
    const dlsm_law *law;
    double rate;                     /* this thread's loading rate (m/s) */
    double force[LAW_ROUNDS][BOND_BATCH];
    dlsm_bond_state state[BOND_BATCH];
    unsigned broke;
    int rc;
} law_job;

/* Drive BOND_BATCH bonds at staggered rates for LAW_ROUNDS batches of one step each. */
static void *run_law(void *arg) {
    law_job *j = (law_job *)arg;
    const double dt = 1e-8;
    double u_ult = 0.0, u[BOND_BATCH], tangent[BOND_BATCH];
    dlsm_bond_state next[BOND_BATCH];
    int32_t broke[BOND_BATCH];
    int r, b;
    j->rc = 1;
    j->broke = 0;
    CHECK(dlsm_law_params(j->law, &u_ult, NULL, NULL, NULL, NULL, NULL, NULL));
    for (b = 0; b < BOND_BATCH; ++b) CHECK(dlsm_law_state_init(&j->state[b]));
    for (r = 0; r < LAW_ROUNDS; ++r) {
        for (b = 0; b < BOND_BATCH; ++b) u[b] = j->rate * (1.0 + 0.1 * b) * dt * (r + 1);
        CHECK(dlsm_law_eval_batch(j->law, BOND_BATCH, j->state, u, dt, next, j->force[r],
                                  tangent, broke));
        memcpy(j->state, next, sizeof next);
        for (b = 0; b < BOND_BATCH; ++b) j->broke += broke[b];
    }
    (void)u_ult;
    j->rc = 0;
fail:
    return NULL;
}

/* ---- 3. threads of the process --------------------------------------------------------- */

/* Threads of this process (Linux), -1 elsewhere. */
static int process_threads(void) {
#ifdef __linux__
    DIR *dir = opendir("/proc/self/task");
    struct dirent *e;
    int n = 0;
    if (dir == NULL) return -1;
    while ((e = readdir(dir)) != NULL)
        if (e->d_name[0] != '.') ++n;
    closedir(dir);
    return n;
#else
    return -1;
#endif
}

int main(void) {
    static job serial[2], conc[2];
    static law_job law_serial[2], law_conc[2];
    const size_t threads[2] = {2, 1};
    const double vel[2] = {4.0, 3.0};
    const dlsm_rate_params rdf = {40.0, 5.0, 4.0, 0.2, 0.0};
    dlsm_law *law = NULL;
    pthread_t tid[2];
    int i, same_state = 1, same_law = 1, tasks_alive, tasks_after;

    /* 1. The same two runs, first one after the other on this thread, then at once. */
    for (i = 0; i < 2; ++i) {
        serial[i].threads = conc[i].threads = threads[i];
        serial[i].vel = conc[i].vel = vel[i];
        if (make_lattice(&serial[i]) || make_lattice(&conc[i])) goto fail;
    }
    for (i = 0; i < 2; ++i) {
        run_job(&serial[i]);
        if (serial[i].rc) goto fail;
    }
    for (i = 0; i < 2; ++i)
        if (pthread_create(&tid[i], NULL, run_job, &conc[i]) != 0) goto fail;
    for (i = 0; i < 2; ++i) pthread_join(tid[i], NULL);
    tasks_alive = process_threads();
    for (i = 0; i < 2; ++i) {
        if (conc[i].rc) goto fail;
        same_state &= same_outcome(&serial[i].out, &conc[i].out);
        printf("lattice %d: threads = %zu broken = %zu steps = %llu same_as_serial = %d\n", i,
               threads[i], conc[i].out.n_broken, (unsigned long long)conc[i].out.steps,
               same_outcome(&serial[i].out, &conc[i].out));
    }
    same_state &= !same_outcome(&conc[0].out, &conc[1].out); /* the two runs differ */

    /* 2. One law: serial batches, then the same batches from two threads at once. */
    CHECK(dlsm_law_new_from_material(DLSM_LAW_RDF, 2.204e5, 3.09e9, 75e6, 300.0, 1e-4, 0.0,
                                     0.536, &rdf, &law));
    for (i = 0; i < 2; ++i) {
        law_serial[i].law = law_conc[i].law = law;
        law_serial[i].rate = law_conc[i].rate = i == 0 ? 20.0 : 60.0;
        run_law(&law_serial[i]);
        if (law_serial[i].rc) goto fail;
    }
    for (i = 0; i < 2; ++i)
        if (pthread_create(&tid[i], NULL, run_law, &law_conc[i]) != 0) goto fail;
    for (i = 0; i < 2; ++i) pthread_join(tid[i], NULL);
    for (i = 0; i < 2; ++i) {
        if (law_conc[i].rc) goto fail;
        same_law &= memcmp(law_serial[i].force, law_conc[i].force, sizeof law_conc[i].force) == 0 &&
                    memcmp(law_serial[i].state, law_conc[i].state, sizeof law_conc[i].state) == 0 &&
                    law_serial[i].broke == law_conc[i].broke;
        printf("law thread %d: rate = %g m/s broke = %u same_as_serial = %d\n", i,
               law_conc[i].rate, law_conc[i].broke, same_law);
    }
    dlsm_law_free(law);
    law = NULL;

    /* 3. Freeing the lattices joins their workers. */
    for (i = 0; i < 2; ++i) {
        dlsm_lattice_free(serial[i].lat);
        dlsm_lattice_free(conc[i].lat);
        serial[i].lat = conc[i].lat = NULL;
        outcome_free(&serial[i].out);
        outcome_free(&conc[i].out);
    }
    tasks_after = process_threads();
    printf("same_state = %d same_law = %d\n", same_state, same_law);
    printf("tasks_alive = %d tasks_after_free = %d\n", tasks_alive, tasks_after);
    if (!same_state || !same_law) {
        fprintf(stderr, "threads: concurrent results differ from the serial ones\n");
        return 1;
    }
    /* Four lattices with 2 + 1 + 2 + 1 workers and this thread: 7 while they lived. */
    if (tasks_after != -1 && (tasks_after != 1 || tasks_alive < 7)) {
        fprintf(stderr, "threads: %d threads while the lattices lived, %d after freeing them\n",
                tasks_alive, tasks_after);
        return 1;
    }
    printf("threads: OK\n");
    return 0;
fail:
    dlsm_law_free(law);
    for (i = 0; i < 2; ++i) {
        dlsm_lattice_free(serial[i].lat);
        dlsm_lattice_free(conc[i].lat);
        outcome_free(&serial[i].out);
        outcome_free(&conc[i].out);
    }
    return 1;
}
