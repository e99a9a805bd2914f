// controller: a 1 kHz control loop against a running fopd daemon, in C++ through fop.hpp.
// It registers the fopd demo's grasp (five contacts on a 0.5 kg box), then every millisecond
// sends the wrench of the demo's figure-eight motion without blocking and polls for the
// answer until it arrives or the next cycle is due (a late answer is picked up in the next
// cycle, which then sends nothing). It reports the round trips (send to answer) as
// percentiles, the cycles without a fresh answer and the rate held.
//
//   fopd run --service fopd-bench &           # or: cargo run --release -p fopd -- run ...
//   controller --service fopd-bench --seconds 10
//
// The loop itself allocates nothing and takes no lock (fop.h, ALLOCATION AND REALTIME):
// the client calls are noexcept and return a fop::Code. examples/controller.rs is the same
// loop with the Rust client (BENCHMARKS.md compares the two side by side).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <thread>
#include <vector>

#include <fop.hpp>

using Clock = std::chrono::steady_clock;

static double percentile(const std::vector<double>& sorted, double p) {
  if (sorted.empty()) return NAN;
  std::size_t k = static_cast<std::size_t>(std::ceil(p * static_cast<double>(sorted.size())));
  k = std::min(std::max<std::size_t>(k, 1), sorted.size());
  return sorted[k - 1];
}

int main(int argc, char** argv) {
  fop::ClientOptions opts;
  opts.service = "fopd";
  opts.wait = fop::Wait::Spin;
  opts.timeout_us = 20000;
  double seconds = 5.0;
  const double rate_hz = 1000.0;
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    if (a == "--service" && i + 1 < argc) {
      opts.service = argv[++i];
    } else if (a == "--seconds" && i + 1 < argc) {
      seconds = std::atof(argv[++i]);
    } else {
      std::fprintf(stderr, "usage: %s [--service NAME] [--seconds S]\n", argv[0]);
      return 2;
    }
  }
  try {
    fop::Client client(opts);
    fop::Problem grasp = fop::Problem::demo();
    fop::Vec3 size{};
    fop_demo_object_size(size.data());
    fop::Response first = client.register_grasp(grasp, fop::Settings(), &size);
    std::printf("registered session %llu on %s (first solve: %s, F_max %.3f N)\n",
                (unsigned long long)client.session(), opts.service.c_str(),
                fop::name(static_cast<fop::Status>(first.status)), first.f_max);

    const auto period = std::chrono::nanoseconds(static_cast<long long>(1e9 / rate_hz));
    const long cycles = std::lround(seconds * rate_hz);
    std::vector<double> rtt_us;  // reserved before the loop: no allocation inside it
    rtt_us.reserve(static_cast<std::size_t>(cycles));
    long answered = 0, missed = 0, timeouts = 0, errors = 0, not_optimal = 0;
    double peak = 0.0;
    fop::Response r{};
    fop::Wrench w{};
    fop::Pose pose{};
    Clock::time_point sent{};
    const Clock::time_point start = Clock::now();
    for (long k = 0; k < cycles; ++k) {
      const Clock::time_point due = start + k * period;
      const Clock::time_point next = due + period;
      std::this_thread::sleep_until(due);
      if (!client.pending()) {
        const double t = static_cast<double>(k) / rate_hz;
        fop_demo_wrench_at(t, w.data());
        fop_demo_pose_at(t, pose.data());
        sent = Clock::now();
        if (client.send_at(w, pose) != fop::Code::Ok) {
          ++errors;
          continue;
        }
      }
      bool got = false;
      for (;;) {
        fop::Code c = client.poll(r, got);
        if (c == fop::Code::Timeout) {
          ++timeouts;
          break;
        }
        if (c != fop::Code::Ok) {
          ++errors;
          break;
        }
        if (got || Clock::now() >= next) break;
      }
      if (got) {
        ++answered;
        rtt_us.push_back(std::chrono::duration<double, std::micro>(Clock::now() - sent).count());
        peak = std::max(peak, r.f_max);
        if (r.status != FOP_STATUS_OPTIMAL) ++not_optimal;
        // ... here the controller would command r.forces[0..r.num_contacts) to the fingers ...
      } else {
        ++missed;
      }
    }
    const double elapsed = std::chrono::duration<double>(Clock::now() - start).count();
    std::sort(rtt_us.begin(), rtt_us.end());
    double mean = 0.0;
    for (double x : rtt_us) mean += x;
    mean /= rtt_us.empty() ? 1.0 : static_cast<double>(rtt_us.size());
    std::printf("%ld cycles in %.3f s (%.1f Hz): %ld answers, %ld cycles without a fresh answer "
                "(%ld timeouts), %ld errors, %ld not optimal, peak F_max %.2f N\n",
                cycles, elapsed, static_cast<double>(cycles) / elapsed, answered, missed,
                timeouts, errors, not_optimal, peak);
    std::printf("round trip us: p50 %.2f p90 %.2f p99 %.2f p99.9 %.2f max %.2f mean %.2f (n %zu)\n",
                percentile(rtt_us, 0.50), percentile(rtt_us, 0.90), percentile(rtt_us, 0.99),
                percentile(rtt_us, 0.999), rtt_us.empty() ? NAN : rtt_us.back(), mean,
                rtt_us.size());
    std::printf("last forces (object frame, N):");
    for (std::size_t i = 0; i < r.num_contacts; ++i)
      std::printf(" [%.3f %.3f %.3f]", r.forces[i][0], r.forces[i][1], r.forces[i][2]);
    std::printf("\n");
    // A late unregister is not a failure of the loop: the daemon frees the slot when the
    // client's port closes (the destructor).
    if (fop_client_unregister(client.get()) != FOP_OK)
      std::fprintf(stderr, "unregister: %s\n", fop::last_error_message());
    // Success: no errors and answers came (how many cycles went without a fresh answer on a
    // loaded machine is reported above, not judged here).
    return (errors == 0 && answered > 0) ? 0 : 1;
  } catch (const fop::Error& e) {
    std::fprintf(stderr, "controller: %s\n", e.what());
    return 1;
  }
}
