/* one_grasp: read a problem file (docs/problem-format.md), solve it with the C interface of
 * fop, print each contact's force and the certificate (the certified bracket of an optimal
 * answer, or the infeasibility certificate), then follow a growing load with warm starts
 * (at rel_tol 1e-3 and 2% a step: the README's rule for when a solve is warm).
 *
 *   one_grasp PROBLEM.json
 *
 * Exit status: 0 solved (optimal or infeasible: both are answers), 1 anything else. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include <fop.h>

static int fail(const char *what, FopCode code) {
  fprintf(stderr, "one_grasp: %s: %s (%s)\n", what, fop_last_error_message(), fop_code_name(code));
  return 1;
}

int main(int argc, char **argv) {
  if (argc != 2) {
    fprintf(stderr, "usage: %s PROBLEM.json\n", argv[0]);
    return 2;
  }
  FopProblem *problem = NULL;
  FopCode code = fop_problem_from_json_file(argv[1], &problem);
  if (code != FOP_OK) return fail(argv[1], code);

  FopSettings settings = fop_settings_default();
  settings.rel_tol = 1e-6;
  FopSolver *solver = NULL;
  code = fop_solver_new(problem, &settings, &solver);
  if (code != FOP_OK) {
    fop_problem_free(problem);
    return fail("solver", code);
  }

  FopSolution sol;
  fop_solver_solve(solver, &sol);
  const char *name = fop_problem_name(problem);
  size_t m = sol.num_contacts;
  printf("%s: %zu contacts, status %s, %u Newton steps, %.1f us\n", name ? name : argv[1], m,
         fop_status_name(sol.status), sol.steps.total, (double)sol.solve_time_ns / 1e3);

  int rc = 0;
  double *local = malloc(4 * m * sizeof(double));
  double *global = malloc(6 * m * sizeof(double));
  if (!local || !global) {
    rc = 1;
  } else if (sol.has_forces) {
    fop_solver_forces_local(solver, local, 4 * m);
    fop_solver_forces_global(solver, global, 6 * m);
    printf("certificate: %.9g <= F* <= %.9g (gap %.2e)\n", sol.lower_bound, sol.value,
           sol.value - sol.lower_bound);
    printf("dual v (dF*/dw): [%.6g %.6g %.6g %.6g %.6g %.6g]\n", sol.dual[0], sol.dual[1],
           sol.dual[2], sol.dual[3], sol.dual[4], sol.dual[5]);
    for (size_t i = 0; i < m; ++i) {
      const double *f = local + 4 * i, *g = global + 6 * i;
      printf("  contact %zu: local (%.6g, %.6g, %.6g, tau %.3g) N, global (%.6g, %.6g, %.6g) N\n",
             i, f[0], f[1], f[2], f[3], g[0], g[1], g[2]);
    }
  } else if (sol.has_certificate) {
    double v[6];
    double *upper = malloc(m * sizeof(double));
    double *lower = malloc(m * sizeof(double));
    if (upper && lower && fop_solver_certificate(solver, v, upper, lower, m) == FOP_OK) {
      printf("infeasible: no contact forces hold the object. Certificate v (unit, A_i^T v in "
             "every dual cone, v.w > 0):\n  [%.6g %.6g %.6g %.6g %.6g %.6g]\n",
             v[0], v[1], v[2], v[3], v[4], v[5]);
    } else {
      rc = fail("certificate", fop_last_error_code());
    }
    free(upper);
    free(lower);
  } else if (sol.status == FOP_STATUS_PRACTICALLY_INFEASIBLE) {
    printf("practically infeasible: any holding force is at least %.3g\n", sol.lower_bound);
  } else {
    printf("not solved: %s\n", fop_status_name(sol.status));
    rc = 1;
  }

  /* Follow a growing load: each solve starts from the last answer (no allocation). The
   * default method warm-starts at rel_tol >= 1e-3 (tighter, a cold solve takes fewer Newton
   * steps) from an answer that nearly balances the new load (within 3%): a control loop's
   * tolerance, 2% more load a step. */
  if (rc == 0 && sol.has_forces) {
    double w[6];
    fop_problem_wrench(problem, w);
    if ((code = fop_solver_set_tolerances(solver, 1e-3, settings.abs_tol)) != FOP_OK) {
      rc = fail("set_tolerances", code);
    }
    for (int k = 1; rc == 0 && k <= 5; ++k) {
      double wk[6];
      for (int j = 0; j < 6; ++j) wk[j] = w[j] * (1.0 + 0.02 * k);
      if ((code = fop_solver_set_wrench(solver, wk)) != FOP_OK) {
        rc = fail("set_wrench", code);
        break;
      }
      fop_solver_solve(solver, &sol);
      printf("load x%.2f: %s F* in [%.6g, %.6g], %u steps, warm %s\n", 1.0 + 0.02 * k,
             fop_status_name(sol.status), sol.lower_bound, sol.value, sol.steps.total,
             sol.warm_started ? "yes" : "no");
    }
  }
  free(local);
  free(global);
  fop_solver_free(solver);
  fop_problem_free(problem);
  return rc;
}
