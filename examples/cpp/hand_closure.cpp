// hand_closure: is a grasp in force closure, and how strong is it? For each problem of a
// file (one JSON document, or JSON Lines such as examples/problems/closure.jsonl), test force
// closure with fop::force_closure and print the measure G (any wrench w needs at most
// G * |w|_1) or the wrench that cannot be resisted with its certificate; then the worst case
// of a built-in three-finger hand with a palm under gravity plus a disturbance box.
//
//   hand_closure [PROBLEMS.jsonl]
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <string>

#include <fop.hpp>

static void report(const std::string& label, const fop::Problem& p) {
  fop::Closure c = fop::force_closure(p, fop::Settings().with_rel_tol(1e-6));
  if (c.is_closure()) {
    std::printf("%s: force closure, G in [%.6g, %.6g] (%llu FOPs, %llu Newton steps)\n",
                label.c_str(), c.measure_lower, c.measure, (unsigned long long)c.fops,
                (unsigned long long)c.newton_steps);
  } else if (c.verdict == FOP_VERDICT_NO_CLOSURE) {
    std::printf("%s: not force closure: unit wrench %u cannot be resisted", label.c_str(),
                c.failure_unit);
    if (c.has_certificate)
      std::printf(", certificate v = [%.4g %.4g %.4g %.4g %.4g %.4g]", c.certificate[0],
                  c.certificate[1], c.certificate[2], c.certificate[3], c.certificate[4],
                  c.certificate[5]);
    std::printf("\n");
  } else {
    std::printf("%s: undecided (G >= %.6g)\n", label.c_str(), c.measure_lower);
  }
}

int main(int argc, char** argv) {
  try {
    if (argc > 1) {
      std::ifstream in(argv[1]);
      if (!in) {
        std::fprintf(stderr, "hand_closure: cannot read %s\n", argv[1]);
        return 2;
      }
      std::string line;
      int n = 0;
      while (std::getline(in, line)) {
        ++n;
        if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
        fop::Problem p = fop::Problem::from_json(line);
        report(p.name().empty() ? "line " + std::to_string(n) : p.name(), p);
      }
    }

    // Three fingers at 120 degrees around a 4 cm cylinder and a palm below it (mu = 0.5).
    const double s = std::sqrt(3.0) / 2.0;
    std::array<fop::Contact, 4> hand = {
        fop::Contact::point({0.04, 0.0, 0.0}, {-1.0, 0.0, 0.0}, 0.5),
        fop::Contact::point({-0.02, 0.04 * s, 0.0}, {0.5, -s, 0.0}, 0.5),
        fop::Contact::point({-0.02, -0.04 * s, 0.0}, {0.5, s, 0.0}, 0.5),
        fop::Contact::point({0.0, 0.0, -0.03}, {0.0, 0.0, 1.0}, 0.5),
    };
    fop::Problem p(hand, {0.0, 0.0, -4.905, 0.0, 0.0, 0.0});
    report("three fingers and a palm", p);
    fop::WrenchBox box{{-1.0, -1.0, -6.0, -0.02, -0.02, -0.02}, {1.0, 1.0, -4.0, 0.02, 0.02, 0.02}};
    fop::WorstCase w = fop::worst_case(p, box, fop::Settings().with_rel_tol(1e-4));
    std::printf("worst case over gravity +- disturbance: %s, F* in [%.6g, %.6g] at vertex %d "
                "(%llu FOPs, %llu short-circuited)\n",
                fop::name(w.status_enum()), w.lower_bound, w.value, w.vertex_index,
                (unsigned long long)w.fops, (unsigned long long)w.short_circuited);

    // Bad input is an exception naming the field.
    try {
      hand[1].mu = -0.5;
      fop::Problem bad(hand, {0.0, 0.0, -4.905, 0.0, 0.0, 0.0});
      std::fprintf(stderr, "hand_closure: a negative mu was accepted\n");
      return 1;
    } catch (const fop::Error& e) {
      std::printf("rejected as expected: %s (field %s, contact %d)\n", e.what(),
                  e.field().c_str(), e.contact());
    }
    return w.status_enum() == fop::Status::Optimal ? 0 : 1;
  } catch (const fop::Error& e) {
    std::fprintf(stderr, "hand_closure: %s\n", e.what());
    return 1;
  }
}
