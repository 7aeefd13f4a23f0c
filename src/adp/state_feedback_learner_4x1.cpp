// The lateral lane-change learner: n = 4 states, m = 1 input.
#include "adpilot/adp/state_feedback_learner_impl.hpp"

namespace adpilot::adp {
template class StateFeedbackLearner<4, 1>;
}  // namespace adpilot::adp
