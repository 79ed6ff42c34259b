/* api_fuzz.c: a libFuzzer target over the whole C API of dlsm (include/dlsm.h).
 *
 * Each input is decoded into a sequence of calls: one byte picks the function (one opcode per
 * exported function, all of them), the bytes after it its arguments. Most arguments are drawn
 * either from a sane value (so that the sequences reach deep states: a lattice with a law,
 * stepped, fractured) or from a hostile one: NULL for each pointer, NaN, +-Inf, 0, -0,
 * negative values, DBL_MAX, subnormals, SIZE_MAX and other huge sizes, out-of-range enums and
 * indices, buffers shorter than the size the call needs (but never shorter than the capacity
 * passed: a lying buffer length is the caller's fault), calls in any order (steps before a
 * law, queries on an empty log, frees of NULL).
 *
 * The harness holds up to two lattices, two laws and one PMMA configuration; a free sets the
 * slot to NULL, so no freed handle is ever passed (that is the caller's fault too). Every call
 * must return a status: a crash, an abort, a sanitizer report (the harness is built with
 * -fsanitize=fuzzer,address,undefined), a leak, a hang over libFuzzer's -timeout or an
 * allocation over -malloc_limit_mb is a finding.
 *
 * Work per input is kept small: lattices of at most 6 x 6 x 6 particles (or 64 points), at
 * most 40 steps per call and 200 static iterations, and PMMA builds or runs only where the
 * harness's own estimate of the plate's size and run is small. Huge sizes are still passed
 * to the creation functions, where they must fail with a status before allocating:
 * sizes whose product passes 2^31 particles always; sizes under that limit that do not fit in
 * memory (1290^3 particles, a 2e-6 m PMMA spacing, a 1e6-layer plate) only with
 * DLSM_FUZZ_UNALLOCATABLE set to 1, since the library aborts on them until fallible allocation
 * (DLSM_STATUS_OUT_OF_MEMORY) is merged.
 *
 * Build and run: fuzz/run.sh <seconds>.
 */
#include "dlsm.h"

#include <dirent.h>
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

/* 1: also pass sizes under the 2^31-particle limit that cannot be allocated (needs fallible
 * allocation in the library, else the process aborts: "memory allocation of ... failed"). */
#ifndef DLSM_FUZZ_UNALLOCATABLE
#define DLSM_FUZZ_UNALLOCATABLE 0
#endif

/* Caps that keep one input well under a second under the sanitizers. */
#define MAX_SIDE 6      /* particles per box side */
#define MAX_POINTS 64   /* points of dlsm_lattice_new_from_points */
#define MAX_STEPS 40    /* steps per dlsm_lattice_step */
#define MAX_ITER 200    /* static solve iterations */
#define MAX_BATCH 64    /* bonds per dlsm_law_eval_batch */
#define MAX_CALLS 64    /* calls per input */
#define MAX_PMMA_PARTICLES 3000.0
#define MAX_PMMA_WORK 3.0e5 /* particles x steps of a dlsm_pmma_run */

/* ---- input decoding ------------------------------------------------------------------ */

typedef struct {
    const uint8_t *p;
    size_t n;
} in_t;

static uint8_t u8(in_t *in) {
    if (in->n == 0) return 0;
    in->n--;
    return *in->p++;
}

static uint64_t u64(in_t *in) {
    uint64_t v = 0;
    for (int i = 0; i < 8; i++) v = (v << 8) | u8(in);
    return v;
}

/* A double: the sane value half of the time, else one of the hostile ones or raw bits. */
static double arg_f(in_t *in, double sane) {
    uint8_t k = u8(in);
    if (k < 128) return sane;
    switch (k % 24) {
    case 0: return NAN;
    case 1: return INFINITY;
    case 2: return -INFINITY;
    case 3: return 0.0;
    case 4: return -0.0;
    case 5: return -sane;
    case 6: return DBL_MAX;
    case 7: return -DBL_MAX;
    case 8: return DBL_MIN;
    case 9: return 5e-324;
    case 10: return 1e-300;
    case 11: return 1e300;
    case 12: return 1e20;
    case 13: return 1e-120;
    case 14: return 1e102;
    case 15: return 1.0;
    case 16: return -1.0;
    case 17: return sane * 1e6;
    case 18: return sane * 1e-6;
    case 19: return sane * (1.0 + (double)u8(in) / 64.0);
    case 20: return sane * (double)(int8_t)u8(in) / 16.0;
    default: {
        uint64_t bits = u64(in);
        double d;
        memcpy(&d, &bits, sizeof d);
        return d;
    }
    }
}

/* A size: the sane one half of the time, else a small, zero, off-by-one or huge one. */
static size_t arg_sz(in_t *in, size_t sane) {
    uint8_t k = u8(in);
    if (k < 128) return sane;
    switch (k % 12) {
    case 0: return 0;
    case 1: return 1;
    case 2: return sane > 0 ? sane - 1 : 0;
    case 3: return sane + 1;
    case 4: return SIZE_MAX;
    case 5: return SIZE_MAX / 2;
    case 6: return (size_t)1 << 31;
    case 7: return (size_t)1 << 32;
    case 8: return SIZE_MAX / 24 + 1; /* overflows 24 x n */
    default: return u8(in);
    }
}

/* A small size for counts the harness must really allocate. */
static size_t arg_small(in_t *in, size_t sane, size_t cap) {
    size_t v = arg_sz(in, sane);
    return v > cap ? u8(in) % (cap + 1) : v;
}

/* An enum: the sane value half of the time, else any value, in range or not. */
static int32_t arg_enum(in_t *in, int32_t sane) {
    uint8_t k = u8(in);
    if (k < 128) return sane;
    switch (k % 8) {
    case 0: return -1;
    case 1: return INT32_MIN;
    case 2: return INT32_MAX;
    case 3: return 7;
    default: return (int32_t)(u8(in) % 8) - 1;
    }
}

