// The design quantities of a configuration (control/config.hpp).
#include "adpilot/control/config.hpp"

#include <algorithm>
#include <cstddef>

#include "adpilot/adp/output_feedback_design.hpp"

namespace adpilot::control {

double bin_design_speed(const ControlConfig& control, int bin) {
  const std::vector<double>& e = control.speed_bin_edges_mps;
  const double lo = e[static_cast<std::size_t>(bin)], hi = e[static_cast<std::size_t>(bin) + 1];
  const bool last = static_cast<std::size_t>(bin) + 2 == e.size();
  for (const double v : {control.cruise_speed_mps, control.follow_speed_mps}) {
    if (v >= lo && (v < hi || (last && v <= hi))) {
      return v;
    }
  }
  return std::max(0.5 * (lo + hi), 0.01);  // the model divides by the speed
}

Eigen::MatrixXd output_feedback_theta(const model::LateralParams& vehicle, double speed_mps) {
  model::LateralParams p = vehicle;
  p.speed_mps = speed_mps;
  const model::LateralModel m = model::zoh_lateral_model(p);
  return adp::lateral_output_feedback_theta(m.a, m.b);
}

Eigen::MatrixXd output_feedback_closed_loop(
    const Eigen::MatrixXd& theta,
    const Eigen::Matrix<double, 1, OutputFeedbackConfig::kGainSize>& k) {
  return adp::lateral_output_feedback_closed_loop(theta, k);
}

Eigen::Matrix<double, 1, OutputFeedbackConfig::kGainSize> output_feedback_k0(
    const model::LateralParams& vehicle, const ControlConfig& control, int bin) {
  if (control.output_feedback.has_k0) {
    return control.output_feedback.k0;
  }
  return control.k0 * output_feedback_theta(vehicle, bin_design_speed(control, bin));
}

}  // namespace adpilot::control
