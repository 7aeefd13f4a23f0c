// Status names of the learners, and the instantiations the CLI and the daemon use.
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
template class StateFeedbackLearner<4, 1>;
template class StateFeedbackLearner<2, 2>;

}  // namespace adpilot::adp
