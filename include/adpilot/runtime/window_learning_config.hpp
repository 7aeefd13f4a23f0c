// The daemon configuration's settings for learning from a raw window (ident/window_learning.hpp):
// one mapping, used by `adpilot learn --raw` and meant for the daemon's learning thread, so both
// run exactly the same computation.
#pragma once

#include <stdexcept>
#include <string>

#include "adpilot/ident/raw_window.hpp"
#include "adpilot/ident/window_learning.hpp"
#include "adpilot/runtime/daemon_config.hpp"

namespace adpilot::runtime {

// The configured car (vehicle; t_s = control.sample_time_s), what the identification fits
// (control.identify, servo_time_constant_s), the cost (control.q_diag, r_diag),
// K0 (control.k0), the learner's options (control.epsilon, max_iterations, rank_tolerance) and
// the sensor σ: the window's own "# sigma_fix_m:" / "# sigma_gyro_radps:" metadata (what the
// recording daemon was configured with) when present and valid, else estimator.position_std_m
// and estimator.yaw_rate_std_radps. Throws std::invalid_argument when such metadata is not a
// number in (0, 10]. The speed is not taken from here: the identification uses
// the window's mean v.
inline ident::WindowLearningConfig window_learning_config(
    const DaemonConfig& config, const ident::RawWindow* window = nullptr) {
  ident::WindowLearningConfig c;
  c.nominal = config.vehicle;
  c.nominal.sample_time_s = config.control.sample_time_s;
  c.q = config.control.q_diag.asDiagonal();
  c.r = config.control.r;
  c.k0 = config.control.k0;
  c.learner = config.control.learner;
  c.ident.fit = config.identification.fit;
  c.ident.servo_time_constant_s = config.identification.servo_time_constant_s;
  c.ident.sigma_fix_m = config.estimator.position_std_m;
  c.ident.sigma_gyro_radps = config.estimator.yaw_rate_std_radps;
  if (window != nullptr) {
    const auto metadata_sigma = [window](const char* key, double* out) {
      if (const std::string* text = window->find(key)) {
        std::size_t used = 0;
        double v = 0.0;
        try {
          v = std::stod(*text, &used);
        } catch (const std::exception&) {
          used = 0;
        }
        if (used != text->size() || !(v > 0.0 && v <= 10.0)) {
          throw std::invalid_argument(std::string("window metadata ") + key + ": '" + *text +
                                      "' is not a number in (0, 10]");
        }
        *out = v;
      }
    };
    metadata_sigma("sigma_fix_m", &c.ident.sigma_fix_m);
    metadata_sigma("sigma_gyro_radps", &c.ident.sigma_gyro_radps);
  }
  return c;
}

}  // namespace adpilot::runtime
