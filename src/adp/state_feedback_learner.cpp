// Status names of the learners, and the small instantiations the CLI uses; the lane-change
// size (4, 1) is compiled in its own file so the two build in parallel.
#include "adpilot/adp/state_feedback_learner_impl.hpp"

namespace adpilot::adp {

const char* to_string(LearnStatus status) {
  switch (status) {
    case LearnStatus::kOk:
      return "ok";
    case LearnStatus::kInsufficientExcitation:
      return "insufficient_excitation";
    case LearnStatus::kNotStabilising:
      return "not_stabilising";
    case LearnStatus::kNumericalFailure:
      return "numerical_failure";
  }
  return "unknown";
}

template class StateFeedbackLearner<2, 1>;
template class StateFeedbackLearner<3, 1>;
template class StateFeedbackLearner<2, 2>;

}  // namespace adpilot::adp
