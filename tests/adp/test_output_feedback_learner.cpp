// Algorithm 4 (output-feedback data-driven PI) against the model-based truth: Algorithm 3
// (math::policy_iteration_output, the DARE with CᵀQC) mapped to z by the Θ of eq. (25)
// (math::state_reconstruction): K̃* = K*Θ, P̃* = ΘᵀP*Θ; and the SciPy values of
// docs/notes-adp.md §2.2 for the one-output benchmark plant.
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "adpilot/adp/exploration.hpp"
#include "adpilot/adp/output_feedback_learner.hpp"
#include "adpilot/alloc/counter.hpp"
#include "adpilot/math/lqr.hpp"
#include "adpilot/math/state_reconstruction.hpp"
#include "adpilot/model/lateral.hpp"
#include "support/default_car.hpp"

using namespace adpilot;
using CarLearner = adp::OutputFeedbackLearner<1, 2, 2>;

namespace {

// The report's full-state K0 (Table 2) on x = [x1..x4].
Eigen::RowVector4d report_state_k0() {
  return Eigen::RowVector4d(0.0047, -0.0447, 2.0002, 0.0002);
}

// y = (lateral displacement x1, orientation error x3).
Eigen::MatrixXd car_c() {
  Eigen::MatrixXd c = Eigen::MatrixXd::Zero(2, 4);
  c(0, 0) = 1.0;
  c(1, 2) = 1.0;
  return c;
}

struct Plant {
  Eigen::MatrixXd a, b, c;
};

Plant car() {
  const auto m = model::zoh_lateral_model(test::default_car());
  return {m.a, m.b, car_c()};
}

// Closed loop of the plant with the dynamic controller u_k = −K̃z_k, on ξ = [x; z]: its spectral
// radius says whether K̃ stabilises the plant, without assuming K̃ = KΘ for some K.
template <typename Learner>
Eigen::MatrixXd closed_loop(const Plant& p, const typename Learner::Gain& k) {
  const int n = static_cast<int>(p.a.rows());
  const int nz = Learner::kZ;
  Eigen::MatrixXd f = Eigen::MatrixXd::Zero(n + nz, n + nz);
  for (int col = 0; col < n + nz; ++col) {
    Eigen::VectorXd xi = Eigen::VectorXd::Unit(n + nz, col);
    const Eigen::VectorXd x = xi.head(n);
    const typename Learner::Z z = xi.tail(nz);
    const typename Learner::Input u = -k * z;
    const typename Learner::Output y = p.c * x;
    f.col(col).head(n) = p.a * x + p.b * u;
    f.col(col).tail(nz) = Learner::shift(z, u, y);
  }
  return f;
}

struct Record {
  std::vector<typename CarLearner::Input> u;
  std::vector<typename CarLearner::Output> y;
};

// Runs u_k = −K̃0·z_k + η_k for `steps` steps from x0. The controller's z_0 assumes u = 0 and
// y = Cx0 before k = 0, which is the true history for the car (x = [x1, 0, 0, 0] is an
// equilibrium); for other plants it only changes the first N inputs. The learner sees rows
// k ≥ 0 only, so its z is always the true one.
template <typename Learner>
void simulate(const Plant& p, const typename Learner::Gain& k0, int steps, double amplitude,
              const Eigen::VectorXd& x0, std::vector<typename Learner::Input>* us,
              std::vector<typename Learner::Output>* ys) {
  adp::ExplorationConfig ec;
  ec.amplitude = amplitude;
  ec.seed = 3;
  const adp::SumOfSinusoids eta(ec, 0.083);
  Eigen::VectorXd x = x0;
  typename Learner::Z z = Learner::Z::Zero();
  const typename Learner::Output y0 = p.c * x0;
  for (int i = 0; i < 2; ++i) {
    z = Learner::shift(z, Learner::Input::Zero(), y0);
  }
  for (int k = 0; k < steps; ++k) {
    const typename Learner::Output y = p.c * x;
    typename Learner::Input u = -k0 * z;
    if (amplitude > 0.0) {
      u(0) += eta.value(0, k);
    }
    us->push_back(u);
    ys->push_back(y);
    z = Learner::shift(z, u, y);
    x = p.a * x + p.b * u;
  }
}

Record car_record(int steps, double amplitude, const CarLearner::Gain& k0) {
  Record r;
  simulate<CarLearner>(car(), k0, steps, amplitude, Eigen::Vector4d(0.3, 0.0, 0.0, 0.0), &r.u,
                       &r.y);
  return r;
}

CarLearner make_car_learner() {
  return CarLearner(Eigen::Matrix2d::Identity(), CarLearner::InputMatrix::Identity());
}

void feed(CarLearner& learner, const Record& r) {
  for (std::size_t k = 0; k < r.u.size(); ++k) {
    learner.add_sample(r.u[k], r.y[k]);
  }
}

struct Truth {
  Eigen::MatrixXd theta;
  math::PolicyIterationResult pi;  // Algorithm 3 on x
  Eigen::MatrixXd k_tilde, p_tilde;
};

Truth car_truth() {
  const Plant p = car();
  Truth t;
  t.theta = math::state_reconstruction(p.a, p.b, p.c, 2).theta;
  t.pi = math::policy_iteration_output(p.a, p.b, p.c, Eigen::Matrix2d::Identity(),
                                       Eigen::MatrixXd::Identity(1, 1), report_state_k0(),
                                       {1e-12, 100});
  t.k_tilde = t.pi.k * t.theta;
  t.p_tilde = t.theta.transpose() * t.pi.p * t.theta;
  return t;
}

// K̃0 = K0·Θ: the report's full-state K0 seen through eq. (25). On noise-free data u = −K̃0z_k
// is exactly u = −K0x_k, so it stabilises the car whenever K0 does (ρ = 0.99994).
CarLearner::Gain car_k0() {
  return report_state_k0() * car_truth().theta;
}

double rel(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return (a - b).norm() / b.norm();
}

}  // namespace

