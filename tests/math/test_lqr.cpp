// Model-based LQ tools against values from a second method: SciPy 1.17.1
// (scipy.linalg.solve_discrete_are / solve_discrete_lyapunov, NumPy 2.4.6), recorded here.
#include <catch2/catch.hpp>

#include <cmath>

#include "adpilot/math/lqr.hpp"
#include "adpilot/math/partial_state_gain.hpp"

using namespace adpilot::math;

namespace {
Eigen::MatrixXd rowmajor(int rows, int cols, std::initializer_list<double> v) {
  Eigen::MatrixXd m(rows, cols);
  auto it = v.begin();
  for (int i = 0; i < rows; ++i) {
    for (int j = 0; j < cols; ++j) {
      m(i, j) = *it++;
    }
  }
  return m;
}
double rel(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return (a - b).norm() / b.norm();
}
}  // namespace

TEST_CASE("Lyapunov solve matches SciPy's solve_discrete_lyapunov(A', Q)") {
  const auto a = rowmajor(3, 3, {0.9, 0.2, 0.0, -0.1, 0.7, 0.3, 0.05, 0.0, 0.5});
  const auto q = rowmajor(3, 3, {2, 0.3, 0, 0.3, 1, 0.1, 0, 0.1, 0.5});
  const auto x_scipy = rowmajor(3, 3,
                                {7.830030141193874, 3.7892317500510373, 1.5597765932376602,
                                 3.7892317500510373, 4.655266854239306, 2.247596313410896,
                                 1.5597765932376602, 2.2475963134108956, 2.1243372145397417});
  const Eigen::MatrixXd x = solve_discrete_lyapunov(a, q);
  CHECK(rel(x, x_scipy) < 1e-13);
  CHECK((a.transpose() * x * a - x + q).norm() < 1e-13);
}

TEST_CASE("Lyapunov solve refuses a non-unique problem") {
  const auto a = rowmajor(2, 2, {1.0, 0.0, 0.0, 0.5});  // λ1·λ1 = 1
  CHECK_THROWS_AS(solve_discrete_lyapunov(a, Eigen::MatrixXd::Identity(2, 2)),
                  std::invalid_argument);
}

TEST_CASE("Spectral radius and the Schur test") {
  const auto a = rowmajor(2, 2, {0.0, 1.0, -0.81, 0.0});  // eigenvalues ±0.9i
  CHECK(spectral_radius(a) == Approx(0.9).epsilon(1e-12));
  CHECK(is_schur(a));
  CHECK_FALSE(is_schur(a, 0.2));
  CHECK_FALSE(is_schur(rowmajor(2, 2, {1.8, -0.77, 1, 0})));  // eigenvalues 1.1, 0.7
}

TEST_CASE("Policy iteration reaches SciPy's DARE solution (Pappas et al. Example 2, singular A)") {
  const auto a = rowmajor(4, 4, {0.5, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0});
  const auto b = rowmajor(4, 1, {0, 0, 0, 1});
  const auto q = rowmajor(4, 4, {1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0});
  const auto r = rowmajor(1, 1, {0.25});
  const auto p_scipy =
      rowmajor(4, 4,
               {1.3289138320937923, 0.6578276641875862, 0.3156553283751725, 0.13131065675034492,
                0.6578276641875862, 1.3156553283751724, 0.6313106567503451, 0.26262131350068996,
                0.3156553283751725, 0.6313106567503451, 1.26262131350069, 0.5252426270013799,
                0.13131065675034492, 0.26262131350068996, 0.5252426270013799, 1.0504852540027592});
  const auto k_scipy = rowmajor(
      1, 4, {0.05048525400275947, 0.10097050800551895, 0.20194101601103798, 0.40388203202207595});
  const auto result = policy_iteration(a, b, q, r, Eigen::MatrixXd::Zero(1, 4));  // A is Schur
  CHECK(result.converged);
  CHECK(rel(result.p, p_scipy) < 1e-10);
  CHECK(rel(result.k, k_scipy) < 1e-10);
  CHECK(dare_residual(a, b, q, r, result.p) < 1e-10);
}

TEST_CASE("Policy iteration on an unstable plant converges quadratically to SciPy's gain") {
  // The output-feedback benchmark A = [1.8 −0.77; 1 0] (eigenvalues 1.1, 0.7), Q = CᵀC.
  const auto a = rowmajor(2, 2, {1.8, -0.77, 1, 0});
  const auto b = rowmajor(2, 1, {1, 0});
  const auto c = rowmajor(1, 2, {1, -0.5});
  const auto r = rowmajor(1, 1, {1});
  const auto k0 = rowmajor(1, 2, {1.0, -0.5});
  const auto k_scipy = rowmajor(1, 2, {0.8342356478149541, -0.5172647177724065});
  const auto p_scipy = rowmajor(
      2, 2, {2.0466660341732528, -1.1423614488175147, -1.1423614488175147, 0.6482938326847532});
  const auto result = policy_iteration_output(a, b, c, Eigen::MatrixXd::Identity(1, 1), r, k0);
  REQUIRE(result.converged);
  CHECK(rel(result.k, k_scipy) < 1e-12);
  CHECK(rel(result.p, p_scipy) < 1e-12);
  // Quadratic convergence: each error at most ~ the square of the previous (Hewer 1971).
  std::vector<double> err;
  for (const auto& k : result.k_history) {
    err.push_back((k - k_scipy).norm());
  }
  REQUIRE(err.size() >= 4);
  for (std::size_t j = 1; j + 1 < err.size() && err[j] > 1e-9; ++j) {
    CHECK(err[j + 1] < 10.0 * err[j] * err[j] + 1e-12);
  }
  CHECK(result.delta_p.size() == static_cast<std::size_t>(result.iterations - 1));
}