/* Whether to pass NULL for a pointer (one time in 16). */
static int null(in_t *in) { return (u8(in) & 15) == 0; }

/* A buffer of `cap` elements of `size` bytes, exactly (ASan sees any write past it), or NULL. */
static void *buf(in_t *in, size_t cap, size_t size) {
    if (null(in)) return NULL;
    return calloc(cap ? cap : 1, size);
}

/* A capacity for a result of `needed` elements: often right, else short, long, or zero. */
static size_t arg_cap(in_t *in, size_t needed) {
    uint8_t k = u8(in);
    if (k < 128) return needed;
    switch (k % 6) {
    case 0: return 0;
    case 1: return needed > 0 ? needed - 1 : 0;
    case 2: return needed + 1;
    case 3: return 1;
    default: return needed / 2;
    }
}

/* ---- statuses ------------------------------------------------------------------------ */

/* DLSM_STATUS_INTERNAL is a caught panic: a bug the library reports instead of crashing. With
 * DLSM_FUZZ_STRICT=1 in the environment it is a finding (the harness aborts and libFuzzer
 * writes the input to fuzz/crashes/); without, it passes as any other status (the library
 * still prints the panic to stderr), until the contract fixes of issue #28 are merged. */
static int strict = -1;

static dlsm_status ST(dlsm_status st) {
    if (st == DLSM_STATUS_INTERNAL) {
        char msg[512];
        size_t need;
        if (strict < 0) strict = getenv("DLSM_FUZZ_STRICT") && atoi(getenv("DLSM_FUZZ_STRICT"));
        if (dlsm_last_error_message(msg, sizeof msg, &need) != DLSM_STATUS_OK) msg[0] = 0;
        if (strict) {
            fprintf(stderr, "api_fuzz: DLSM_STATUS_INTERNAL: %s\n", msg);
            abort();
        }
    }
    return st;
}

/* ---- the harness's handles ----------------------------------------------------------- */

static dlsm_lattice *lat[2];
static dlsm_law *law[2];
static dlsm_pmma_config *cfg;
/* What the harness set on the configuration, for its estimate of a build's size. */
static double cfg_spacing, cfg_length, cfg_height, cfg_max_time, cfg_dt, cfg_frac;
static size_t cfg_layers;
static int matched_once, slow = -1; /* dlsm_plate_matched_springs reached with valid layers */

/* A lattice slot: NULL one time in 16, else one of the two (possibly NULL) lattices. */
static dlsm_lattice *pick_lat(in_t *in) {
    uint8_t k = u8(in);
    if ((k & 15) == 0) return NULL;
    return lat[k & 1];
}

static dlsm_law *pick_law(in_t *in) {
    uint8_t k = u8(in);
    if ((k & 15) == 0) return NULL;
    return law[k & 1];
}

static dlsm_pmma_config *pick_cfg(in_t *in) { return null(in) ? NULL : cfg; }

static void put_lat(in_t *in, dlsm_lattice *l) {
    int s = u8(in) & 1;
    dlsm_lattice_free(lat[s]);
    lat[s] = l;
}

static void put_law(in_t *in, dlsm_law *l) {
    int s = u8(in) & 1;
    dlsm_law_free(law[s]);
    law[s] = l;
}

static size_t particles_of(const dlsm_lattice *l) {
    size_t n = 0;
    if (l) dlsm_lattice_num_particles(l, &n);
    return n;
}

static size_t bonds_of(const dlsm_lattice *l) {
    size_t n = 0;
    if (l) dlsm_lattice_num_bonds(l, &n);
    return n;
}

static size_t broken_of(const dlsm_lattice *l) {
    size_t n = 0;
    if (l) dlsm_lattice_num_broken(l, &n);
    return n;
}

static dlsm_rate_params arg_rate(in_t *in) {
    dlsm_rate_params r = {40.0, 5.0, 4.0, 0.2, 0.0};
    if (u8(in) < 128) return r;
    r.udot_ref_u = arg_f(in, r.udot_ref_u);
    r.udot_ref_k = arg_f(in, r.udot_ref_k);
    r.eta = arg_f(in, r.eta);
    r.xi = arg_f(in, r.xi);
    r.window = arg_f(in, 1e-7);
    return r;
}

static dlsm_bond_state arg_state(in_t *in) {
    dlsm_bond_state s;
    dlsm_law_state_init(&s);
    if (u8(in) < 128) return s;
    s.u_prev = arg_f(in, 1e-7);
    s.u_max = arg_f(in, 2e-7);
    s.f_max = arg_f(in, 0.05);
    s.rate = arg_f(in, 1.0);
    s.broken = arg_enum(in, 0);
    s.past_peak = arg_enum(in, 0);
    return s;
}

/* A box size side: small, except for huge values that must be refused before allocating. */
static size_t arg_side(in_t *in) {
    uint8_t k = u8(in);
    if (k < 200) return 1 + k % MAX_SIDE;
    switch (k % 6) {
    case 0: return 0;
    case 1: return SIZE_MAX;
    case 2: return (size_t)1 << 32;
    case 3: return (size_t)1 << 21; /* 2^63 particles with the others huge */
#if DLSM_FUZZ_UNALLOCATABLE
    case 4: return 1290;
#endif
    default: return 1 + k % MAX_SIDE;
    }
}

/* A box lattice's sizes: each small, or all huge enough that the product passes 2^31. */
static void arg_box(in_t *in, size_t *nx, size_t *ny, size_t *nz) {
    *nx = arg_side(in);
    *ny = arg_side(in);
    *nz = arg_side(in);
    int huge = *nx > MAX_SIDE || *ny > MAX_SIDE || *nz > MAX_SIDE;
#if DLSM_FUZZ_UNALLOCATABLE
    (void)huge;
#else
    /* Under 2^31 particles but too big for memory (or too slow): not until fallible
     * allocation. Over 2^31 (2^32 x anything >= 1, or 2^21 cubed) is refused at once. */
    if (huge) {
        double p = (double)*nx * (double)*ny * (double)*nz;
        int zero = *nx == 0 || *ny == 0 || *nz == 0;
        if (!zero && p < 4294967296.0) *nx = (size_t)1 << 32;
    }
#endif
}

