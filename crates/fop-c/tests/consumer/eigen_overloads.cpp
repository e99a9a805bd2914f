// eigen_overloads: fop.hpp's Eigen forms give the same answer as the std::array forms
// (built when the consumer project finds Eigen3).
#include <cstdio>

#include <Eigen/Core>
#include <fop.hpp>

int main() {
  Eigen::Vector3d p(0.04, 0.01, 0.0), n(-1.0, 0.0, 0.0);
  std::array<fop::Contact, 3> c = {fop::Contact::point(p, n, 0.5),
                                   fop::Contact::point({-0.04, 0.01, 0.0}, {1.0, 0.0, 0.0}, 0.5),
                                   fop::Contact::point({0.0, -0.04, 0.0}, {0.0, 1.0, 0.0}, 0.5)};
  fop::Problem problem(c, {0.0, 0.0, -4.905, 0.0, 0.0, 0.0});
  fop::Solver a(problem), b(problem);
  Eigen::Matrix<double, 6, 1> w;
  w << 0.1, 0.0, -5.0, 0.0, 0.01, 0.0;
  a.set_wrench(w);                                        // Eigen
  b.set_wrench({0.1, 0.0, -5.0, 0.0, 0.01, 0.0});         // std::array
  fop::Solution sa = a.solve(), sb = b.solve();
  Eigen::Matrix<double, Eigen::Dynamic, 4, Eigen::RowMajor> fa = a.forces_local_matrix();
  std::vector<std::array<double, 4>> fb = b.forces_local();
  Eigen::Matrix<double, Eigen::Dynamic, 4, Eigen::RowMajor> pre(3, 4);
  bool same = sa.value == sb.value && a.forces_local(pre) == fop::Code::Ok && pre == fa &&
              fop::dual_vector(sa) == Eigen::Map<const Eigen::Matrix<double, 6, 1>>(sb.dual);
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < 4; ++k) same = same && fa(i, k) == fb[i][k];
  std::printf("eigen_overloads: %s, F* %.9g, forces %s\n", fop::name(sa.status_enum()), sa.value,
              same ? "identical" : "DIFFER");
  return same && sa.optimal() ? 0 : 1;
}