TEST_CASE("Policy iteration of the double integrator matches SciPy") {
  const auto a = rowmajor(2, 2, {1, 1, 0, 1});
  const auto b = rowmajor(2, 1, {0, 1});
  const auto q = rowmajor(2, 2, {1, 0, 0, 0});
  const auto r = rowmajor(1, 1, {0.3});
  const auto k_scipy = rowmajor(1, 2, {0.6645414534166051, 1.5320568504238892});
  const auto result = policy_iteration(a, b, q, r, rowmajor(1, 2, {0.5, 1.0}));
  CHECK(rel(result.k, k_scipy) < 1e-12);
}

TEST_CASE("Policy iteration rejects a non-stabilising K0 and bad weights") {
  const auto a = rowmajor(2, 2, {1.8, -0.77, 1, 0});
  const auto b = rowmajor(2, 1, {1, 0});
  const Eigen::MatrixXd q = Eigen::MatrixXd::Identity(2, 2);
  const Eigen::MatrixXd r = Eigen::MatrixXd::Identity(1, 1);
  CHECK_THROWS_AS(policy_iteration(a, b, q, r, Eigen::MatrixXd::Zero(1, 2)), std::invalid_argument);
  CHECK_THROWS_AS(policy_iteration(a, b, q, -r, rowmajor(1, 2, {1.0, -0.5})),
                  std::invalid_argument);
  CHECK_THROWS_AS(policy_iteration(a, b, q, r, Eigen::MatrixXd::Zero(1, 3)), std::invalid_argument);
}

TEST_CASE("The best gain on the whole state is the LQR gain of the Riccati equation") {
  // A 2-state plant with a scalar input: with m = n, J(K) = trace P_K is least at the DARE gain
  // (Algorithm 1, policy_iteration, checked against SciPy above).
  const Eigen::MatrixXd a = rowmajor(2, 2, {1.1, 0.2, 0.0, 0.9});
  const Eigen::MatrixXd b = rowmajor(2, 1, {0.0, 1.0});
  const Eigen::MatrixXd q = Eigen::MatrixXd::Identity(2, 2);
  Eigen::RowVectorXd start(2);
  start << 1.0, 0.5;
  const PolicyIterationResult pi =
      policy_iteration(a, b, q, Eigen::MatrixXd::Identity(1, 1), start, {1e-13, 200});
  REQUIRE(pi.converged);
  const Eigen::MatrixXd lqr = pi.k;
  const PartialStateGain best = best_partial_state_gain(a, b, q, 1.0, start);
  CHECK(best.converged);
  CHECK(rel(best.k, lqr) < 1e-6);
  CHECK(partial_state_cost(a, b, q, 1.0, start) > best.cost);
  // Not stabilising: +inf.
  Eigen::RowVectorXd zero = Eigen::RowVectorXd::Zero(2);
  CHECK(std::isinf(partial_state_cost(a, b, q, 1.0, zero)));
}

TEST_CASE("The best gain on part of the state is a minimum of the cost over unit initial states") {
  // 3 states, the third not fed back: check J against its definition by simulation (a second
  // method: the summed stage cost of the closed loop from each unit initial state) and that no
  // small change of any entry lowers it.
  const Eigen::MatrixXd a = rowmajor(3, 3, {1.0, 0.1, 0.0, 0.0, 1.0, 0.08, 0.0, 0.0, 0.6});
  const Eigen::MatrixXd b = rowmajor(3, 1, {0.0, 0.0, 0.4});
  const Eigen::MatrixXd q = Eigen::MatrixXd::Identity(2, 2);
  Eigen::RowVectorXd start(2);
  start << 0.5, 1.0;
  const PartialStateGain best = best_partial_state_gain(a, b, q, 1.0, start);
  REQUIRE(std::isfinite(best.cost));
  double simulated = 0.0;
  for (int i = 0; i < 2; ++i) {
    Eigen::Vector3d z = Eigen::Vector3d::Zero();
    z(i) = 1.0;
    for (int k = 0; k < 20000; ++k) {
      const double u = -best.k.dot(z.head<2>());
      simulated += z.head<2>().squaredNorm() + u * u;
      z = a * z + b * u;
    }
  }
  CHECK(std::abs(simulated - best.cost) < 1e-9 * best.cost);
  for (int i = 0; i < 2; ++i) {
    for (const double d : {-1e-3, 1e-3}) {
      Eigen::RowVectorXd k = best.k;
      k(i) += d;
      CHECK(partial_state_cost(a, b, q, 1.0, k) > best.cost);
    }
  }
}
