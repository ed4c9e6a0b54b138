#include "cell/locate.hpp"

#include <cstdio>

#include "cell/pick_cycle.hpp"
#include "vision/pnp.hpp"

namespace pickcell::cell {
namespace {

using Clock = std::chrono::steady_clock;

double msSince(Clock::time_point start) {
  return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

std::string num(double value, int decimals) {
  char text[48];
  std::snprintf(text, sizeof text, "%.*f", decimals, value);
  return text;
}

std::string frameStatusText(Frame::Status status) {
  switch (status) {
    case Frame::Status::kOk:
      return "ok";
    case Frame::Status::kTimeout:
      return "timeout";
    case Frame::Status::kDisconnected:
      return "disconnected";
    case Frame::Status::kError:
      return "error";
  }
  return "error";
}

std::string sizeText(int width, int height) {
  return std::to_string(width) + "x" + std::to_string(height);
}

// Grab and frame checks; false with out.code/detail set when the frame is not usable.
bool grabFrame(FrameSource& frames, const LocateSpec& spec, Located& out) {
  const auto grab_start = Clock::now();
  const Frame frame = frames.grab(spec.grab_timeout);
  out.grab_ms = msSince(grab_start);
  if (std::string problem = frameProblem(frame); !problem.empty()) {
    const bool driver_failed = frame.status != Frame::Status::kOk || frame.image.empty();
    out.code = driver_failed ? ResultCode::kCameraFault : ResultCode::kInternalError;
    out.detail = std::move(problem);
    return false;
  }
  out.image = frame.image;
  const vision::CameraIntrinsics& camera = *spec.camera;
  if (frame.image.cols != camera.width || frame.image.rows != camera.height) {
    out.code = ResultCode::kCalibrationMissing;
    out.detail = "frame is " + sizeText(frame.image.cols, frame.image.rows) + " but " +
                 spec.camera_what + " is for " + sizeText(camera.width, camera.height);
    return false;
  }
  return true;
}

bool detect(const LocateSpec& spec, Located& out) {
  const auto detect_start = Clock::now();
  out.detection = vision::detectTarget(out.image, *spec.target);
  out.detect_ms = msSince(detect_start);
  out.code = ResultCode::kTargetNotFound;
  if (!out.detection.found) {
    out.detail = spec.what + " not found: " + out.detection.failure;
    return false;
  }
  const std::size_t seen = out.detection.image_points.size();
  const std::size_t all = spec.object_points->size();
  if (spec.require_all_points && seen < all) {
    out.detail = spec.what + " not wholly in view: " + std::to_string(seen) + " of " +
                 std::to_string(all) + " points seen";
    return false;
  }
  return true;
}

// PnP and the RMS limit; true when a pose was fitted (out.code says whether it is good enough).
bool fitPose(const LocateSpec& spec, Located& out) {
  const auto pnp_start = Clock::now();
  const vision::PnpResult pnp =
      vision::estimatePose(*spec.camera, *spec.object_points, out.detection,
                           vision::featureRadiusMm(*spec.target));
  out.pnp_ms = msSince(pnp_start);
  out.code = ResultCode::kPoorDetection;
  if (!pnp.ok) {
    out.detail = "pose estimation failed: " + pnp.failure;
    return false;
  }
  out.rms_px = pnp.rms_px;
  out.camera_T_target = pnp.camera_T_target;
  if (!(pnp.rms_px <= spec.max_rms_px)) {
    out.detail = "reprojection RMS " + num(pnp.rms_px, 3) + " px exceeds the limit " +
                 num(spec.max_rms_px, 3) + " px";
    return true;
  }
  out.code = ResultCode::kSuccess;
  return true;
}

// What the records keep of this grab: the points copied (a few hundred bytes), the image shared.
std::shared_ptr<const vision::FrameView> frameView(const LocateSpec& spec, const Located& out,
                                                   bool fitted) {
  auto view = std::make_shared<vision::FrameView>();
  view->image = out.image;
  view->detected_points = out.detection.image_points;
  if (fitted) view->camera_T_target = out.camera_T_target;
  view->camera = *spec.camera;
  view->object_points = *spec.object_points;
  view->axis_length_mm = vision::overlayAxisLengthMm(*spec.target);
  return view;
}

}  // namespace

std::string frameProblem(const Frame& frame) {
  if (frame.status != Frame::Status::kOk) {
    return "grab " + frameStatusText(frame.status) +
           (frame.message.empty() ? std::string() : ": " + frame.message);
  }
  if (frame.image.empty()) return "grab returned an empty image";
  if (frame.image.type() != CV_8UC1) return "grab returned an image that is not 8-bit grey";
  return {};
}

Located grabAndLocate(FrameSource& frames, const LocateSpec& spec) {
  Located out;
  const bool fitted = grabFrame(frames, spec, out) && detect(spec, out) && fitPose(spec, out);
  if (!out.image.empty()) out.view = frameView(spec, out, fitted);
  return out;
}

}  // namespace pickcell::cell
