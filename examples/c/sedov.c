/*
 * A 2D Sedov-Taylor blast through the C interface of simd-sph, set up from
 * this program's own arrays, checked against the exact shock radius.
 *
 * Build and run (from the repository root; or `make -C examples/c run`):
 *   cargo build --release -p simd-sph-capi
 *   cc -O2 -std=c99 -Icapi/include -o sedov examples/c/sedov.c \
 *      target/release/libsimd_sph_c.a -lm -lpthread -ldl
 *   ./sedov            # 64^2 particles to t = 0.1
 *   ./sedov 128 0.1    # particles per side, end time
 *   ./sedov --bench 128 200 [THREADS]   # time 200 global steps of 128^2
 *
 * Exit status: 0 if the shock radius is within 3% of the exact one and the
 * bad inputs gave the documented errors, 1 otherwise.
 *
 * The set-up is the library's own `sedov` problem (src/ic.rs, sedov_with):
 * n^2 particles on a square lattice in the periodic box [-0.5, 0.5)^2 of
 * density 1, u = 1e-6 / (gamma - 1) everywhere, and the energy E = 1 spread
 * over the central particles with the weights of the cubic spline of
 * support radius 2.4 spacings.
 */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "simd_sph.h"

static const double GAMMA = 5.0 / 3.0;
static const double ENERGY = 1.0;
static const double RHO0 = 1.0;
/* Shock-radius constant xi0 of R = xi0 (E t^2 / rho0)^(1/4) for gamma = 5/3
 * in 2D (cylindrical), from the library's exact solver
 * (simd_sph::exact::sedov::Sedov::new(2, 5/3, 1, 1).xi0(); Kamm & Timmes
 * 2007, LA-UR-07-2849, tabulate the energy constant alpha = xi0^-4 = 0.56428). */
static const double XI0 = 1.1537871;

/* The particles of the blast, as the caller keeps them. */
struct blast {
    size_t n;       /* particles */
    double *pos;    /* n * 2, row-major */
    double *vel;    /* n * 2 */
    double *mass;   /* n */
    double *u;      /* n */
};

/* The shape f(q) of the M4 cubic spline in support-radius form (W = 0 for
 * q = r / h >= 1); its normalisation cancels in the weights below. */
static double cubic_shape(double q) {
    if (q < 0.5) return 6.0 * q * q * q - 6.0 * q * q + 1.0;
    if (q < 1.0) return 2.0 * (1.0 - q) * (1.0 - q) * (1.0 - q);
    return 0.0;
}

static int make_blast(size_t side, struct blast *b) {
    size_t n = side * side;
    b->n = n;
    b->pos = malloc(2 * n * sizeof(double));
    b->vel = calloc(2 * n, sizeof(double));
    b->mass = malloc(n * sizeof(double));
    b->u = malloc(n * sizeof(double));
    double *weight = malloc(n * sizeof(double));
    if (!b->pos || !b->vel || !b->mass || !b->u || !weight) return 0;
    double dx = 1.0 / (double)side, h_dep = 2.4 * dx, wsum = 0.0;
    for (size_t l = 0; l < n; l++) {
        double x = -0.5 + ((double)(l % side) + 0.5) * dx;
        double y = -0.5 + ((double)(l / side) + 0.5) * dx;
        b->pos[2 * l] = x;
        b->pos[2 * l + 1] = y;
        weight[l] = cubic_shape(sqrt(x * x + y * y) / h_dep);
        wsum += weight[l];
    }
    double m = RHO0 / (double)n, u0 = 1e-6 / (GAMMA - 1.0);
    for (size_t l = 0; l < n; l++) {
        b->mass[l] = m;
        b->u[l] = u0 + ENERGY * weight[l] / (wsum * m);
    }
    free(weight);
    return 1;
}

static void free_blast(struct blast *b) {
    free(b->pos);
    free(b->vel);
    free(b->mass);
    free(b->u);
}

/* Prints the failed call and the library's message; returns 0. */
static int failed(const char *call, simd_sph_status status) {
    fprintf(stderr, "%s: status %d: %s\n", call, (int)status, simd_sph_last_error());
    return 0;
}

