#include "camera.hpp"

namespace pickcell::camera {

Camera::~Camera() = default;

std::string_view grabStatusName(GrabStatus status) {
  switch (status) {
    case GrabStatus::kOk:
      return "ok";
    case GrabStatus::kTimeout:
      return "timeout";
    case GrabStatus::kDisconnected:
      return "disconnected";
    case GrabStatus::kError:
      return "error";
  }
  return "error";
}

}  // namespace pickcell::camera
