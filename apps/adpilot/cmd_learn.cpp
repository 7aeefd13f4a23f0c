// adpilot learn: offline Algorithm 2 from recorded samples (CSV k,x1..xn,u1..um[,episode]), and
// with --output-feedback Algorithm 4 from inputs and outputs only (CSV k,u1..um,y1..yr[,episode]).
#include <iostream>

#include "adpilot/adp/output_feedback_learner.hpp"
#include "adpilot/adp/state_feedback_learner.hpp"
#include "adpilot/args.hpp"
#include "adpilot/command.hpp"
#include "adpilot/format.hpp"
#include "adpilot/json.hpp"
#include "adpilot/learn_raw.hpp"
#include "adpilot/runtime/sample_csv.hpp"

namespace adpilot::cli {
namespace {

// The fields both learners' --json share: the data's episodes and gaps, the status, K and P (only
// when learning succeeded), the iterations with ‖ΔP‖ and the rank test.
template <class Samples, class Result>
void add_result_json(json::Object& obj, const Samples& samples, const Result& result) {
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
}

struct LearnOptions {
  std::vector<double> k0, q, r;
  adp::LearnerOptions learner;
  bool eps_given = false, max_iterations_given = false;
  bool json = false;
};

// Diagonal weight from --q / --r, identity by default.
template <int D>
Eigen::Matrix<double, D, D> diagonal(const std::vector<double>& v, const char* option,
                                     const char* what) {
  Eigen::Matrix<double, D, D> w = Eigen::Matrix<double, D, D>::Identity();
  if (v.empty()) {
    return w;
  }
  if (static_cast<int>(v.size()) != D) {
    throw UsageError(std::string(option) + " needs " + std::to_string(D) +
                     " values (the diagonal of " + what + "), got " + std::to_string(v.size()));
  }
  for (int i = 0; i < D; ++i) {
    w(i, i) = v[i];
  }
  return w;
}

// "u1(k-1),…,u1(k-N),y1(k-1),y2(k-1),…": the order of z and of the columns of K (eq. (25)).
std::string z_order(int m, int r, int n_obs) {
  std::string out;
  for (int i = 1; i <= n_obs; ++i) {
    for (int a = 1; a <= m; ++a) {
      out += (out.empty() ? "" : ",") + ("u" + std::to_string(a)) + "(k-" + std::to_string(i) + ")";
    }
  }
  for (int i = 1; i <= n_obs; ++i) {
    for (int a = 1; a <= r; ++a) {
      out += ",y" + std::to_string(a) + "(k-" + std::to_string(i) + ")";
    }
  }
  return out;
}

template <int M, int R, int Nobs>
int learn_output(const runtime::IoSamples& samples, const LearnOptions& o) {
  using Learner = adp::OutputFeedbackLearner<M, R, Nobs>;
  const auto q = diagonal<R>(o.q, "--q", "Q on y");
  const auto r = diagonal<M>(o.r, "--r", "R");
  if (static_cast<int>(o.k0.size()) != M * Learner::kZ) {
    throw UsageError("--k0 needs " + std::to_string(M * Learner::kZ) + " values (K0 on z is " +
                     std::to_string(M) + "x" + std::to_string(Learner::kZ) + ", row by row, z = " +
                     z_order(M, R, Nobs) + "), got " + std::to_string(o.k0.size()));
  }
  typename Learner::Gain k0;
  for (int i = 0; i < M; ++i) {
    for (int j = 0; j < Learner::kZ; ++j) {
      k0(i, j) = o.k0[i * Learner::kZ + j];
    }
  }
  adp::LearnerOptions options = Learner::default_options();
  if (o.eps_given) {
    options.epsilon = o.learner.epsilon;
  }
  if (o.max_iterations_given) {
    options.max_iterations = o.learner.max_iterations;
  }
  Learner learner(q, r, options);  // throws std::invalid_argument on bad weights
  for (const auto& row : samples.rows) {
    if (row.restart) {
      learner.start_episode();
    }
    learner.add_sample(Eigen::Map<const typename Learner::Input>(row.u.data()),
                       Eigen::Map<const typename Learner::Output>(row.y.data()));
  }
  const auto result = learner.learn(k0);

  if (o.json) {
    json::Object obj;
    obj.str("algorithm", "output_feedback").num("m", M).num("r", R).num("n_obs", Nobs);
    obj.str("z", z_order(M, R, Nobs));
    obj.num("samples", learner.sample_count());
    add_result_json(obj, samples, result);
    std::cout << obj.done() << "\n";
  } else {
    std::cout << "samples        " << learner.sample_count() << " transitions from "
              << samples.rows.size() << " rows, " << samples.episodes << " episode(s)"
              << (samples.gaps ? ", " + std::to_string(samples.gaps) + " gap(s)" : "") << "\n";
    std::cout << "z              " << z_order(M, R, Nobs) << "\n";
    std::cout << "rank (30)      " << result.rank.rank << " / " << result.rank.required
              << (result.rank.satisfied() ? "" : "  (NOT satisfied)") << "\n";
    std::cout << "condition      " << result.rank.condition << "  (column-equilibrated data)\n";
    if (result.ok()) {
      std::cout << "iterations     " << result.iterations
                << (result.converged ? " (converged)" : " (max_iterations reached)") << "\n";
      for (int i = 0; i < M; ++i) {
        std::cout << (i == 0 ? "K (on z)       " : "               ") << row_text(result.k, i)
                  << "\n";
      }
      for (int i = 0; i < Learner::kZ; ++i) {
        std::cout << (i == 0 ? "P (on z)       " : "               ") << row_text(result.p, i)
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

int run_output_feedback(const std::string& path, long n_obs, const LearnOptions& o) {
  runtime::IoSamples samples;
  try {
    samples = runtime::io_samples_from_csv(runtime::read_numeric_csv(path), path);
  } catch (const runtime::CsvError& e) {
    std::cerr << "adpilot learn: error: " << e.what() << "\n";
    return 1;
  }
  try {
    if (samples.m == 1 && samples.r == 2 && n_obs == 2)
      return learn_output<1, 2, 2>(samples, o);
    if (samples.m == 1 && samples.r == 1 && n_obs == 2)
      return learn_output<1, 1, 2>(samples, o);
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  }
  std::cerr << "adpilot learn: error: " << path << ": m = " << samples.m << ", r = " << samples.r
            << ", --n-obs " << n_obs
            << " is not supported with --output-feedback (supported (m, r, N): (1,2,2), "
               "(1,1,2))\n";
  return 1;
}

// K0 from --k0: m×n values, row by row.
template <int N, int M>
Eigen::Matrix<double, M, N> state_gain(const std::vector<double>& values) {
  if (static_cast<int>(values.size()) != N * M) {
    throw UsageError("--k0 needs " + std::to_string(N * M) + " values (K0 is " + std::to_string(M) +
                     "x" + std::to_string(N) + ", row by row), got " +
                     std::to_string(values.size()));
  }
  Eigen::Matrix<double, M, N> k0;
  for (int i = 0; i < M; ++i) {
    for (int j = 0; j < N; ++j) {
      k0(i, j) = values[i * N + j];
    }
  }
  return k0;
}

// --json of Algorithm 2: one JSON object (K and P only when learning succeeded).
template <int N, int M, class Result>
void print_state_json(const runtime::StateSamples& samples, int sample_count,
                      const Result& result) {
  json::Object obj;
  obj.num("n", N).num("m", M).num("samples", sample_count);
  add_result_json(obj, samples, result);
  std::cout << obj.done() << "\n";
}

// The summary of Algorithm 2: the data, the rank condition (17), and K and P when learned.
template <int N, int M, class Result>
void print_state_text(const runtime::StateSamples& samples, int sample_count,
                      const Result& result) {
  std::cout << "samples        " << sample_count << " transitions from " << samples.rows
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

// Algorithm 2 on the recorded transitions, for n states and m inputs.
template <int N, int M>
int learn(const runtime::StateSamples& samples, const LearnOptions& o) {
  using Learner = adp::StateFeedbackLearner<N, M>;
  // Diagonal Q and R from --q and --r, identity by default.
  const typename Learner::StateMatrix q = diagonal<N>(o.q, "--q", "Q");
  const typename Learner::InputMatrix r = diagonal<M>(o.r, "--r", "R");
  const typename Learner::Gain k0 = state_gain<N, M>(o.k0);
  Learner learner(q, r, o.learner);  // throws std::invalid_argument on bad weights
  for (const auto& t : samples.transitions) {
    learner.add_sample(Eigen::Map<const typename Learner::State>(t.x.data()),
                       Eigen::Map<const typename Learner::Input>(t.u.data()),
                       Eigen::Map<const typename Learner::State>(t.x_next.data()));
  }
  const auto result = learner.learn(k0);

  if (o.json) {
    print_state_json<N, M>(samples, learner.sample_count(), result);
  } else {
    print_state_text<N, M>(samples, learner.sample_count(), result);
  }
  if (!result.ok()) {
    std::cerr << "adpilot learn: error: " << adp::to_string(result.status) << ": " << result.message
              << "\n";
    return 1;
  }
  return 0;
}

// The command line of the CSV paths (state and output feedback); the help ends with the
// raw-window path's.
ArgParser learn_parser() {
  ArgParser p("adpilot learn", "FILE.csv --k0 a,b,c,d [options]",
              "Offline data-driven policy iteration (the report's Algorithm 2) from recorded\n"
              "samples. CSV header: k,x1..xn,u1..um with an optional 'episode' column; rows of\n"
              "one episode are consecutive steps, and each pair of consecutive rows (k, k+1)\n"
              "is one transition. Supported sizes (n, m): (2,1), (3,1), (4,1), (2,2).\n\n"
              "--output-feedback: Algorithm 4 from inputs and outputs only. CSV header\n"
              "k,u1..um,y1..yr (optional 'episode'); row k holds u_k and y_k. The gain acts\n"
              "on z_k = [u_{k-1}..u_{k-N}, y_{k-1}..y_{k-N}] (eq. (25), each y's components\n"
              "consecutive); --k0 is K0 on z in that order, --q the diagonal of Q on y.\n"
              "Needs r*N = n (the car: y = lateral offset, heading; N = 2). Supported\n"
              "(m, r, N): (1,2,2), (1,1,2).\n\n" +
                  std::string(learn_raw_help()));
  p.add_option("--k0", "LIST", "initial stabilising gain K0, m*n values row by row (required)");
  p.add_option("--q", "LIST", "diagonal of Q (default: identity)");
  p.add_option("--r", "LIST", "diagonal of R (default: identity)");
  p.add_option("--eps", "E",
               "stop when ||P_j - P_{j-1}||_F < E (default 1e-9; 1e-5 with --output-feedback)");
  p.add_option("--max-iterations", "N", "at most N policy evaluations (default 30, max 64)");
  p.add_flag("--output-feedback", "learn from inputs and outputs only (Algorithm 4)");
  p.add_option("--n-obs", "N", "observability index N of z (with --output-feedback; required)");
  p.add_flag("--json", "print one JSON object instead of the summary");
  p.add_option("--raw", "FILE", "learn from a raw window instead (see above; needs --config)");
  return p;
}

// --n-obs: required with --output-feedback and refused without it; 0 for state feedback.
long read_n_obs(const ArgParser& p, bool output_feedback) {
  if (p.value("--n-obs") && !output_feedback) {
    throw UsageError("--n-obs needs --output-feedback");
  }
  long n_obs = 0;
  if (output_feedback) {
    if (!p.value("--n-obs")) {
      throw UsageError("--output-feedback needs --n-obs N (the observability index)");
    }
    n_obs = parse_long("--n-obs", *p.value("--n-obs"));
    if (n_obs < 1) {
      throw UsageError("--n-obs must be >= 1");
    }
  }
  return n_obs;
}

// K0, the weights, the learner's stopping rule and the output format.
LearnOptions read_learn_options(const ArgParser& p) {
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
    o.eps_given = true;
  }
  if (p.value("--max-iterations")) {
    o.learner.max_iterations =
        static_cast<int>(parse_long("--max-iterations", *p.value("--max-iterations")));
    o.max_iterations_given = true;
  }
  o.json = p.has("--json");
  return o;
}

// Algorithm 2 from the state CSV at `path`, for the supported sizes (n, m).
int run_state_feedback(const std::string& path, const LearnOptions& o) {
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

// adpilot learn: the raw-window path, or Algorithm 2 (4 with --output-feedback) on a CSV.
int run_learn(const std::vector<std::string>& args) {
  if (is_learn_raw(args)) {
    return run_learn_raw(args);  // the raw-window path (cmd_learn_raw.cpp)
  }
  ArgParser p = learn_parser();
  if (!p.parse(args)) {
    return 0;
  }
  if (p.positionals().size() != 1) {
    throw UsageError("expected exactly one CSV file (see adpilot learn --help)");
  }
  const bool output_feedback = p.has("--output-feedback");
  const long n_obs = read_n_obs(p, output_feedback);
  const LearnOptions o = read_learn_options(p);
  const std::string path = p.positionals()[0];
  if (output_feedback) {
    return run_output_feedback(path, n_obs, o);
  }
  return run_state_feedback(path, o);
}

const Registration kRegistration{"learn",
                                 "offline Algorithm 2 (or 4: --output-feedback) from recorded "
                                 "samples (CSV)",
                                 &run_learn};

}  // namespace
}  // namespace adpilot::cli
