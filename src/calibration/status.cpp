#include "calibration/handeye.hpp"

namespace pickcell::calibration {

std::string_view statusName(Status status) {
  switch (status) {
    case Status::kSuccess:
      return "success";
    case Status::kTooFewSamples:
      return "too_few_samples";
    case Status::kDegenerateMotion:
      return "degenerate_motion";
    case Status::kInitialisationFailed:
      return "initialisation_failed";
    case Status::kNoConvergence:
      return "no_convergence";
    case Status::kCancelled:
      return "cancelled";
  }
  return "unknown";
}

}  // namespace pickcell::calibration