/* ---- one call ------------------------------------------------------------------------ */

static void call(in_t *in) {
    uint8_t op = u8(in);
    switch (op % 107) {
    /* -- common -- */
    case 0: (void)dlsm_version(); (void)dlsm_abi_version(); break;
    case 1: {
        const char *s = dlsm_status_str(arg_enum(in, 0));
        if (s == NULL) abort(); /* documented: never NULL */
        (void)strlen(s);
        break;
    }
    case 2: {
        size_t cap = arg_small(in, 256, 4096), need = 0;
        char *b = buf(in, cap, 1);
        ST(dlsm_last_error_message(b, cap, null(in) ? NULL : &need));
        if (b && cap > 0 && memchr(b, 0, cap) == NULL) abort(); /* must be terminated */
        free(b);
        break;
    }
    /* -- creation and free -- */
    case 3: {
        size_t nx, ny, nz;
        arg_box(in, &nx, &ny, &nz);
        double d = arg_f(in, 1e-3);
        dlsm_lattice *l = NULL;
        if (ST(dlsm_lattice_new_box(nx, ny, nz, d, null(in) ? NULL : &l)) == DLSM_STATUS_OK)
            put_lat(in, l);
        else if (l) abort(); /* *out untouched on failure */
        break;
    }
    case 4: {
        size_t n = arg_small(in, 8, MAX_POINTS);
        double *xyz = calloc(3 * (n ? n : 1), sizeof(double));
        double d = 1e-3;
        for (size_t i = 0; i < n; i++) {
            xyz[3 * i] = d * (double)(i % 4);
            xyz[3 * i + 1] = d * (double)((i / 4) % 4);
            xyz[3 * i + 2] = d * (double)(i / 16);
        }
        int hostile = u8(in) & 7;
        for (int k = 0; k < hostile && n > 0; k++) xyz[u8(in) % (3 * n)] = arg_f(in, 1e20);
        dlsm_lattice *l = NULL;
        const double *p = null(in) ? NULL : xyz;
        if (ST(dlsm_lattice_new_from_points(p, n, arg_f(in, d), arg_f(in, 0.0), null(in) ? NULL : &l)) ==
            DLSM_STATUS_OK)
            put_lat(in, l);
        free(xyz);
        break;
    }
    case 5: {
        int s = u8(in) & 1;
        dlsm_lattice_free(lat[s]);
        lat[s] = NULL;
        break;
    }
    case 6: dlsm_lattice_free(NULL); dlsm_law_free(NULL); dlsm_pmma_config_free(NULL); break;
    /* -- material, springs, time step -- */
    case 7:
        ST(dlsm_lattice_set_material(pick_lat(in), arg_f(in, 3.09e9), arg_f(in, 0.35),
                                        arg_f(in, 1180.0), arg_enum(in, DLSM_ALPHA_MODEL)));
        break;
    case 8: {
        double e, nu, rho;
        dlsm_alpha_convention c;
        ST(dlsm_lattice_get_material(pick_lat(in), null(in) ? NULL : &e, null(in) ? NULL : &nu,
                                        null(in) ? NULL : &rho, null(in) ? NULL : &c));
        break;
    }
    case 9: {
        double kn, ks, a, m;
        ST(dlsm_lattice_micro_params(pick_lat(in), null(in) ? NULL : &kn, null(in) ? NULL : &ks,
                                        null(in) ? NULL : &a, null(in) ? NULL : &m));
        break;
    }
    case 10:
        ST(dlsm_lattice_set_stiffness(pick_lat(in), arg_f(in, 2.2e6), arg_f(in, -1e5)));
        break;
    case 11: ST(dlsm_lattice_set_shear_model(pick_lat(in), arg_enum(in, 0))); break;
    case 12: {
        dlsm_shear_model m;
        ST(dlsm_lattice_get_shear_model(pick_lat(in), null(in) ? NULL : &m));
        break;
    }
    case 13: {
        double dt;
        ST(dlsm_lattice_critical_dt(pick_lat(in), null(in) ? NULL : &dt));
        break;
    }
    case 14: {
        dlsm_lattice *l = pick_lat(in);
        double dc = 1e-7;
        if (l) dlsm_lattice_critical_dt(l, &dc);
        ST(dlsm_lattice_set_dt(l, arg_f(in, 0.5 * dc)));
        break;
    }
    case 15: {
        double dt;
        ST(dlsm_lattice_get_dt(pick_lat(in), null(in) ? NULL : &dt));
        break;
    }
    case 16: ST(dlsm_lattice_set_damping(pick_lat(in), arg_f(in, 1e3), arg_f(in, 0.1))); break;
    case 17: {
        uint8_t k = u8(in);
        size_t t = k < 200 ? k % 3 : (k & 1 ? SIZE_MAX : 1025);
        ST(dlsm_lattice_set_threads(pick_lat(in), t));
        break;
    }
    case 18: {
        size_t t;
        ST(dlsm_lattice_get_threads(pick_lat(in), null(in) ? NULL : &t));
        break;
    }
    /* -- boundary conditions -- */
    case 19: {
        dlsm_lattice *l = pick_lat(in);
        size_t np = particles_of(l);
        size_t n = arg_small(in, 4, 64);
        size_t *ps = calloc(n ? n : 1, sizeof(size_t));
        for (size_t i = 0; i < n; i++) ps[i] = arg_sz(in, np ? u8(in) % np : 0);
        ST(dlsm_lattice_prescribe(l, null(in) ? NULL : ps, n, arg_enum(in, 0), arg_enum(in, 1),
                                     arg_f(in, 1e-6)));
        free(ps);
        break;
    }
    case 20: {
        dlsm_lattice *l = pick_lat(in);
        int32_t axis = arg_enum(in, u8(in) % 3);
        int32_t upper = arg_enum(in, u8(in) & 1);
        size_t np = particles_of(l), cap = arg_cap(in, np), count;
        size_t *b = buf(in, cap, sizeof(size_t));
        ST(dlsm_lattice_select_face(l, axis, upper, b, cap, null(in) ? NULL : &count)); /* needed */
        free(b);
        break;
    }
    case 21: {
        dlsm_lattice *l = pick_lat(in);
        double lo[3] = {arg_f(in, -1.0), arg_f(in, -1.0), arg_f(in, -1.0)};
        double hi[3] = {arg_f(in, 2e-3), arg_f(in, 1.0), arg_f(in, 1.0)};
        size_t np = particles_of(l), cap = arg_cap(in, np), count;
        size_t *b = buf(in, cap, sizeof(size_t));
        ST(dlsm_lattice_select_box(l, null(in) ? NULL : lo, null(in) ? NULL : hi, b, cap,
                                      null(in) ? NULL : &count));
        free(b);
        break;
    }
    case 22: {
        dlsm_lattice *l = pick_lat(in);
        size_t np = particles_of(l);
        size_t n = arg_small(in, 2, 64);
        size_t *ps = calloc(n ? n : 1, sizeof(size_t));
        double *f = calloc(3 * (n ? n : 1), sizeof(double));
        for (size_t i = 0; i < n; i++) {
            ps[i] = arg_sz(in, np ? u8(in) % np : 0);
            for (int a = 0; a < 3; a++) f[3 * i + a] = arg_f(in, 1.0);
        }
        ST(dlsm_lattice_set_external_forces(l, null(in) ? NULL : ps, n, null(in) ? NULL : f));
        free(ps);
        free(f);
        break;
    }
    case 23:
    case 24: {
        dlsm_lattice *l = pick_lat(in);
        size_t np = particles_of(l);
        size_t n = arg_small(in, np, 4 * MAX_SIDE * MAX_SIDE * MAX_SIDE);
        double *u = calloc(3 * (n ? n : 1), sizeof(double));
        double sane = op % 107 == 23 ? 1e-7 : 1e-3;
        for (size_t i = 0; i < 3 * n; i++) u[i] = u8(in) < 240 ? sane * (double)(i % 5) : arg_f(in, sane);
        if (op % 107 == 23)
            ST(dlsm_lattice_set_displacements(l, null(in) ? NULL : u, n));
        else
            ST(dlsm_lattice_set_velocities(l, null(in) ? NULL : u, n));
        free(u);
        break;
    }
    /* -- solve and step -- */
    case 25: {
        size_t it;
        double res;
        size_t max_iter = arg_small(in, 100, MAX_ITER);
        ST(dlsm_lattice_static_solve(pick_lat(in), arg_f(in, 1e-8), max_iter,
                                        null(in) ? NULL : &it, null(in) ? NULL : &res));
        break;
    }
    case 26: {
        uint8_t k = u8(in);
        /* Huge counts only on NULL (refused first) or where the lattice fails at once. */
        uint64_t n = k < 250 ? k % (MAX_STEPS + 1) : 0;
        ST(dlsm_lattice_step(pick_lat(in), n));
        break;
    }
    case 27: dlsm_lattice_step(NULL, UINT64_MAX); break;
    /* -- queries -- */
    case 28: {
        size_t n;
        ST(dlsm_lattice_num_particles(pick_lat(in), null(in) ? NULL : &n));
        break;
    }
    case 29: {
        size_t n;
        ST(dlsm_lattice_num_bonds(pick_lat(in), null(in) ? NULL : &n));
        break;
    }
    case 30: {
        double d;
        ST(dlsm_lattice_spacing(pick_lat(in), null(in) ? NULL : &d));
        break;
    }
    case 31: {
        dlsm_lattice *l = pick_lat(in);
        size_t cap = arg_cap(in, 2 * bonds_of(l));
        size_t need;
        size_t *b = buf(in, cap, sizeof(size_t));
        ST(dlsm_lattice_bonds(l, b, cap, null(in) ? NULL : &need));
        free(b);
        break;
    }
    case 32:
    case 33:
    case 34:
    case 35:
    case 36: {
        dlsm_lattice *l = pick_lat(in);
        size_t per = op % 107 == 36 ? 6 : 3;
        size_t cap = arg_cap(in, per * particles_of(l));
        double *b = buf(in, cap, sizeof(double));
        size_t need, *np = null(in) ? NULL : &need;
        switch (op % 107) {
        case 32: ST(dlsm_lattice_positions(l, b, cap, np)); break;
        case 33: ST(dlsm_lattice_displacements(l, b, cap, np)); break;
        case 34: ST(dlsm_lattice_velocities(l, b, cap, np)); break;
        case 35: ST(dlsm_lattice_internal_forces(l, b, cap, np)); break;
        default: ST(dlsm_lattice_strains(l, b, cap, np)); break;
        }
        free(b);
        break;
    }
    case 37: {
        double k, e, w, d;
        ST(dlsm_lattice_energies(pick_lat(in), null(in) ? NULL : &k, null(in) ? NULL : &e,
                                    null(in) ? NULL : &w, null(in) ? NULL : &d));
        break;
    }
    case 38: {
        double t;
        ST(dlsm_lattice_time(pick_lat(in), null(in) ? NULL : &t));
        break;
    }
    case 39: {
        uint64_t n;
        ST(dlsm_lattice_steps(pick_lat(in), null(in) ? NULL : &n));
        break;
    }
    /* -- law on a lattice and fracture rules -- */
    case 40: ST(dlsm_lattice_set_law(pick_lat(in), pick_law(in))); break;
    case 41: {
        dlsm_rate_params r = arg_rate(in);
        dlsm_law *l = NULL;
        if (ST(dlsm_lattice_new_law(pick_lat(in), arg_enum(in, DLSM_LAW_RDF), arg_f(in, 75e6),
                                 arg_f(in, 300.0), arg_f(in, 0.0), arg_f(in, 0.536),
                                 null(in) ? NULL : &r, null(in) ? NULL : &l)) == DLSM_STATUS_OK)
            put_law(in, l);
        break;
    }
    case 42: ST(dlsm_lattice_set_law_variable(pick_lat(in), arg_enum(in, 1))); break;
    case 43: ST(dlsm_lattice_set_fit_weight(pick_lat(in), arg_enum(in, 0))); break;
    case 44: ST(dlsm_lattice_set_damaged_shear(pick_lat(in), arg_enum(in, 2))); break;
    case 45: ST(dlsm_lattice_set_energy_payback(pick_lat(in), arg_enum(in, 1))); break;
    case 46: ST(dlsm_lattice_set_fit_update(pick_lat(in), arg_enum(in, 2))); break;
    case 47: ST(dlsm_lattice_set_fracture(pick_lat(in), arg_enum(in, 1))); break;
    case 48: ST(dlsm_lattice_set_breakable_all(pick_lat(in))); break;
    case 49:
        ST(dlsm_lattice_set_breakable_plane(pick_lat(in), arg_enum(in, 0), arg_f(in, 2.5e-3)));
        break;
    case 50: {
        double lo[3] = {arg_f(in, -1.0), arg_f(in, -1.0), arg_f(in, -1.0)};
        double hi[3] = {arg_f(in, 3e-3), arg_f(in, 1.0), arg_f(in, 1.0)};
        ST(dlsm_lattice_set_breakable_box(pick_lat(in), null(in) ? NULL : lo, null(in) ? NULL : hi));
        break;
    }
    case 51:
    case 52: {
        dlsm_lattice *l = pick_lat(in);
        double lo[3] = {arg_f(in, -1.0), arg_f(in, -1.0), arg_f(in, -1.0)};
        double hi[3] = {arg_f(in, 2e-3), arg_f(in, 1.0), arg_f(in, 1.0)};
        int32_t axis = arg_enum(in, 1);
        double v = arg_f(in, 2.5e-3);
        size_t n_cut;
        double e;
        if (op % 107 == 51)
            ST(dlsm_lattice_cut_rectangle(l, axis, v, null(in) ? NULL : lo, null(in) ? NULL : hi,
                                             null(in) ? NULL : &n_cut));
        else
            ST(dlsm_lattice_cut_rectangle_loaded(l, axis, v, null(in) ? NULL : lo,
                                                    null(in) ? NULL : hi, null(in) ? NULL : &n_cut,
                                                    null(in) ? NULL : &e));
        break;
    }
    case 53: {
        size_t n;
        ST(dlsm_lattice_num_broken(pick_lat(in), null(in) ? NULL : &n));
        break;
    }
    case 54: {
        size_t n;
        ST(dlsm_lattice_num_cut(pick_lat(in), null(in) ? NULL : &n));
        break;
    }
    case 55: {
        dlsm_lattice *l = pick_lat(in);
        size_t nb = broken_of(l);
        size_t first = u8(in) < 200 ? (size_t)(u8(in) % (nb + 2)) : (size_t)u64(in);
        size_t cap = arg_cap(in, nb), needed;
        dlsm_broken_bond *b = buf(in, cap, sizeof(dlsm_broken_bond));
        ST(dlsm_lattice_broken_bonds(l, first, b, cap, null(in) ? NULL : &needed));
        free(b);
        break;
    }
    case 56:
    case 57: {
        dlsm_lattice *l = pick_lat(in);
        size_t cap = arg_cap(in, bonds_of(l));
        int32_t *b = buf(in, cap, sizeof(int32_t));
        size_t need, *np = null(in) ? NULL : &need;
        if (op % 107 == 56)
            ST(dlsm_lattice_broken_mask(l, b, cap, np));
        else
            ST(dlsm_lattice_breakable_mask(l, b, cap, np));
        free(b);
        break;
    }
    case 58: {
        dlsm_lattice *l = pick_lat(in);
        size_t cap = arg_cap(in, bonds_of(l));
        double *b = buf(in, cap, sizeof(double));
        size_t need;
        ST(dlsm_lattice_damage(l, b, cap, null(in) ? NULL : &need));
        free(b);
        break;
    }
    case 59: {
        double k, e, d, w, dw;
        ST(dlsm_lattice_energy_audit(pick_lat(in), null(in) ? NULL : &k, null(in) ? NULL : &e,
                                        null(in) ? NULL : &d, null(in) ? NULL : &w,
                                        null(in) ? NULL : &dw));
        break;
    }
    case 60: {
        double c;
        ST(dlsm_lattice_energy_created(pick_lat(in), null(in) ? NULL : &c));
        break;
    }
    case 61: {
        double p, o, u;
        ST(dlsm_lattice_energy_payback(pick_lat(in), null(in) ? NULL : &p, null(in) ? NULL : &o,
                                          null(in) ? NULL : &u));
        break;
    }
    /* -- laws -- */
    case 62: {
        dlsm_rate_params r = arg_rate(in);
        dlsm_law *l = NULL;
        if (ST(dlsm_law_new(arg_enum(in, DLSM_LAW_RDF), arg_f(in, 2.2e5), arg_f(in, 4.3e-4),
                         arg_f(in, 0.0), arg_f(in, 0.536), arg_f(in, 1e5), null(in) ? NULL : &r,
                         null(in) ? NULL : &l)) == DLSM_STATUS_OK)
            put_law(in, l);
        break;
    }
    case 63: {
        dlsm_rate_params r = arg_rate(in);
        dlsm_law *l = NULL;
        if (ST(dlsm_law_new_from_material(arg_enum(in, DLSM_LAW_RDF), arg_f(in, 2.204e5),
                                       arg_f(in, 3.09e9), arg_f(in, 75e6), arg_f(in, 300.0),
                                       arg_f(in, 1e-4), arg_f(in, 0.0), arg_f(in, 0.536),
                                       null(in) ? NULL : &r, null(in) ? NULL : &l)) == DLSM_STATUS_OK)
            put_law(in, l);
        break;
    }
    case 64: {
        int s = u8(in) & 1;
        dlsm_law_free(law[s]);
        law[s] = NULL;
        break;
    }
    case 65: {
        dlsm_law_kind k;
        ST(dlsm_law_get_kind(pick_law(in), null(in) ? NULL : &k));
        break;
    }
    case 66: {
        double v[7];
        ST(dlsm_law_params(pick_law(in), null(in) ? NULL : &v[0], null(in) ? NULL : &v[1],
                              null(in) ? NULL : &v[2], null(in) ? NULL : &v[3],
                              null(in) ? NULL : &v[4], null(in) ? NULL : &v[5],
                              null(in) ? NULL : &v[6]));
        break;
    }
    case 67: {
        double a, b, c;
        ST(dlsm_law_rate_values(pick_law(in), arg_f(in, 10.0), null(in) ? NULL : &a,
                                   null(in) ? NULL : &b, null(in) ? NULL : &c));
        break;
    }
    case 68: {
        double w;
        ST(dlsm_law_work_to_break(pick_law(in), arg_f(in, 10.0), null(in) ? NULL : &w));
        break;
    }
    case 69:
    case 70: {
        dlsm_law *l = pick_law(in);
        dlsm_bond_state old = arg_state(in), nw;
        double f, s, t;
        int32_t broke;
        double u = arg_f(in, 2e-4);
        double x = arg_f(in, op % 107 == 69 ? 1e-8 : 10.0);
        int inplace = u8(in) < 32; /* new_state may be old itself */
        dlsm_bond_state *out = inplace ? &old : &nw;
        if (op % 107 == 69)
            ST(dlsm_law_eval(l, null(in) ? NULL : &old, u, x, null(in) ? NULL : &f,
                                null(in) ? NULL : &s, null(in) ? NULL : &t, null(in) ? NULL : out,
                                null(in) ? NULL : &broke));
        else
            ST(dlsm_law_eval_rate(l, null(in) ? NULL : &old, u, x, null(in) ? NULL : &f,
                                     null(in) ? NULL : &s, null(in) ? NULL : &t,
                                     null(in) ? NULL : out, null(in) ? NULL : &broke));
        break;
    }
    case 71: {
        dlsm_law *l = pick_law(in);
        size_t n = arg_small(in, 8, MAX_BATCH);
        size_t m = n ? n : 1;
        /* One record more than the batch: room for a new_state that starts at old + 1. */
        dlsm_bond_state *old = calloc(m + 1, sizeof *old), *nw = calloc(m, sizeof *nw);
        double *u = calloc(m, sizeof *u), *f = calloc(m, sizeof *f), *t = calloc(m, sizeof *t);
        int32_t *k = calloc(m, sizeof *k);
        for (size_t i = 0; i < n; i++) {
            old[i] = arg_state(in);
            u[i] = arg_f(in, 1e-4 * (double)(i % 6));
        }
        uint8_t alias = u8(in);
        /* new_state == old is the in-place update ABI 2 allows; old + 1 overlaps it elsewhere and
         * must be refused. */
        dlsm_bond_state *ns = alias < 16 ? old : alias < 24 ? old + 1 : nw;
        ST(dlsm_law_eval_batch(l, n, null(in) ? NULL : old, null(in) ? NULL : u, arg_f(in, 1e-8),
                                  null(in) ? NULL : ns, null(in) ? NULL : f, null(in) ? NULL : t,
                                  null(in) ? NULL : k));
        free(old), free(nw), free(u), free(f), free(t), free(k);
        break;
    }
    case 72: {
        dlsm_bond_state s;
        ST(dlsm_law_state_init(null(in) ? NULL : &s));
        break;
    }
    /* -- plate -- */
    case 73: {
        /* One layer: a 24 x 24 x 1 block solved statically (10 ms; hostile stiffnesses make
         * the solve iterate longer). */
        uint8_t k = u8(in);
        size_t layers = k < 240 ? 1 : (k & 1 ? 0 : SIZE_MAX);
#if DLSM_FUZZ_UNALLOCATABLE
        if (k == 255) layers = 1000000;
#endif
        size_t len = arg_small(in, 4, 8); /* ABI 1's length argument: a fixed 4 in ABI 2 */
        double *m = buf(in, len < 4 ? 4 : len, sizeof(double));
        ST(dlsm_plate_moduli(layers, arg_f(in, 1e-4), arg_f(in, 2.2e5), arg_f(in, -2e4), m));
        free(m);
        break;
    }
    case 74: {
        size_t len = arg_small(in, 4, 8); /* ABI 1's length argument: a fixed 4 in ABI 2 */
        if (len < 4) len = 4;
        double *m = buf(in, len, sizeof(double));
        if (m)
            for (size_t i = 0; i < len; i++) m[i] = arg_f(in, i == 3 ? 1.1e9 : 4e9);
        double sp;
        ST(dlsm_plate_rayleigh_speed(m, arg_f(in, 1180.0), null(in) ? NULL : &sp));
        free(m);
        break;
    }
    case 75: {
        /* A valid matching takes 0.5 s at one layer (2.5 s at two: several plate solves, by
         * design), too close to the 1 s timeout on a loaded machine: valid layer counts only
         * with DLSM_FUZZ_SLOW=1 in the environment (then once per input, at one layer);
         * otherwise only refused ones (the other arguments are still checked first). */
        uint8_t k = u8(in);
        if (slow < 0) slow = getenv("DLSM_FUZZ_SLOW") && atoi(getenv("DLSM_FUZZ_SLOW"));
        size_t layers = slow && k < 128 && !matched_once ? 1 : (k & 1 ? 0 : SIZE_MAX);
        if (layers == 1) matched_once = 1;
        double kn, ks;
        ST(dlsm_plate_matched_springs(arg_f(in, 3.09e9), arg_f(in, 0.35), layers, arg_f(in, 1e-4),
                                         null(in) ? NULL : &kn, null(in) ? NULL : &ks));
        break;
    }
    /* -- PMMA scene -- */
    case 76: {
        dlsm_pmma_config *c = NULL;
        if (ST(dlsm_pmma_config_new(arg_enum(in, DLSM_LAW_RDF), arg_f(in, 0.1e-3), null(in) ? NULL : &c)) ==
            DLSM_STATUS_OK) {
            dlsm_pmma_config_free(cfg);
            cfg = c;
            /* The defaults (the paper's plate): too big to build here until set smaller. */
            cfg_spacing = 1e-4, cfg_length = 32e-3, cfg_height = 16e-3, cfg_layers = 2;
            cfg_max_time = 250e-6, cfg_dt = 1e-8, cfg_frac = 0.9;
        }
        break;
    }
    case 77: dlsm_pmma_config_free(cfg); cfg = NULL; break;
    case 78: {
        uint8_t k = u8(in);
        double s = k < 200 ? 1e-3 * (1.0 + (k % 4)) : arg_f(in, 1e-3);
#if !DLSM_FUZZ_UNALLOCATABLE
        if (s > 0 && s < 2e-4) s = 5e-324; /* tiny but refused at once; 2e-6 would allocate */
#endif
        if (ST(dlsm_pmma_config_set_spacing(pick_cfg(in), s)) == DLSM_STATUS_OK) cfg_spacing = s;
        break;
    }
    case 79: {
        uint8_t k = u8(in);
        size_t layers = k < 240 ? 1 + k % 3 : (k & 1 ? 0 : SIZE_MAX);
        if (ST(dlsm_pmma_config_set_layers(pick_cfg(in), layers)) == DLSM_STATUS_OK) cfg_layers = layers;
        break;
    }
    case 80: {
        double L = arg_f(in, 16e-3), H = arg_f(in, 8e-3), a = arg_f(in, 4e-3);
        if (ST(dlsm_pmma_config_set_plate(pick_cfg(in), L, H, a)) == DLSM_STATUS_OK)
            cfg_length = L, cfg_height = H;
        break;
    }
    case 81: ST(dlsm_pmma_config_set_window(pick_cfg(in), arg_f(in, 6e-3), arg_f(in, 12e-3))); break;
    case 82: {
        double dt = arg_f(in, 1e-7);
        if (ST(dlsm_pmma_config_set_dt(pick_cfg(in), dt)) == DLSM_STATUS_OK) cfg_dt = dt > 0.0 ? dt : 0.0;
        break;
    }
    case 83: {
        double f = arg_f(in, 0.9);
        if (ST(dlsm_pmma_config_set_dt_fraction(pick_cfg(in), f)) == DLSM_STATUS_OK) cfg_frac = f, cfg_dt = 0.0;
        break;
    }
    case 84:
        ST(dlsm_pmma_config_set_perturbation(pick_cfg(in), u64(in), arg_f(in, 1e-9)));
        break;
    case 85: {
        uint8_t k = u8(in);
        ST(dlsm_pmma_config_set_threads(pick_cfg(in), k < 200 ? k % 3 : SIZE_MAX));
        break;
    }
    case 86: {
        double t = arg_f(in, 2e-6);
        if (ST(dlsm_pmma_config_set_max_time(pick_cfg(in), t)) == DLSM_STATUS_OK) cfg_max_time = t;
        break;
    }
    case 87: ST(dlsm_pmma_config_set_law_variable(pick_cfg(in), arg_enum(in, 2))); break;
    case 88: ST(dlsm_pmma_config_set_fit_weight(pick_cfg(in), arg_enum(in, 2))); break;
    case 89: ST(dlsm_pmma_config_set_damaged_shear(pick_cfg(in), arg_enum(in, 2))); break;
    case 90: ST(dlsm_pmma_config_set_energy_payback(pick_cfg(in), arg_enum(in, 0))); break;
    case 91: ST(dlsm_pmma_config_set_springs(pick_cfg(in), arg_enum(in, 0))); break;
    case 92: ST(dlsm_pmma_config_set_rate_window(pick_cfg(in), arg_enum(in, 0), arg_f(in, 1e-7))); break;
    case 93: ST(dlsm_pmma_config_set_breakable(pick_cfg(in), arg_enum(in, 0))); break;
    case 94: ST(dlsm_pmma_config_set_precrack(pick_cfg(in), arg_enum(in, 0))); break;
    /* -- MPI (the fuzzed build has no MPI: DLSM_STATUS_UNSUPPORTED, any handle) -- */
    case 104: ST(dlsm_lattice_distribute(pick_lat(in), (int32_t)(u8(in) % 8) - 1)); break;
    case 105: {
        size_t r, n, first, end;
        ST(dlsm_lattice_get_rank(pick_lat(in), null(in) ? NULL : &r, null(in) ? NULL : &n,
                                 null(in) ? NULL : &first, null(in) ? NULL : &end));
        break;
    }
    case 106: {
        int32_t yes;
        ST(dlsm_mpi_available(null(in) ? NULL : &yes));
        break;
    }
    case 95:
    case 96: {
        /* The harness's estimate of the plate: build and run only small ones (the checks of a
         * NULL or unset configuration run always). */
        double parts = cfg ? (cfg_length / cfg_spacing) * (cfg_height / cfg_spacing) * (double)cfg_layers
                           : 0.0;
        /* dt_crit is about 0.3 d / c_P, c_P about 2,400 m/s; estimated low on purpose. */
        double dt = cfg_dt > 0.0 ? cfg_dt : cfg_frac * 0.1 * cfg_spacing / 2400.0;
        double work = parts * (cfg_max_time / dt);
        int small = cfg == NULL || (parts <= MAX_PMMA_PARTICLES && (op % 107 == 95 || work <= MAX_PMMA_WORK));
        dlsm_pmma_config *c = small ? pick_cfg(in) : NULL;
        if (op % 107 == 95) {
            dlsm_lattice *l = NULL;
            double y;
            if (ST(dlsm_pmma_build(c, null(in) ? NULL : &l, null(in) ? NULL : &y)) == DLSM_STATUS_OK)
                put_lat(in, l);
        } else {
            dlsm_pmma_result r;
            memset(&r, 0, sizeof r);
            r.struct_size = u8(in) < 200 ? sizeof r : arg_sz(in, sizeof r);
            if (r.struct_size > sizeof r) r.struct_size = SIZE_MAX; /* refused, never written */
            ST(dlsm_pmma_run(c, null(in) ? NULL : &r));
        }
        break;
    }
    /* -- outputs (two-call pattern) -- */
    case 97:
    case 98: {
        dlsm_lattice *l = pick_lat(in);
        size_t nb = bonds_of(l), cap = arg_cap(in, nb), need;
        double *b = buf(in, cap, sizeof(double));
        if (op % 107 == 97)
            ST(dlsm_lattice_bond_normal_forces(l, b, cap, null(in) ? NULL : &need));
        else
            ST(dlsm_lattice_bond_damage(l, b, cap, null(in) ? NULL : &need));
        free(b);
        break;
    }
    case 99: {
        dlsm_lattice *l = pick_lat(in);
        size_t cap = arg_cap(in, bonds_of(l)), need;
        dlsm_bond_state *b = buf(in, cap, sizeof(dlsm_bond_state));
        ST(dlsm_lattice_bond_states(l, b, cap, null(in) ? NULL : &need));
        free(b);
        break;
    }
    case 100: {
        dlsm_lattice *l = pick_lat(in);
        size_t cap = arg_cap(in, 6 * particles_of(l)), need;
        double *b = buf(in, cap, sizeof(double));
        ST(dlsm_lattice_stresses(l, b, cap, null(in) ? NULL : &need));
        free(b);
        break;
    }
    case 101: {
        /* NULL, empty, a directory that does not exist, or a file in /tmp (removed after). */
        char path[64];
        const char *p = NULL;
        switch (u8(in) % 4) {
        case 0: break;
        case 1: p = ""; break;
        case 2: p = "/nonexistent-dlsm-dir/x.vtk"; break;
        default:
            snprintf(path, sizeof path, "/tmp/dlsm_fuzz_%ld.vtk", (long)getpid());
            p = path;
        }
        ST(dlsm_lattice_write_vtk(pick_lat(in), p));
        if (p == path) remove(path);
        break;
    }
    case 102:
    case 103: {
        /* The law at an integration point: any tangent kind (valid or not), any rate-jump
         * limit, a versioned result whose struct_size may be wrong. */
        dlsm_law *l = pick_law(in);
        dlsm_bond_state old = arg_state(in), nw;
        int32_t kind = arg_enum(in, 2);
        double dt = arg_f(in, 1e-8), jump = arg_f(in, 4.0);
        uint8_t sz = u8(in);
        int inplace = u8(in) < 32;
        dlsm_bond_state *out = inplace ? &old : &nw;
        if (op % 107 == 102) {
            dlsm_law_point_result r;
            memset(&r, 0, sizeof r);
            r.struct_size = sz < 200 ? sizeof r : (size_t)sz;
            ST(dlsm_law_eval_point(l, null(in) ? NULL : &old, arg_f(in, 2e-4), dt, kind, jump,
                                   null(in) ? NULL : out, null(in) ? NULL : &r));
        } else {
            dlsm_law_traction_result r;
            double open[3];
            memset(&r, 0, sizeof r);
            r.struct_size = sz < 200 ? sizeof r : (size_t)sz;
            open[0] = arg_f(in, 2e-4), open[1] = arg_f(in, 1e-4), open[2] = arg_f(in, 0.0);
            ST(dlsm_law_eval_traction(l, null(in) ? NULL : &old, null(in) ? NULL : open, dt, kind,
                                      jump, null(in) ? NULL : out, null(in) ? NULL : &r));
        }
        break;
    }
    }
}

