// problems_check: solves problem files through the installed fop package (fop.hpp over
// libfop) and writes one JSON line per answer, numbers with 17 significant digits (exact
// round trips), for compare.py to check bit for bit against the Rust `fop` command:
//   {"kind": "solve", ...}       every problem, default settings (as `fop solve`)
//   {"kind": "closure", ...}     problems of a *closure*.jsonl file (as `fop closure`)
//   {"kind": "worst_case", ...}  problems with a wrench_box (as `fop worst-case`)
//
//   problems_check OUT.jsonl FILE...
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <fop.hpp>

#ifdef FOP_HAS_EIGEN
#include <Eigen/Core>
#endif

namespace {

std::string num(double x) {
  if (!std::isfinite(x)) return "null";
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", x);
  std::string s = buf;
  // A JSON reader takes "-0" for the integer 0: keep every number a float (and -0.0 signed).
  if (s.find_first_of(".e") == std::string::npos) s += ".0";
  return s;
}

std::string arr(const double* x, std::size_t n) {
  std::string s = "[";
  for (std::size_t i = 0; i < n; ++i) {
    if (i) s += ",";
    s += num(x[i]);
  }
  return s + "]";
}

std::string base(const std::string& path) {
  auto k = path.find_last_of('/');
  return k == std::string::npos ? path : path.substr(k + 1);
}

void solve(std::ostream& out, const std::string& file, int line, const fop::Problem& p) {
  fop::Solver s(p);
  fop::Solution sol = s.solve();
  std::size_t m = p.num_contacts();
  out << "{\"kind\":\"solve\",\"file\":\"" << file << "\",\"line\":" << line
      << ",\"status\":\"" << fop::name(sol.status_enum()) << "\",\"value\":"
      << num(sol.value) << ",\"lower_bound\":" << num(sol.lower_bound) << ",\"dual\":"
      << arr(sol.dual, 6) << ",\"newton_steps\":" << sol.steps.total;
  if (sol.has_forces) {
#ifdef FOP_HAS_EIGEN
    // The Eigen overloads: an M x 4 and an M x 6 row-major matrix.
    auto local = s.forces_local_matrix();
    auto global = s.forces_global_matrix();
    const double* lp = local.data();
    const double* gp = global.data();
#else
    std::vector<std::array<double, 4>> lv = s.forces_local();
    std::vector<fop::Wrench> gv = s.forces_global();
    const double* lp = lv[0].data();
    const double* gp = gv[0].data();
#endif
    out << ",\"forces\":[";
    for (std::size_t i = 0; i < m; ++i) {
      if (i) out << ",";
      out << arr(lp + 4 * i, p.contact(i).is_soft() ? 4 : 3);
    }
    out << "],\"forces_global\":[";
    for (std::size_t i = 0; i < m; ++i) {
      if (i) out << ",";
      out << arr(gp + 6 * i, 6);
    }
    out << "]";
  } else {
    out << ",\"forces\":null,\"forces_global\":null";
  }
  if (auto cert = s.certificate()) out << ",\"certificate\":" << arr(cert->v.data(), 6);
  out << "}\n";
}

void closure(std::ostream& out, const std::string& file, int line, const fop::Problem& p) {
  fop::Closure c = fop::force_closure(p);
  out << "{\"kind\":\"closure\",\"file\":\"" << file << "\",\"line\":" << line
      << ",\"force_closure\":"
      << (c.verdict == FOP_VERDICT_CLOSURE ? "true"
                                           : c.verdict == FOP_VERDICT_NO_CLOSURE ? "false"
                                                                                 : "null")
      << ",\"closure_measure\":" << num(c.measure) << ",\"closure_measure_lower\":"
      << num(c.measure_lower) << ",\"fops\":" << c.fops << ",\"newton_steps\":" << c.newton_steps;
  if (c.has_failure)
    out << ",\"failure_unit\":" << c.failure_unit << ",\"certificate\":"
        << (c.has_certificate ? arr(c.certificate, 6) : std::string("null"));
  out << "}\n";
}

void worst(std::ostream& out, const std::string& file, int line, const fop::Problem& p) {
  fop::WorstCase w = fop::worst_case(p);
  out << "{\"kind\":\"worst_case\",\"file\":\"" << file << "\",\"line\":" << line
      << ",\"status\":\"" << fop::name(w.status_enum()) << "\",\"worst_case\":" << num(w.value)
      << ",\"lower_bound\":" << num(w.lower_bound) << ",\"vertex\":" << arr(w.vertex, 6)
      << ",\"vertex_index\":" << w.vertex_index << ",\"fops\":" << w.fops
      << ",\"newton_steps\":" << w.newton_steps << ",\"short_circuited\":" << w.short_circuited
      << "}\n";
}

void one(std::ostream& out, const std::string& path, int line, const std::string& text) {
  fop::Problem p = fop::Problem::from_json(text);
  std::string file = base(path);
  solve(out, file, line, p);
  if (file.find("closure") != std::string::npos) closure(out, file, line, p);
  if (p.wrench_box()) worst(out, file, line, p);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: %s OUT.jsonl FILE...\n", argv[0]);
    return 2;
  }
  std::ofstream out(argv[1]);
  int problems = 0;
  try {
    for (int a = 2; a < argc; ++a) {
      std::string path = argv[a];
      std::ifstream in(path);
      if (!in) throw std::runtime_error("cannot read " + path);
      if (path.size() > 6 && path.compare(path.size() - 6, 6, ".jsonl") == 0) {
        std::string text;
        int line = 0;
        while (std::getline(in, text)) {
          ++line;
          if (text.find_first_not_of(" \t\r") == std::string::npos) continue;
          one(out, path, line, text);
          ++problems;
        }
      } else {
        std::stringstream ss;
        ss << in.rdbuf();
        one(out, path, 1, ss.str());
        ++problems;
      }
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "problems_check: %s\n", e.what());
    return 1;
  }
  std::printf("problems_check: %d problems solved through libfop %s%s\n", problems, fop::version(),
#ifdef FOP_HAS_EIGEN
              " (Eigen overloads)"
#else
              ""
#endif
  );
  return problems > 0 ? 0 : 1;
}
