/* Timing driver for the QOCOGEN baseline (scripts/qocogen-bench.sh).
 *
 *   driver PROBLEMS [--rounds R] [--bisect-iters K] [--abstol A] [--reltol R]
 *          [--results FILE] [--check-only]
 *
 * PROBLEMS is the problems.txt that scripts/qocogen/gen.py writes beside the generated
 * solver: per problem its name, reference value, and the values of A, b and G in the CSC
 * order of the generated update_A / update_b / update_G.
 *
 * One Workspace, set up once (load_data, set_default_settings, then the settings given
 * here). Every solve is
 *
 *     update_A(A_k); update_b(b_k); update_G(G_k); qoco_custom_solve();
 *
 * and is timed as a whole with clock_gettime(CLOCK_MONOTONIC): the "update + solve" time.
 * The check pass solves each problem once in file order and writes FILE (name, status,
 * iterations, objective); it also solves each problem again from a fresh workspace
 * (load_data, settings, update, solve) and stops if the objective differs, so no state of
 * one solve reaches the next. The timing pass then runs R rounds over all problems, forward
 * in even rounds and backward in odd ones, and checks that every timed solve returns the
 * check pass's objective. Printed on stdout: one JSON object with the median, mean, p10 and
 * p90 time per solve (µs, over all R x problems solves), mean iterations, how many problems
 * ended with status "solved" and how many are within 1e-5 (relative) of their reference,
 * the largest relative error, and the settings. (scripts/qocogen/bench.py check fails the
 * run on a disagreement; the driver only reports it.)
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "qoco_custom.h"

#define NAME_LEN 256
/* "Solved to the reference": relative error of the objective at most this. */
#define REF_TOL 1e-5

typedef struct {
    char name[NAME_LEN];
    double ref;
    double *a, *b, *g;
    /* check pass */
    int status, iters;
    double obj;
} Problem;

static Workspace work;

static void die(const char *msg) {
    fprintf(stderr, "driver: %s\n", msg);
    exit(1);
}

static double now_us(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec * 1e6 + (double)t.tv_nsec * 1e-3;
}

static int cmp_double(const void *x, const void *y) {
    double a = *(const double *)x, b = *(const double *)y;
    return (a > b) - (a < b);
}

static double *read_values(FILE *f, int count) {
    double *v = malloc(sizeof(double) * (size_t)(count > 0 ? count : 1));
    if (!v) die("out of memory");
    for (int i = 0; i < count; ++i)
        if (fscanf(f, "%lf", &v[i]) != 1) die("short problem file");
    return v;
}

typedef struct {
    int bisect_iters;
    double abstol, reltol;
} Config;

static void apply_settings(const Config *c) {
    set_default_settings(&work);
    work.settings.bisect_iters = c->bisect_iters;
    work.settings.abstol = c->abstol;
    work.settings.reltol = c->reltol;
    work.settings.verbose = 0;
}

static void update_and_solve(Problem *p) {
    update_A(&work, p->a);
    update_b(&work, p->b);
    update_G(&work, p->g);
    qoco_custom_solve(&work);
}

