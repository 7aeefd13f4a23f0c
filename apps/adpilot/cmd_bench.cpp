// adpilot bench: timing of the full-state learner (ns per add_sample, µs per complete learning),
// and with --output-feedback of the output-feedback learner (m = 1, r = 2, N = 2).
// A benchmark, never a test: numbers depend on the machine.
#include <algorithm>
#include <chrono>
#include <iostream>

#include "adpilot/adp/output_feedback_learner.hpp"
#include "adpilot/adp/state_feedback_learner.hpp"
#include "adpilot/args.hpp"
#include "adpilot/command.hpp"
#include "adpilot/json.hpp"
#include "adpilot/runtime/sample_csv.hpp"

namespace adpilot::cli {
namespace {

using Learner = adp::StateFeedbackLearner<4, 1>;
using Clock = std::chrono::steady_clock;

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

// Keeps the optimiser from discarding a result.
template <typename T>
void keep(const T& value) {
  asm volatile("" : : "g"(&value) : "memory");
}

// What one configuration measured: per run, the samples' time, the learning's and both.
struct Timings {
  std::vector<double> add_ns, learn_us, total_us;
  int iterations = 0;
  bool ok = true;
  std::vector<double> k;  // the last run's gain (m = 1: one row; peers check they agree)

  void add(Clock::time_point t0, Clock::time_point t1, Clock::time_point t2, std::size_t samples) {
    add_ns.push_back(std::chrono::duration<double, std::nano>(t1 - t0).count() /
                     static_cast<double>(samples));
    learn_us.push_back(std::chrono::duration<double, std::micro>(t2 - t1).count());
    total_us.push_back(std::chrono::duration<double, std::micro>(t2 - t0).count());
  }
};

void print(bool json_output, std::size_t samples, long repeat, const Timings& t) {
  if (json_output) {
    json::Object o;
    o.num("samples", static_cast<double>(samples)).num("repeat", static_cast<double>(repeat));
    o.num("ns_per_add_sample", median(t.add_ns)).num("us_per_learning", median(t.learn_us));
    o.num("us_samples_and_learning", median(t.total_us));
    o.num("iterations", t.iterations).boolean("ok", t.ok).raw("K", json::array(t.k));
    std::cout << o.done() << "\n";
  } else {
    std::cout << "samples          " << samples << " (repeat " << repeat << ", medians)\n"
              << "add_sample       " << median(t.add_ns) << " ns\n"
              << "learning         " << median(t.learn_us) << " us (" << t.iterations
              << " policy iterations)\n"
              << "both             " << median(t.total_us) << " us (from the samples to K)\n";
  }
}

// The output-feedback learner on a k,u1,y1,y2 record (adpilot sim lane-change --output-feedback
// --training-csv FILE).
int bench_output_feedback(const std::string& path, const std::vector<double>& k0v, long repeat,
                          bool json_output) {
  using OfbLearner = adp::OutputFeedbackLearner<1, 2, 2>;
  const auto samples = runtime::io_samples_from_csv(runtime::read_numeric_csv(path), path);
  if (samples.m != 1 || samples.r != 2) {
    throw UsageError(path + ": bench --output-feedback needs m = 1, r = 2 samples");
  }
  if (k0v.size() != 6) {
    throw UsageError("--k0 needs 6 values with --output-feedback (K0 on z)");
  }
  std::vector<OfbLearner::Input> u;
  std::vector<OfbLearner::Output> y;
  std::vector<bool> restart;
  for (const auto& row : samples.rows) {
    u.emplace_back(Eigen::Map<const OfbLearner::Input>(row.u.data()));
    y.emplace_back(Eigen::Map<const OfbLearner::Output>(row.y.data()));
    restart.push_back(row.restart);
  }
  const OfbLearner::Gain k0(Eigen::Map<const OfbLearner::Gain>(k0v.data()));
  Timings timings;
  std::size_t transitions = 0;
  for (long run = 0; run < repeat; ++run) {
    OfbLearner learner(Eigen::Matrix2d::Identity(), OfbLearner::InputMatrix::Identity());
    const auto t0 = Clock::now();
    for (std::size_t i = 0; i < u.size(); ++i) {
      if (restart[i]) {
        learner.start_episode();
      }
      learner.add_sample(u[i], y[i]);
    }
    const auto t1 = Clock::now();
    const auto result = learner.learn(k0);
    const auto t2 = Clock::now();
    keep(result);
    timings.ok = timings.ok && result.ok();
    timings.iterations = result.iterations;
    timings.k.assign(result.k.data(), result.k.data() + result.k.size());
    transitions = static_cast<std::size_t>(learner.sample_count());
    timings.add(t0, t1, t2, u.size());
  }
  print(json_output, transitions, repeat, timings);
  return timings.ok ? 0 : 1;
}

int run_bench(const std::vector<std::string>& args) {
  ArgParser p("adpilot bench", "FILE.csv --k0 LIST [--output-feedback] [--repeat N] [--json]",
              "Times the full-state learner (n = 4, m = 1) on recorded samples: nanoseconds per\n"
              "add_sample and microseconds per complete learning (every policy iteration, from\n"
              "the accumulated data), as the median over --repeat runs. Make the CSV with\n"
              "adpilot sim lane-change --training-csv FILE; tools/run-bench runs this beside the\n"
              "numpy implementation (tools/bench/learn_numpy.py) on the same file.");
  p.add_option("--k0", "LIST",
               "initial stabilising gain (4 values, required; 6 on z with --output-feedback)");
  p.add_flag("--output-feedback",
             "time the output-feedback learner (m = 1, r = 2, N = 2) on a k,u1,y1,y2 CSV");
  p.add_option("--repeat", "N", "number of timed runs (default 2000)");
  p.add_flag("--json", "print one JSON object");
  if (!p.parse(args)) {
    return 0;
  }
  if (p.positionals().size() != 1) {
    throw UsageError("expected exactly one CSV file");
  }
  if (!p.value("--k0")) {
    throw UsageError("--k0 is required");
  }
  const auto k0v = parse_double_list("--k0", *p.value("--k0"));
  const long repeat = p.value("--repeat") ? parse_long("--repeat", *p.value("--repeat")) : 2000;
  if (repeat < 1 || repeat > 10000000) {
    throw UsageError("--repeat must be in [1, 10000000]");
  }
  if (p.has("--output-feedback")) {
    return bench_output_feedback(p.positionals()[0], k0v, repeat, p.has("--json"));
  }
  if (k0v.size() != 4) {
    throw UsageError("--k0 needs 4 values");
  }
  const std::string path = p.positionals()[0];
  const auto samples = runtime::state_samples_from_csv(runtime::read_numeric_csv(path), path);
  if (samples.n != 4 || samples.m != 1) {
    throw UsageError(path + ": bench needs n = 4, m = 1 samples");
  }
  std::vector<Learner::State> x, xn;
  std::vector<Learner::Input> u;
  for (const auto& t : samples.transitions) {
    x.emplace_back(Eigen::Map<const Learner::State>(t.x.data()));
    u.emplace_back(Eigen::Map<const Learner::Input>(t.u.data()));
    xn.emplace_back(Eigen::Map<const Learner::State>(t.x_next.data()));
  }
  Learner::Gain k0;
  k0 << k0v[0], k0v[1], k0v[2], k0v[3];

  Timings timings;
  for (long run = 0; run < repeat; ++run) {
    Learner learner(Eigen::Matrix4d::Identity(), Learner::InputMatrix::Identity(), {});
    const auto t0 = Clock::now();
    for (std::size_t i = 0; i < x.size(); ++i) {
      learner.add_sample(x[i], u[i], xn[i]);
    }
    const auto t1 = Clock::now();
    const auto result = learner.learn(k0);
    const auto t2 = Clock::now();
    keep(result);
    timings.ok = timings.ok && result.ok();
    timings.iterations = result.iterations;
    timings.k.assign(result.k.data(), result.k.data() + result.k.size());
    timings.add(t0, t1, t2, x.size());
  }
  print(p.has("--json"), x.size(), repeat, timings);
  return timings.ok ? 0 : 1;
}

const Registration kRegistration{"bench", "time the learner (ns per sample, us per learning)",
                                 &run_bench};

}  // namespace
}  // namespace adpilot::cli