TEST_CASE("z_k is ordered as eq. (25): inputs then outputs, newest first") {
  CarLearner::Z z;
  z << 1, 2, 10, 11, 20, 21;  // u_{k−1}, u_{k−2}, y_{k−1} = (10, 11), y_{k−2} = (20, 21)
  const CarLearner::Z next =
      CarLearner::shift(z, CarLearner::Input::Constant(0.5), CarLearner::Output(7, 8));
  CarLearner::Z expected;
  expected << 0.5, 1, 7, 8, 10, 11;
  CHECK(next == expected);
}

TEST_CASE("Noise-free output-feedback learning on the car recovers K*Theta and Theta'P*Theta") {
  const Truth truth = car_truth();
  REQUIRE(truth.pi.converged);
  CarLearner learner = make_car_learner();
  feed(learner, car_record(100, 0.2, car_k0()));
  CHECK(learner.sample_count() == 98);  // the first N = 2 rows only fill z
  const auto result = learner.learn(car_k0());
  INFO(result.message << ", condition " << result.rank.condition);
  REQUIRE(result.ok());
  CHECK(result.converged);
  CHECK(result.rank.required == 28);  // (30): p1(p1+1)/2 + p1·m + m(m+1)/2, p1 = 6
  CHECK(result.rank.rank == 28);
  CHECK(rel(result.k, truth.k_tilde) < 1e-6);
  CHECK(rel(result.p, truth.p_tilde) < 1e-6);
  // The learned gain, applied as u = −K̃z, is the optimal state feedback.
  CHECK(math::is_schur(closed_loop<CarLearner>(car(), result.k)));
}

TEST_CASE("Noise-free Algorithm 4 follows the model-based Algorithm 3 iterate by iterate") {
  const Truth truth = car_truth();
  CarLearner learner = make_car_learner();
  feed(learner, car_record(100, 0.2, car_k0()));
  const auto result = learner.learn(car_k0());
  REQUIRE(result.ok());
  const int common =
      std::min<int>(result.iterations, static_cast<int>(truth.pi.k_history.size()) - 1);
  REQUIRE(common >= 5);
  for (int j = 1; j <= common; ++j) {
    INFO("iteration " << j);
    const Eigen::MatrixXd expected = truth.pi.k_history[j] * truth.theta;  // K̃_j = K_jΘ
    CHECK(rel(result.k_history[j], expected) < 1e-6);
  }
}

TEST_CASE("The report's K0-bar does not stabilise the default car, K0*Theta does") {
  // Table 3 / §2.3.4.3: K̄0 = [−0.057, 0.187, −0.182, 3.016, 0.276, −10.646] on the report's car.
  // Applied to our default car as u = −K̄0·z (z in eq. (25) order) the closed loop of plant and
  // controller is unstable (ρ = 1.2748), so the tests and the simulator start from K̃0 = K0·Θ
  // instead (ρ = 0.99994, the report's full-state K0 of Table 2 seen through eq. (25)).
  CarLearner::Gain report;
  report << -0.057, 0.187, -0.182, 3.016, 0.276, -10.646;
  const double rho_report = math::spectral_radius(closed_loop<CarLearner>(car(), report));
  const double rho_mapped = math::spectral_radius(closed_loop<CarLearner>(car(), car_k0()));
  INFO("rho(report K0-bar) = " << rho_report << ", rho(K0 Theta) = " << rho_mapped);
  CHECK(rho_report > 1.0);
  CHECK(rho_mapped < 1.0);
  // The closed loop with K0Θ has the eigenvalues of A − BK0 (and zeros for the extra history).
  const Plant p = car();
  CHECK(rho_mapped == Approx(math::spectral_radius(p.a - p.b * report_state_k0())).epsilon(1e-9));
}