/* Threads of this process (Linux; -1 elsewhere). */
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

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    static int baseline = -2;
    in_t in = {data, size};
    for (int k = 0; k < MAX_CALLS && in.n > 0; k++) call(&in);
    /* Free everything: no input leaves a handle behind (LeakSanitizer checks the library). */
    for (int s = 0; s < 2; s++) {
        dlsm_lattice_free(lat[s]);
        lat[s] = NULL;
        dlsm_law_free(law[s]);
        law[s] = NULL;
    }
    dlsm_pmma_config_free(cfg);
    cfg = NULL;
    matched_once = 0;
    /* With every handle freed no thread of the library is left: a lattice's workers are joined
     * when it is freed, and nothing may start rayon's global pool (whose threads would stay). */
    if (baseline == -2) baseline = process_threads();
    /* pthread_join returns when a worker has left, a moment before the kernel drops it from
     * /proc/self/task: a thread really left behind is still there after 200 ms. */
    for (int wait = 0; baseline >= 0 && wait < 40 && process_threads() > baseline; wait++) {
        struct timespec ts = {0, 5000000};
        nanosleep(&ts, NULL);
    }
    if (baseline >= 0 && process_threads() > baseline) {
        fprintf(stderr, "api_fuzz: %d threads after freeing every handle, %d before the first input\n",
                process_threads(), baseline);
        abort();
    }
    return 0;
}
