// One grab and one target located in it, the step that the pick cycle and the commissioning
// commands share: grab -> frame checks -> detection -> PnP -> RMS limit. Returns a status (a
// ResultCode with the reason), never throws for bad frames or images.
#pragma once

#include <chrono>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "cell/register_map.hpp"
#include "geometry/transform.hpp"
#include "vision/camera_model.hpp"
#include "vision/detector.hpp"
#include "vision/overlay.hpp"
#include "vision/target.hpp"

namespace pickcell::cell {

class FrameSource;
struct Frame;

/// What to look for and how strict to be.
struct LocateSpec {
  const vision::TargetSpec* target = nullptr;
  const std::vector<Eigen::Vector3d>* object_points = nullptr;  ///< objectPoints(*target)
  const vision::CameraIntrinsics* camera = nullptr;
  std::string what;         ///< names the target in messages, e.g. "job 2 target"
  std::string camera_what;  ///< names the camera model in messages, e.g. "the calibration"
  std::chrono::milliseconds grab_timeout{2000};
  double max_rms_px = 1.0;  ///< a worse PnP fit is kPoorDetection
  /// Every object point must be seen (a board partly outside the view is kTargetNotFound).
  bool require_all_points = false;
};

struct Located {
  ResultCode code = ResultCode::kInternalError;  ///< kSuccess when every step passed
  std::string detail;                            ///< why, when not kSuccess
  cv::Mat image;                                 ///< the grabbed frame, once grabbed
  vision::Detection detection;
  geometry::Transform camera_T_target = geometry::Transform::Identity();
  double rms_px = 0;  ///< 0 until PnP ran
  double grab_ms = 0;
  double detect_ms = 0;
  double pnp_ms = 0;
  /// The grabbed frame with the detection and the fitted pose (also one over the RMS limit), for
  /// the cycle records and their overlay; null when no usable frame was grabbed.
  std::shared_ptr<const vision::FrameView> view;
  bool ok() const { return code == ResultCode::kSuccess; }
};

/// Grabs one frame and locates spec's target in it. Codes: kCameraFault (grab failed),
/// kInternalError (the driver delivered an unusable image), kCalibrationMissing (frame size is
/// not the camera model's), kTargetNotFound, kPoorDetection (PnP failed or RMS over the limit).
Located grabAndLocate(FrameSource& frames, const LocateSpec& spec);

/// Why a grabbed frame cannot be used, or "" when it can.
std::string frameProblem(const Frame& frame);

}  // namespace pickcell::cell