TEST_CASE("Learning is off-policy: data from K0*Theta, iteration from another stabilising gain") {
  // K̃ from a second stabilising gain: the optimum K*Θ computed for Q on y = diag(1, 0.1), then
  // re-learned with the default weights from data collected with K̃0 = K0Θ.
  const Plant p = car();
  const Truth truth = car_truth();
  const auto other = math::policy_iteration_output(
      p.a, p.b, p.c, Eigen::Vector2d(1.0, 0.1).asDiagonal().toDenseMatrix(),
      Eigen::MatrixXd::Identity(1, 1), report_state_k0(), {1e-12, 100});
  const CarLearner::Gain start = other.k * truth.theta;
  REQUIRE(math::is_schur(closed_loop<CarLearner>(p, start)));
  CarLearner learner = make_car_learner();
  feed(learner, car_record(100, 0.2, car_k0()));
  const auto result = learner.learn(start);
  REQUIRE(result.ok());
  CHECK(rel(result.k, truth.k_tilde) < 1e-6);
}

TEST_CASE("Data without exploration fail the rank condition (30) with a clear error") {
  CarLearner learner = make_car_learner();
  feed(learner, car_record(100, 0.0, car_k0()));
  const auto rank = learner.rank();
  CHECK(rank.required == 28);
  CHECK(rank.rank < 28);
  const auto result = learner.learn(car_k0());
  CHECK(result.status == adp::LearnStatus::kInsufficientExcitation);
  CHECK(std::string(result.message).find("rank condition (30)") != std::string::npos);

  CarLearner empty = make_car_learner();
  CHECK(empty.learn(car_k0()).status == adp::LearnStatus::kInsufficientExcitation);
}

TEST_CASE("Non-finite rows are rejected, restart the history, and do not disturb learning") {
  const Truth truth = car_truth();
  CarLearner learner = make_car_learner();
  const Record r = car_record(100, 0.2, car_k0());
  for (std::size_t k = 0; k < r.u.size(); ++k) {
    if (k == 50) {
      CHECK_FALSE(learner.add_sample(CarLearner::Input::Constant(std::nan("")), r.y[k]));
      CHECK_FALSE(learner.add_sample(
          r.u[k], CarLearner::Output(std::numeric_limits<double>::infinity(), 0.0)));
    }
    learner.add_sample(r.u[k], r.y[k]);
  }
  CHECK(learner.rejected_count() == 2);
  CHECK(learner.sample_count() == 96);  // N = 2 rows refill z after the restart
  CHECK_FALSE(learner.add_transition(CarLearner::Z::Constant(std::nan("")), r.u[0], r.y[0]));
  CHECK(learner.rejected_count() == 3);
  const auto result = learner.learn(car_k0());
  REQUIRE(result.ok());
  CHECK(rel(result.k, truth.k_tilde) < 1e-6);
}

TEST_CASE("Episodes: start_episode() keeps the data and refills z") {
  const Truth truth = car_truth();
  CarLearner learner = make_car_learner();
  const Record a = car_record(60, 0.2, car_k0());
  feed(learner, a);
  learner.start_episode();
  Record b;
  simulate<CarLearner>(car(), car_k0(), 60, 0.3, Eigen::Vector4d(-0.3, 0.0, 0.05, 0.0), &b.u, &b.y);
  feed(learner, b);
  CHECK(learner.sample_count() == 58 + 58);
  const auto result = learner.learn(car_k0());
  REQUIRE(result.ok());
  CHECK(rel(result.k, truth.k_tilde) < 1e-6);
}

