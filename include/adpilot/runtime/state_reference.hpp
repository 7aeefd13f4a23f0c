// An external measurement of the car's lateral error state x = (x1, x2, x3, x4) of eqs. (1)–(2),
// for control.learning_state: supplied (the simulator's sim.learning_state: truth): the report's
// simulation study learns from the exact state, and adpilot's simulator reproduces it to check
// the learning path against K*. The simulator's true state is one; a motion-capture system on a
// lab's car could be another. The daemon takes it as an optional run option
// (DaemonOptions::state_reference), never from its bridge: the loop does not know whether one
// exists, and the car runs without it.
#pragma once

#include <Eigen/Core>

namespace adpilot::runtime {

class StateReference {
 public:
  virtual ~StateReference() = default;
  // The state about the lane centre line at map Y = centre_y_m (the estimator's kModelYLeft
  // convention). False when there is none now. RT-safe.
  virtual bool lateral_state(double centre_y_m, Eigen::Vector4d* x) const = 0;
};

}  // namespace adpilot::runtime
