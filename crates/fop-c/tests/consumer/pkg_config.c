/* Built the pkg-config way, with nothing but `cc pkg_config.c $(pkg-config --cflags --libs fop)`,
 * and run with LD_LIBRARY_PATH unset (ctest cases pkg_config_build and
 * pkg_config_runs_without_LD_LIBRARY_PATH): fop.pc's rpath is what finds libfop.so. Solves the
 * README's three-finger pinch and exits 0 when it is optimal with lower_bound <= value. */
#include <stdio.h>

#include <fop.h>

int main(void) {
  const double positions[9] = {0.04, 0.01, 0.0, -0.04, 0.01, 0.0, 0.0, -0.04, 0.0};
  const double normals[9] = {-1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0};
  const double mu[3] = {0.5, 0.5, 0.5};
  const double wrench[6] = {0.0, 0.0, -4.905, 0.0, 0.0, 0.0};
  FopProblem *problem = NULL;
  FopCode code = fop_problem_from_arrays(3, positions, normals, mu, NULL, NULL, NULL, NULL,
                                         wrench, FOP_OBJECTIVE_MAX_FORCE, &problem);
  if (code != FOP_OK) {
    fprintf(stderr, "problem: %s\n", fop_last_error_message());
    return 1;
  }
  FopSettings settings = fop_settings_default();
  FopSolver *solver = NULL;
  code = fop_solver_new(problem, &settings, &solver);
  fop_problem_free(problem);
  if (code != FOP_OK) {
    fprintf(stderr, "solver: %s\n", fop_last_error_message());
    return 1;
  }
  FopSolution sol;
  fop_solver_solve(solver, &sol);
  printf("%s: %.6f <= F* <= %.6f\n", fop_status_name(sol.status), sol.lower_bound, sol.value);
  int ok = sol.status == FOP_STATUS_OPTIMAL && sol.lower_bound <= sol.value;
  fop_solver_free(solver);
  return ok ? 0 : 1;
}
