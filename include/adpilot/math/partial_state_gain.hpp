// The best static gain on part of the state: u = −K·x with x the first m states of a plant
// z_{k+1} = F·z_k + G·u_k of n ≥ m states (e.g. eqs. (1)–(2) behind a steering servo whose road-
// wheel angle the controller does not feed back). The LQR gain of the whole state does not apply,
// and the best such K depends on the initial states it is judged over; here, as in the learning
// study, over the unit initial states z0 = e1 … em (the unmeasured states at rest):
//   J(K) = Σ_i e_iᵀ P_K e_i = trace of P_K's leading m×m block,
//   P_K = (F − G·[K 0])ᵀ P_K (F − G·[K 0]) + diag(Q, 0) + [K 0]ᵀ R [K 0]   (the cost (7) of u =
//   −Kx),
// and J = +inf when u = −Kx does not stabilise the plant. With m = n it is the trace of the LQR
// value, which the LQR gain minimises (P is least in the matrix sense), so best_partial_state_gain
// then returns the LQR gain (to the tolerance of its differences).
//
// Pure computation on dynamic Eigen matrices (allocates): helper threads and offline only.
#pragma once

#include <Eigen/Core>

namespace adpilot::math {

// J(K) above; q is m×m (the cost on the fed-back states), r > 0, k has m entries.
double partial_state_cost(const Eigen::MatrixXd& f, const Eigen::MatrixXd& g,
                          const Eigen::MatrixXd& q, double r, const Eigen::RowVectorXd& k);

struct PartialStateGain {
  Eigen::RowVectorXd k;
  double cost = 0.0;       // J(k)
  int iterations = 0;      // Newton steps taken
  bool converged = false;  // the last step was below the tolerance, or no step lowered J
};

// Minimises J from k_start (which must stabilise: J(k_start) finite) by Newton's method on
// central differences of J (step 1e-4 per entry), each step backtracked until J decreases; stops
// when a step is below 1e-10·‖K‖, when no step lowers J, or after max_iterations.
PartialStateGain best_partial_state_gain(const Eigen::MatrixXd& f, const Eigen::MatrixXd& g,
                                         const Eigen::MatrixXd& q, double r,
                                         const Eigen::RowVectorXd& k_start,
                                         int max_iterations = 50);

}  // namespace adpilot::math
