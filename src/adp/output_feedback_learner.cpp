// The output-feedback learner for the car: one steering input, outputs lateral offset and
// heading error, observability index N = 2 (r·N = n = 4).
#include "adpilot/adp/output_feedback_learner_impl.hpp"

namespace adpilot::adp {
template class OutputFeedbackLearner<1, 2, 2>;
}  // namespace adpilot::adp
