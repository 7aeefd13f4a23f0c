// Model-based linear-quadratic tools: discrete Lyapunov solve, Hewer's policy iteration
// (the report's Algorithm 1, and Algorithm 3 with the cost CᵀQC), the DARE residual and the
// spectral radius / Schur test. Used offline and as the model-based truth in tests; these
// functions allocate and may throw std::invalid_argument on bad input — not for the control loop.
#pragma once

#include <Eigen/Core>
#include <vector>

namespace adpilot::math {

// Largest |eigenvalue| of a square matrix.
double spectral_radius(const Eigen::MatrixXd& a);

// True when every eigenvalue lies strictly inside the unit circle (ρ(a) < 1 − margin).
bool is_schur(const Eigen::MatrixXd& a, double margin = 0.0);

// Solves AᵀXA − X + Q = 0 (the orientation of eq. (10)) by the Kronecker method
// (I − Aᵀ⊗Aᵀ)·vec(X) = vec(Q); returns the symmetrised X. Throws std::invalid_argument if the
// solution is not unique (some λᵢλⱼ = 1) or the shapes disagree. Meant for n ≤ ~12.
Eigen::MatrixXd solve_discrete_lyapunov(const Eigen::MatrixXd& a, const Eigen::MatrixXd& q);

// Residual of the DARE, eq. (8): ‖AᵀPA − P + Q − AᵀPB(R + BᵀPB)⁻¹BᵀPA‖_F.
double dare_residual(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b, const Eigen::MatrixXd& q,
                     const Eigen::MatrixXd& r, const Eigen::MatrixXd& p);

// The gain of eq. (9)/(11): K = (R + BᵀPB)⁻¹BᵀPA.
Eigen::MatrixXd lqr_gain(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b,
                         const Eigen::MatrixXd& r, const Eigen::MatrixXd& p);

struct PolicyIterationOptions {
  double epsilon = 1e-10;  // stop when ‖P_j − P_{j−1}‖_F < epsilon (Algorithm 1, step 6)
  int max_iterations = 50;
};

struct PolicyIterationResult {
  Eigen::MatrixXd p;                       // P_j of the last policy evaluation
  Eigen::MatrixXd k;                       // K_{j+1} = (R + BᵀP_jB)⁻¹BᵀP_jA
  int iterations = 0;                      // number of policy evaluations done
  bool converged = false;                  // ‖P_j − P_{j−1}‖ < epsilon reached
  std::vector<double> delta_p;             // ‖P_j − P_{j−1}‖_F for j = 1, 2, …
  std::vector<Eigen::MatrixXd> k_history;  // K_0, K_1, …, K_{iterations}
};

// Algorithm 1 (Hewer): from a stabilising K0 (A − BK0 Schur), alternate policy evaluation
// (eq. (10)) and improvement (eq. (11)). Throws std::invalid_argument if K0 is not stabilising,
// the shapes disagree, Q is not symmetric or R is not positive definite.
PolicyIterationResult policy_iteration(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b,
                                       const Eigen::MatrixXd& q, const Eigen::MatrixXd& r,
                                       const Eigen::MatrixXd& k0,
                                       const PolicyIterationOptions& options = {});

// Algorithm 3: the same iteration with the output cost yᵀQ_y·y, i.e. state weight CᵀQ_yC (eq.
// (23)).
PolicyIterationResult policy_iteration_output(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b,
                                              const Eigen::MatrixXd& c, const Eigen::MatrixXd& q_y,
                                              const Eigen::MatrixXd& r, const Eigen::MatrixXd& k0,
                                              const PolicyIterationOptions& options = {});

}  // namespace adpilot::math