static simd_sph_sim *create(const struct blast *b, const char *timestep, const char *threads) {
    static const double lo[2] = {-0.5, -0.5}, hi[2] = {0.5, 0.5};
    simd_sph_options *opts = NULL;
    simd_sph_sim *sim = NULL;
    simd_sph_status s = simd_sph_options_new(&opts);
    if (s == SIMD_SPH_OK) s = simd_sph_options_set(opts, "gamma", "1.6666666666666667");
    if (s == SIMD_SPH_OK) s = simd_sph_options_set(opts, "timestep", timestep);
    if (s == SIMD_SPH_OK && threads) s = simd_sph_options_set(opts, "threads", threads);
    if (s == SIMD_SPH_OK)
        s = simd_sph_create(2, SIMD_SPH_F32, b->n, b->pos, b->vel, b->mass, b->u, NULL, lo, hi,
                            opts, &sim);
    simd_sph_options_free(opts);
    if (s != SIMD_SPH_OK) failed("simd_sph_create", s);
    return sim;
}

/* The radius of the peak of the radially averaged density: bins of `width`
 * out to `max`, the fullest bin's centre moved to the vertex of the parabola
 * through it and its neighbours (at most half a bin). */
static double density_peak_radius(size_t n, const double *pos, const double *rho, double width,
                                  double max) {
    size_t bins = (size_t)floor(max / width);
    double *sum = calloc(bins, sizeof(double));
    size_t *count = calloc(bins, sizeof(size_t));
    if (!sum || !count) return NAN;
    for (size_t i = 0; i < n; i++) {
        double r = sqrt(pos[2 * i] * pos[2 * i] + pos[2 * i + 1] * pos[2 * i + 1]);
        size_t bin = (size_t)floor(r / width);
        if (bin < bins) {
            sum[bin] += rho[i];
            count[bin] += 1;
        }
    }
    size_t peak = 0;
    for (size_t k = 0; k < bins; k++) {
        sum[k] = count[k] ? sum[k] / (double)count[k] : 0.0;
        if (sum[k] > sum[peak]) peak = k;
    }
    double shift = 0.0;
    if (peak > 0 && peak + 1 < bins && count[peak - 1] && count[peak + 1]) {
        double a = sum[peak - 1], c = sum[peak + 1];
        double curvature = a - 2.0 * sum[peak] + c;
        if (curvature < 0.0) shift = fmax(-0.5, fmin(0.5, 0.5 * (a - c) / curvature));
    }
    free(sum);
    free(count);
    return ((double)peak + 0.5 + shift) * width;
}

/* Bad input gives the documented status and a message naming what is bad. */
static int check_errors(const struct blast *b) {
    int ok = 1;
    double *mass = malloc(b->n * sizeof(double));
    if (!mass) return 0;
    memcpy(mass, b->mass, b->n * sizeof(double));
    mass[7] = -1.0;
    simd_sph_sim *sim = NULL;
    simd_sph_status s =
        simd_sph_create(2, SIMD_SPH_F64, b->n, b->pos, b->vel, mass, b->u, NULL, NULL, NULL, NULL,
                        &sim);
    const char *msg = simd_sph_last_error();
    printf("negative mass at particle 7: status %d, \"%s\"\n", (int)s, msg);
    if (s != SIMD_SPH_ERROR_INPUT || sim != NULL || strstr(msg, "particle id 7") == NULL) {
        fprintf(stderr, "expected SIMD_SPH_ERROR_INPUT (%d) naming particle 7\n",
                SIMD_SPH_ERROR_INPUT);
        ok = 0;
    }
    free(mass);

    s = simd_sph_create(2, SIMD_SPH_F64, b->n, NULL, b->vel, b->mass, b->u, NULL, NULL, NULL, NULL,
                        &sim);
    msg = simd_sph_last_error();
    printf("NULL positions: status %d, \"%s\"\n", (int)s, msg);
    if (s != SIMD_SPH_ERROR_ARGUMENT || strstr(msg, "pos") == NULL) {
        fprintf(stderr, "expected SIMD_SPH_ERROR_ARGUMENT (%d) naming pos\n",
                SIMD_SPH_ERROR_ARGUMENT);
        ok = 0;
    }
    return ok;
}

/* CPU seconds of the whole process, all its threads (utime + stime of
 * /proc/self/stat, in clock ticks), so that a bench on a shared machine
 * counts the work and not the waiting; -1 where there is no /proc. */
static double cpu_seconds(void) {
    FILE *f = fopen("/proc/self/stat", "r");
    char buf[1024];
    size_t len = f ? fread(buf, 1, sizeof buf - 1, f) : 0;
    if (f) fclose(f);
    buf[len] = 0;
    char *p = strrchr(buf, ')');
    unsigned long long utime = 0, stime = 0;
    /* After the name: state (field 3) ... utime (14), stime (15). */
    if (!p || sscanf(p + 2, "%*c %*d %*d %*d %*d %*d %*u %*u %*u %*u %*u %llu %llu", &utime,
                     &stime) != 2)
        return -1.0;
    return (double)(utime + stime) / 100.0; /* USER_HZ */
}