TEST_CASE("From a non-stabilising K0 the output-feedback learner never returns a bad gain") {
  const Plant p = car();
  CarLearner learner = make_car_learner();
  feed(learner, car_record(100, 0.2, car_k0()));
  CarLearner::Gain report;
  report << -0.057, 0.187, -0.182, 3.016, 0.276, -10.646;
  for (const CarLearner::Gain& bad :
       {CarLearner::Gain(report), CarLearner::Gain(-car_k0()), CarLearner::Gain(50.0 * car_k0())}) {
    REQUIRE_FALSE(math::is_schur(closed_loop<CarLearner>(p, bad)));
    const auto result = learner.learn(bad);
    INFO("status " << adp::to_string(result.status) << ": " << result.message);
    if (result.ok()) {
      CHECK(math::is_schur(closed_loop<CarLearner>(p, result.k)));
    } else {
      CHECK(result.status == adp::LearnStatus::kNotStabilising);  // refused, not garbage
    }
  }
}

TEST_CASE("Invalid output-feedback weights and options are refused at construction") {
  const auto r = CarLearner::InputMatrix::Identity();
  CHECK_THROWS_AS(CarLearner(-Eigen::Matrix2d::Identity(), r, {}), std::invalid_argument);
  CHECK_THROWS_AS(CarLearner(Eigen::Matrix2d::Identity(), -r, {}), std::invalid_argument);
  adp::LearnerOptions options;
  options.max_iterations = 65;
  CHECK_THROWS_AS(CarLearner(Eigen::Matrix2d::Identity(), r, options), std::invalid_argument);
}

TEST_CASE("Output-feedback add_sample and learn do not allocate on the heap") {
  const Record r = car_record(100, 0.2, car_k0());
  const CarLearner::Gain k0 = car_k0();
  CarLearner learner = make_car_learner();
  CarLearner::Result result;
  std::size_t allocations = 0;
  std::size_t seen = 0;
  {
    adpilot::alloc::AllocationCounter counter;
    for (std::size_t k = 0; k < r.u.size(); ++k) {
      learner.add_sample(r.u[k], r.y[k]);
    }
    result = learner.learn(k0);
    allocations = counter.count();
    std::vector<int> v;
    v.reserve(3);  // proves the counter sees an allocation in this very scope
    seen = counter.count() - allocations;
  }
  CHECK(allocations == 0);
  CHECK(seen == 1);
  CHECK(result.ok());
}

TEST_CASE("The one-output benchmark plant gives the SciPy K*Theta of docs/notes-adp.md") {
  // docs/notes-adp.md §2.2: A = [1.8 −0.77; 1 0], B = [1; 0], C = [1 −0.5], Q = 1, R = 1, N = 2:
  // K*Θ = [0.83424 −0.62576 1.61012 −0.96367] (SciPy 1.17.1 DARE, then Θ of eq. (25)).
  using Bench = adp::OutputFeedbackLearner<1, 1, 2>;
  Plant p;
  p.a.resize(2, 2);
  p.a << 1.8, -0.77, 1.0, 0.0;
  p.b.resize(2, 1);
  p.b << 1.0, 0.0;
  p.c.resize(1, 2);
  p.c << 1.0, -0.5;
  const Eigen::MatrixXd theta = math::state_reconstruction(p.a, p.b, p.c, 2).theta;
  Eigen::RowVector2d k0(1.0, -0.5);  // ρ(A − BK0) = 0.5196
  const Bench::Gain k0_tilde = k0 * theta;
  std::vector<Bench::Input> us;
  std::vector<Bench::Output> ys;
  simulate<Bench>(p, k0_tilde, 40, 0.2, Eigen::Vector2d(1.0, 1.0), &us, &ys);
  // Noise-free data: the learner's defaults (epsilon 1e-9) apply. The regression's condition
  // number here is ≈ 3.1e3 (15 unknowns; the 13 of docs/notes-adp.md §2.1 is the full-state
  // problem's).
  Bench learner(Bench::OutputMatrix::Identity(), Bench::InputMatrix::Identity(),
                adp::LearnerOptions{});
  for (std::size_t k = 0; k < us.size(); ++k) {
    learner.add_sample(us[k], ys[k]);
  }
  const auto result = learner.learn(k0_tilde);
  REQUIRE(result.ok());
  CHECK(result.rank.rank == 15);
  const Eigen::RowVector4d scipy(0.83424, -0.62576, 1.61012, -0.96367);
  CHECK((result.k - scipy).cwiseAbs().maxCoeff() < 5e-6);
  const auto pi = math::policy_iteration_output(p.a, p.b, p.c, Eigen::MatrixXd::Identity(1, 1),
                                                Eigen::MatrixXd::Identity(1, 1), k0);
  CHECK(rel(result.k, pi.k * theta) < 1e-9);
  CHECK(rel(result.p, theta.transpose() * pi.p * theta) < 1e-9);
}
