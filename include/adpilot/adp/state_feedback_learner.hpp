// Data-driven policy iteration with full-state feedback: the report's Algorithm 2 (eqs. 12–17).
//
// Storage does not grow with the number of samples. Every row of Ψ_j in eq. (16) is a linear
// function of one fixed feature vector per sample,
//     φ_k = [vecv(x_{k+1}) − vecv(x_k),  vecv(x_k),  x_k ⊗ u_k,  vecv(u_k)]   (length D),
// because (x ⊗ K_jx), vecv(K_jx) and x_kᵀQ_jx_k are quadratic forms in x_k, i.e. linear in
// vecv(x_k). So [Ψ_j, b_j] = Φ·[T(K_j), t(K_j)] with Φ the stacked φ_kᵀ. We keep only the
// upper-triangular factor R of Φ = Q·R (D×D, updated by one Givens sweep per sample), and each
// policy-iteration step solves the fixed-size problem min ‖R·T·θ − R·t‖, which has the same
// solution as min ‖Ψ_jθ − b_j‖ (Q has orthonormal columns). The factor never squares the
// condition number the way the normal equations ΨᵀΨ would (docs/notes-adp.md §3.1), and the
// columns of R·T are equilibrated before the column-pivoted QR solve.
//
// Unknowns θ_j = [vecs(P_j), vec(BᵀP_jA), vecs(BᵀP_jB)] (eq. (16)); then
// K_{j+1} = (R + BᵀP_jB)⁻¹BᵀP_jA (Algorithm 2, step 3).
//
// add_sample(), rank() and learn() are real-time safe: no heap allocation, no exceptions, no
// system calls. Only the constructor validates and may throw.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/QR>
#include <Eigen/SVD>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

#include "adpilot/math/kronecker.hpp"

namespace adpilot::adp {

enum class LearnStatus {
  kOk,                      // a gain was computed (see `converged`)
  kInsufficientExcitation,  // rank condition (17) fails: more or richer data needed
  kNotStabilising,          // some P_j is not positive definite or R + BᵀP_jB is not: K_j does
                            // not stabilise the plant (or the data are too noisy)
  kNumericalFailure,        // non-finite numbers in a solution
};

const char* to_string(LearnStatus status);

struct LearnerOptions {
  double epsilon = 1e-9;    // stop when ‖P_j − P_{j−1}‖_F < epsilon (Algorithm 2, step 4)
  int max_iterations = 30;  // at most this many policy evaluations
  double rank_tolerance = 1e-10;  // singular values below tolerance·σ_max count as zero
};

// Rank condition (17) on the column-equilibrated data [I_xx, I_xu, I_uu].
struct RankReport {
  int rank = 0;
  int required = 0;
  double condition = std::numeric_limits<double>::infinity();  // σ_max/σ_min, equilibrated
  bool satisfied() const { return rank >= required; }
};

template <int N, int M>
class StateFeedbackLearner {
 public:
  static constexpr int kDn = math::tri(N);
  static constexpr int kDm = math::tri(M);
  static constexpr int kNM = N * M;
  static constexpr int kFeatures = 2 * kDn + kNM + kDm;  // D, length of φ_k
  static constexpr int kUnknowns = kDn + kNM + kDm;      // length of θ_j, also rank (17)
  static constexpr int kMaxIterations = 64;

  using State = Eigen::Matrix<double, N, 1>;
  using Input = Eigen::Matrix<double, M, 1>;
  using Gain = Eigen::Matrix<double, M, N>;
  using StateMatrix = Eigen::Matrix<double, N, N>;
  using InputMatrix = Eigen::Matrix<double, M, M>;

  struct Result {
    LearnStatus status = LearnStatus::kInsufficientExcitation;
    const char* message = "";             // static text saying why, when status != kOk
    Gain k = Gain::Zero();                // K_{j+1}: only meaningful when status == kOk
    StateMatrix p = StateMatrix::Zero();  // P_j of the last policy evaluation
    int iterations = 0;                   // policy evaluations done
    int indefinite_evaluations = 0;       // P_j that were not positive definite (noise)
    bool converged = false;               // ‖P_j − P_{j−1}‖ < epsilon reached
    RankReport rank;
    std::array<double, kMaxIterations> delta_p{};  // ‖P_j − P_{j−1}‖_F, j = 1..iterations−1
    std::array<Gain, kMaxIterations + 1> k_history{};  // K_0 … K_iterations
    bool ok() const { return status == LearnStatus::kOk; }
  };

  // Q (N×N symmetric ≥ 0) and R (M×M symmetric > 0) of the cost (7). Throws
  // std::invalid_argument on invalid weights or options.
  StateFeedbackLearner(const StateMatrix& q, const InputMatrix& r, const LearnerOptions& options);

  // Adds one transition (x_k, u_k) → x_{k+1}. Returns false and counts it as rejected when any
  // entry is not finite. Real-time safe; O(D²) work.
  bool add_sample(const State& x, const Input& u, const State& x_next) noexcept;

  // Forgets all data.
  void reset() noexcept {
    r_factor_.setZero();
    samples_ = 0;
    rejected_ = 0;
  }

  int sample_count() const noexcept { return samples_; }
  int rejected_count() const noexcept { return rejected_; }

  // Rank condition (17): rank of the equilibrated [I_xx, I_xu, I_uu] against the required
  // n(n+1)/2 + nm + m(m+1)/2. Real-time safe.
  RankReport rank() const noexcept;

  // Algorithm 2, steps 3–4, from the initial stabilising gain k0 (the gain the data were
  // collected with need not be k0: the method is off-policy). Real-time safe.
  Result learn(const Gain& k0) const noexcept;

  const LearnerOptions& options() const noexcept { return options_; }

 private:
  using Feature = Eigen::Matrix<double, kFeatures, 1>;
  using Factor = Eigen::Matrix<double, kFeatures, kFeatures>;
  using Transform = Eigen::Matrix<double, kFeatures, kUnknowns>;
  using Regression = Eigen::Matrix<double, kFeatures, kUnknowns>;
  using Unknowns = Eigen::Matrix<double, kUnknowns, 1>;

  static Result fail(Result& result, LearnStatus status, const char* message) noexcept {
    result.status = status;
    result.message = message;
    return result;
  }

  // Appends row φ to Φ by rotating it into the triangular factor (Golub & Van Loan §5.1.8).
  void givens_update(Feature phi) noexcept;

  // vecs(½(S + Sᵀ)) for any square S: the coefficients c with xᵀSx = vecv(x)ᵀc.

  // T(K_j), t(K_j) with Ψ_j = Φ·T and −I_xx·vec(Q_j) = Φ·t (eq. (16)).
  void build_transform(const Gain& k, Transform* t, Feature* rhs) const noexcept;

  StateMatrix q_;
  InputMatrix r_;
  LearnerOptions options_;
  Factor r_factor_;
  int samples_ = 0;
  int rejected_ = 0;
};

}  // namespace adpilot::adp

namespace adpilot::adp {
// Compiled once in src/adp/state_feedback_learner*.cpp.
extern template class StateFeedbackLearner<2, 1>;
extern template class StateFeedbackLearner<3, 1>;
extern template class StateFeedbackLearner<4, 1>;
extern template class StateFeedbackLearner<5, 1>;
extern template class StateFeedbackLearner<2, 2>;
}  // namespace adpilot::adp
