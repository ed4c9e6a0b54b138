// camera.yaml: the lens as known (intrinsics and Brown-Conrady distortion). It is read here, beside
// the type it fills, so that cameras and calibration files share one reader.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <string>
#include <vector>

#include <yaml-cpp/yaml.h>

#include "io/errors.hpp"
#include "io/yaml_read.hpp"
#include "vision/camera_model.hpp"

namespace pickcell::vision {

namespace fs = std::filesystem;
namespace yaml_read = io::yaml_read;
using yaml_read::MapReader;
using yaml_read::numberText;

CameraIntrinsics parseCamera(const YAML::Node& node, const std::string& file,
                             const std::string& key_prefix) {
  const MapReader map(node, file, key_prefix);
  map.allowOnly({"width", "height", "fx", "fy", "cx", "cy", "distortion", "calibrated"});
  CameraIntrinsics camera;
  camera.width = map.integer("width");
  camera.height = map.integer("height");
  for (const auto& [key, value] : {std::pair{"width", camera.width}, {"height", camera.height}}) {
    if (value < 16 || value > 100000) {
      map.fail(key,
               "is " + std::to_string(value) + ", expected an image size in pixels (16..100000)");
    }
  }
  camera.fx = map.number("fx");
  camera.fy = map.number("fy");
  camera.cx = map.number("cx");
  camera.cy = map.number("cy");
  // Beyond 1e7 px (a 1 m lens on 0.1 um pixels) a focal length is a typo such as 1e300, which
  // would only fail later inside the solver, far from its line.
  for (const auto& [key, value] : {std::pair{"fx", camera.fx}, {"fy", camera.fy}}) {
    if (value <= 0 || value > 1e7) {
      map.fail(key, "is " + numberText(value) + ", expected a focal length > 0 and <= 1e7 (px)");
    }
  }
  if (camera.cx < 0 || camera.cx > camera.width) {
    map.fail("cx", "is " + numberText(camera.cx) +
                       ", expected a principal point inside the image (0.." +
                       std::to_string(camera.width) + ")");
  }
  if (camera.cy < 0 || camera.cy > camera.height) {
    map.fail("cy", "is " + numberText(camera.cy) +
                       ", expected a principal point inside the image (0.." +
                       std::to_string(camera.height) + ")");
  }
  if (map.has("distortion")) {
    const std::vector<double> d = map.numbers("distortion", 5);
    for (double k : d) {
      if (std::abs(k) > 1000) {
        map.fail("distortion", "holds " + numberText(k) +
                                   ", expected coefficients k1, k2, p1, p2, k3 within +-1000");
      }
    }
    std::copy(d.begin(), d.end(), camera.distortion.begin());
  }
  camera.calibrated = map.flag("calibrated");
  return camera;
}

CameraIntrinsics loadCameraFile(const fs::path& path) {
  const YAML::Node root = yaml_read::loadFile(path.string(), "camera intrinsics");
  return parseCamera(root, path.string(), "");
}

}  // namespace pickcell::vision
