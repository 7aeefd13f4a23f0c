// The lane-change learner with the steering servo's road-wheel angle as a fifth state
// (ident/window_learning.hpp): n = 5 states, m = 1 input.
#include "adpilot/adp/state_feedback_learner_impl.hpp"

namespace adpilot::adp {
template class StateFeedbackLearner<5, 1>;
}  // namespace adpilot::adp