int main(int argc, char **argv) {
    const char *path = NULL, *results = NULL;
    int rounds = 100, check_only = 0;
    Config cfg = {10, 1e-9, 1e-6};
    for (int i = 1; i < argc; ++i) {
        const char *a = argv[i];
        int more = i + 1 < argc;
        if (!strcmp(a, "--rounds") && more) rounds = atoi(argv[++i]);
        else if (!strcmp(a, "--bisect-iters") && more) cfg.bisect_iters = atoi(argv[++i]);
        else if (!strcmp(a, "--abstol") && more) cfg.abstol = atof(argv[++i]);
        else if (!strcmp(a, "--reltol") && more) cfg.reltol = atof(argv[++i]);
        else if (!strcmp(a, "--results") && more) results = argv[++i];
        else if (!strcmp(a, "--check-only")) check_only = 1;
        else if (a[0] != '-' && !path) path = a;
        else die("usage: driver PROBLEMS [--rounds R] [--bisect-iters K] [--abstol A] "
                 "[--reltol R] [--results FILE] [--check-only]");
    }
    if (!path) die("no problem file");
    if (rounds < 1) die("--rounds must be positive");

    FILE *f = fopen(path, "r");
    if (!f) die("cannot open the problem file");
    int version, count, annz, bn, gnnz;
    if (fscanf(f, "fop-qocogen-problems %d %d %d %d %d", &version, &count, &annz, &bn, &gnnz) !=
            5 || version != 1 || count < 1)
        die("not a fop-qocogen-problems 1 file");
    /* The generated workspace's arrays must have exactly these sizes. */
    if (annz != (int)(sizeof work.A / sizeof work.A[0]) ||
        bn != (int)(sizeof work.b / sizeof work.b[0]) ||
        gnnz != (int)(sizeof work.G / sizeof work.G[0]))
        die("problem file and generated solver disagree on the sizes of A, b or G");
    Problem *ps = calloc((size_t)count, sizeof(Problem));
    if (!ps) die("out of memory");
    for (int k = 0; k < count; ++k) {
        if (fscanf(f, "%255s %lf", ps[k].name, &ps[k].ref) != 2) die("short problem file");
        ps[k].a = read_values(f, annz);
        ps[k].b = read_values(f, bn);
        ps[k].g = read_values(f, gnnz);
    }
    fclose(f);

    /* Check pass. */
    load_data(&work);
    apply_settings(&cfg);
    double iters_sum = 0.0, max_rel_err = 0.0;
    int solved = 0, within = 0;
    for (int k = 0; k < count; ++k) {
        update_and_solve(&ps[k]);
        ps[k].status = work.sol.status;
        ps[k].iters = work.sol.iters;
        ps[k].obj = work.sol.obj;
        iters_sum += work.sol.iters;
        solved += work.sol.status == QOCO_CUSTOM_SOLVED;
        double err = fabs(work.sol.obj - ps[k].ref) / fabs(ps[k].ref);
        if (isnan(err)) err = INFINITY;
        within += err <= REF_TOL;
        if (err > max_rel_err) max_rel_err = err;
    }
    for (int k = 0; k < count; ++k) {
        load_data(&work);
        apply_settings(&cfg);
        update_and_solve(&ps[k]);
        if (work.sol.obj != ps[k].obj || (int)work.sol.status != ps[k].status) {
            fprintf(stderr, "driver: %s: fresh workspace %.17g (status %d), reused %.17g (%d)\n",
                    ps[k].name, work.sol.obj, work.sol.status, ps[k].obj, ps[k].status);
            die("a solve depends on the one before it");
        }
    }
    if (results) {
        FILE *r = fopen(results, "w");
        if (!r) die("cannot write the results file");
        for (int k = 0; k < count; ++k)
            fprintf(r, "%s\t%s\t%d\t%.17g\t%.17g\n", ps[k].name,
                    QOCO_CUSTOM_SOLVE_STATUS_MESSAGE[ps[k].status], ps[k].iters, ps[k].obj,
                    ps[k].ref);
        fclose(r);
    }
    double mean_iters = iters_sum / count;
    char err_text[32]; /* JSON has no inf; Python's json reads Infinity */
    if (isinf(max_rel_err)) snprintf(err_text, sizeof err_text, "Infinity");
    else snprintf(err_text, sizeof err_text, "%.3e", max_rel_err);
    if (check_only) {
        printf("{\"solver\":\"qocogen\",\"problems\":%d,\"status_solved\":%d,"
               "\"solved\":%d,\"max_rel_err\":%s,\"mean_iters\":%.3f,"
               "\"bisect_iters\":%d,\"abstol\":%g,\"reltol\":%g}\n",
               count, solved, within, err_text, mean_iters, cfg.bisect_iters, cfg.abstol,
               cfg.reltol);
        return 0;
    }

    /* Timing pass: one workspace, update + solve per sample, alternating order. */
    load_data(&work);
    apply_settings(&cfg);
    size_t n = (size_t)rounds * (size_t)count;
    double *t = malloc(sizeof(double) * n);
    if (!t) die("out of memory");
    size_t s = 0;
    double total = 0.0;
    for (int r = 0; r < rounds; ++r) {
        for (int j = 0; j < count; ++j) {
            Problem *p = &ps[r % 2 == 0 ? j : count - 1 - j];
            double t0 = now_us();
            update_and_solve(p);
            double t1 = now_us();
            if (work.sol.obj != p->obj) die("a timed solve differs from the check pass");
            t[s++] = t1 - t0;
            total += t1 - t0;
        }
    }
    qsort(t, n, sizeof(double), cmp_double);
    printf("{\"solver\":\"qocogen\",\"problems\":%d,\"rounds\":%d,\"samples\":%zu,"
           "\"median_us\":%.4f,\"mean_us\":%.4f,\"p10_us\":%.4f,\"p90_us\":%.4f,"
           "\"mean_iters\":%.3f,\"status_solved\":%d,\"solved\":%d,\"max_rel_err\":%s,"
           "\"bisect_iters\":%d,\"abstol\":%g,\"reltol\":%g}\n",
           count, rounds, n, t[n / 2], total / (double)n, t[n / 10], t[(n * 9) / 10],
           mean_iters, solved, within, err_text, cfg.bisect_iters, cfg.abstol, cfg.reltol);
    free(t);
    return 0;
}