static double seconds(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* --bench SIDE STEPS [THREADS]: the wall and CPU time of STEPS global
 * steps (set-up and the first step excluded), for comparison with the same steps
 * through the Rust facade (capi/examples/step_time.rs); then the cost of
 * one call through the C boundary (status, catch_unwind, the thread-local
 * message) on a call that does nothing else. */
static int bench(size_t side, long steps, const char *threads) {
    struct blast b;
    if (!make_blast(side, &b)) return 1;
    simd_sph_sim *sim = create(&b, "global", threads);
    if (!sim) return 1;
    simd_sph_status s = simd_sph_step(sim);
    double t0 = seconds(), c0 = cpu_seconds();
    for (long k = 0; k < steps && s == SIMD_SPH_OK; k++) s = simd_sph_step(sim);
    double wall = seconds() - t0, cpu = cpu_seconds() - c0;
    if (s != SIMD_SPH_OK) return !failed("simd_sph_step", s);
    long calls = 10000000;
    double time = 0.0, sum = 0.0;
    t0 = seconds();
    for (long k = 0; k < calls; k++) {
        simd_sph_time(sim, &time);
        sum += time;
    }
    double per_call = (seconds() - t0) / (double)calls;
    printf("c: %zu particles, %ld steps, %.3f s, %.4f ms/step, cpu %.4f ms/step; %.1f ns per "
           "call (%g)\n",
           b.n, steps, wall, 1e3 * wall / (double)steps, 1e3 * cpu / (double)steps,
           1e9 * per_call, sum > 0.0 ? 1.0 : 0.0);
    simd_sph_free(sim);
    free_blast(&b);
    return 0;
}

int main(int argc, char **argv) {
    if ((argc == 4 || argc == 5) && strcmp(argv[1], "--bench") == 0)
        return bench((size_t)atol(argv[2]), atol(argv[3]), argc == 5 ? argv[4] : NULL);
    size_t side = argc > 1 ? (size_t)atol(argv[1]) : 64;
    double t_end = argc > 2 ? atof(argv[2]) : 0.1;
    if (side < 8 || !(t_end > 0.0)) {
        fprintf(stderr, "usage: %s [PARTICLES_PER_SIDE [T_END]] | --bench SIDE STEPS [THREADS]\n", argv[0]);
        return 1;
    }
    printf("simd-sph %s: 2D Sedov blast, %zu^2 particles, t = %g\n", simd_sph_version(), side,
           t_end);
    struct blast b;
    if (!make_blast(side, &b)) return 1;
    int ok = check_errors(&b);

    simd_sph_sim *sim = create(&b, "bins", NULL);
    if (!sim) return 1;
    simd_sph_status s = simd_sph_run_until(sim, t_end);
    if (s != SIMD_SPH_OK) return !failed("simd_sph_run_until", s);

    /* Fields come back in this program's particle order. */
    double *pos = malloc(2 * b.n * sizeof(double)), *rho = malloc(b.n * sizeof(double));
    if (!pos || !rho) return 1;
    if ((s = simd_sph_read_field(sim, "pos", pos, 2 * b.n)) != SIMD_SPH_OK)
        return !failed("simd_sph_read_field(pos)", s);
    if ((s = simd_sph_read_field(sim, "rho", rho, b.n)) != SIMD_SPH_OK)
        return !failed("simd_sph_read_field(rho)", s);
    simd_sph_diagnostics d;
    if ((s = simd_sph_get_diagnostics(sim, &d)) != SIMD_SPH_OK)
        return !failed("simd_sph_get_diagnostics", s);

    double measured = density_peak_radius(b.n, pos, rho, 1.0 / (double)side, 0.5);
    double exact = XI0 * pow(ENERGY * d.time * d.time / RHO0, 0.25);
    double error = measured / exact - 1.0;
    printf("steps %llu, updates %llu, energy %.6f (error %.2e)\n", (unsigned long long)d.steps,
           (unsigned long long)d.updates, d.total, d.total / ENERGY - 1.0);
    printf("shock radius %.5f exact %.5f error %+.2f%%\n", measured, exact, 100.0 * error);
    if (!(fabs(error) <= 0.03)) {
        fprintf(stderr, "shock radius off by more than 3%%\n");
        ok = 0;
    }
    free(pos);
    free(rho);
    simd_sph_free(sim);
    free_blast(&b);
    return ok ? 0 : 1;
}
