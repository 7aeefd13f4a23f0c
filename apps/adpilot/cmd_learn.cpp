// adpilot learn: offline Algorithm 2 from recorded samples (CSV k,x1..xn,u1..um[,episode]).
#include <iostream>

#include "adpilot/adp/state_feedback_learner.hpp"
#include "adpilot/args.hpp"
#include "adpilot/command.hpp"
#include "adpilot/format.hpp"
#include "adpilot/json.hpp"
#include "adpilot/runtime/sample_csv.hpp"

namespace adpilot::cli {
namespace {

struct LearnOptions {
  std::vector<double> k0, q, r;
  adp::LearnerOptions learner;
  bool json = false;
};

template <int N, int M>
int learn(const runtime::StateSamples& samples, const LearnOptions& o) {
  using Learner = adp::StateFeedbackLearner<N, M>;
  typename Learner::StateMatrix q = Learner::StateMatrix::Identity();
  typename Learner::InputMatrix r = Learner::InputMatrix::Identity();
  if (!o.q.empty()) {
    if (static_cast<int>(o.q.size()) != N) {
      throw UsageError("--q needs " + std::to_string(N) + " values (the diagonal of Q), got " +
                       std::to_string(o.q.size()));
    }
    for (int i = 0; i < N; ++i) {
      q(i, i) = o.q[i];
    }
  }
  if (!o.r.empty()) {
    if (static_cast<int>(o.r.size()) != M) {
      throw UsageError("--r needs " + std::to_string(M) + " values (the diagonal of R), got " +
                       std::to_string(o.r.size()));
    }
    for (int i = 0; i < M; ++i) {
      r(i, i) = o.r[i];
    }
  }
  if (static_cast<int>(o.k0.size()) != N * M) {
    throw UsageError("--k0 needs " + std::to_string(N * M) + " values (K0 is " + std::to_string(M) +
                     "x" + std::to_string(N) + ", row by row), got " + std::to_string(o.k0.size()));
  }
  typename Learner::Gain k0;
  for (int i = 0; i < M; ++i) {
    for (int j = 0; j < N; ++j) {
      k0(i, j) = o.k0[i * N + j];
    }
  }
  Learner learner(q, r, o.learner);  // throws std::invalid_argument on bad weights
  for (const auto& t : samples.transitions) {
    learner.add_sample(Eigen::Map<const typename Learner::State>(t.x.data()),
                       Eigen::Map<const typename Learner::Input>(t.u.data()),
                       Eigen::Map<const typename Learner::State>(t.x_next.data()));
  }
  const auto result = learner.learn(k0);

  if (o.json) {
    json::Object obj;
    obj.num("n", N).num("m", M).num("samples", learner.sample_count());
    obj.num("episodes", samples.episodes).num("gaps", samples.gaps);
    obj.str("status", adp::to_string(result.status)).str("message", result.message);
    if (result.ok()) {
      obj.raw("K", json::matrix(result.k)).raw("P", json::matrix(result.p));
    }
    std::vector<double> dp(result.delta_p.begin(),
                           result.delta_p.begin() + std::max(0, result.iterations - 1));
    obj.num("iterations", result.iterations).boolean("converged", result.converged);
    obj.num("rank", result.rank.rank).num("rank_required", result.rank.required);
    obj.num("condition", result.rank.condition).raw("delta_p", json::array(dp));
    std::cout << obj.done() << "\n";
  } else {
    std::cout << "samples        " << learner.sample_count() << " transitions from " << samples.rows
              << " rows, " << samples.episodes << " episode(s)"
              << (samples.gaps ? ", " + std::to_string(samples.gaps) + " gap(s) skipped" : "")
              << "\n";
    std::cout << "rank (17)      " << result.rank.rank << " / " << result.rank.required
              << (result.rank.satisfied() ? "" : "  (NOT satisfied)") << "\n";
    std::cout << "condition      " << result.rank.condition << "  (column-equilibrated data)\n";
    if (result.ok()) {
      std::cout << "iterations     " << result.iterations
                << (result.converged ? " (converged)" : " (max_iterations reached)") << "\n";
      for (int i = 0; i < M; ++i) {
        std::cout << (i == 0 ? "K              " : "               ") << row_text(result.k, i)
                  << "\n";
      }
      for (int i = 0; i < N; ++i) {
        std::cout << (i == 0 ? "P              " : "               ") << row_text(result.p, i)
                  << "\n";
      }
    }
  }
  if (!result.ok()) {
    std::cerr << "adpilot learn: error: " << adp::to_string(result.status) << ": " << result.message
              << "\n";
    return 1;
  }
  return 0;
}

int run_learn(const std::vector<std::string>& args) {
  ArgParser p("adpilot learn", "FILE.csv --k0 a,b,c,d [options]",
              "Offline data-driven policy iteration (the report's Algorithm 2) from recorded\n"
              "samples. CSV header: k,x1..xn,u1..um with an optional 'episode' column; rows of\n"
              "one episode are consecutive steps, and each pair of consecutive rows (k, k+1)\n"
              "is one transition. Supported sizes (n, m): (2,1), (3,1), (4,1), (2,2).");
  p.add_option("--k0", "LIST", "initial stabilising gain K0, m*n values row by row (required)");
  p.add_option("--q", "LIST", "diagonal of Q (default: identity)");
  p.add_option("--r", "LIST", "diagonal of R (default: identity)");
  p.add_option("--eps", "E", "stop when ||P_j - P_{j-1}||_F < E (default 1e-9)");
  p.add_option("--max-iterations", "N", "at most N policy evaluations (default 30, max 64)");
  p.add_flag("--json", "print one JSON object instead of the summary");
  if (!p.parse(args)) {
    return 0;
  }
  if (p.positionals().size() != 1) {
    throw UsageError("expected exactly one CSV file (see adpilot learn --help)");
  }
  LearnOptions o;
  if (!p.value("--k0")) {
    throw UsageError("--k0 is required");
  }
  o.k0 = parse_double_list("--k0", *p.value("--k0"));
  if (p.value("--q")) {
    o.q = parse_double_list("--q", *p.value("--q"));
  }
  if (p.value("--r")) {
    o.r = parse_double_list("--r", *p.value("--r"));
  }
  if (p.value("--eps")) {
    o.learner.epsilon = parse_double("--eps", *p.value("--eps"));
  }
  if (p.value("--max-iterations")) {
    o.learner.max_iterations =
        static_cast<int>(parse_long("--max-iterations", *p.value("--max-iterations")));
  }
  o.json = p.has("--json");

  const std::string path = p.positionals()[0];
  runtime::StateSamples samples;
  try {
    samples = runtime::state_samples_from_csv(runtime::read_numeric_csv(path), path);
  } catch (const runtime::CsvError& e) {
    std::cerr << "adpilot learn: error: " << e.what() << "\n";
    return 1;
  }
  try {
    if (samples.n == 2 && samples.m == 1)
      return learn<2, 1>(samples, o);
    if (samples.n == 3 && samples.m == 1)
      return learn<3, 1>(samples, o);
    if (samples.n == 4 && samples.m == 1)
      return learn<4, 1>(samples, o);
    if (samples.n == 2 && samples.m == 2)
      return learn<2, 2>(samples, o);
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  }
  std::cerr << "adpilot learn: error: " << path << ": n = " << samples.n << ", m = " << samples.m
            << " is not supported (supported: (2,1), (3,1), (4,1), (2,2))\n";
  return 1;
}

const Registration kRegistration{"learn", "offline Algorithm 2 from recorded samples (CSV)",
                                 &run_learn};

}  // namespace
}  // namespace adpilot::cli
