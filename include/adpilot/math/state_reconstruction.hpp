// State reconstruction from past inputs and outputs, eq. (25) of the report (Lewis & Vamvoudakis
// 2011): x_k = M_u·ū_{k−1,k−N} + M_y·ȳ_{k−1,k−N} = Θ·z_k with z_k = [u_{k−1}; …; u_{k−N};
// y_{k−1}; …; y_{k−N}] (newest first, each y's components consecutive). The model-based Θ lets
// tests compute the P̃ = ΘᵀPΘ and K̃ = KΘ that the output-feedback learner (Algorithm 4) must
// recover. Offline tool: allocates, throws std::invalid_argument on bad input.
//
// The report's printed O_N stops at CA (garbled extraction); the derivation
//   ȳ_{k−1,k−N} = V_N·x_{k−N} + T_N·ū_{k−1,k−N},   x_k = A^N·x_{k−N} + U_N·ū_{k−1,k−N}
// needs V_N = [CA^{N−1}; …; CA; C] (N block rows, reversed to match ȳ) and
// U_N = [B, AB, …, A^{N−1}B]; then M_y = A^N·V_N⁺ and M_u = U_N − M_y·T_N. Checked numerically:
// Θ·z_k reproduces x_k of simulated data to ~1e-15 (tests/math/test_state_reconstruction.cpp).
#pragma once

#include <Eigen/Core>

namespace adpilot::math {

struct StateReconstruction {
  Eigen::MatrixXd u_n;         // U_N = [B, AB, …, A^{N−1}B]            (n × mN)
  Eigen::MatrixXd v_n;         // V_N = [CA^{N−1}; …; CA; C]             (rN × n)
  Eigen::MatrixXd t_n;         // T_N, strictly upper block-triangular   (rN × mN)
  Eigen::MatrixXd m_u;         // M_u = U_N − M_y·T_N                     (n × mN)
  Eigen::MatrixXd m_y;         // M_y = A^N·V_N⁺                          (n × rN)
  Eigen::MatrixXd theta;       // Θ = [M_u, M_y]                          (n × N(m + r))
  double v_n_condition = 0.0;  // cond(V_N): large values warn that Θ is ill-conditioned
};

// Smallest N with rank [C; CA; …; CA^{N−1}] = n, or −1 when (A, C) is not observable.
int observability_index(const Eigen::MatrixXd& a, const Eigen::MatrixXd& c);

// Θ for lag N ≥ the observability index. Throws std::invalid_argument when the shapes disagree,
// N < 1, or V_N does not have full column rank (N below the observability index).
StateReconstruction state_reconstruction(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b,
                                         const Eigen::MatrixXd& c, int n_lag);

}  // namespace adpilot::math
