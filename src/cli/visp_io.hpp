// The parts of import-visp that need ViSP's headers (compiled as C++17, see CMakeLists.txt):
// its camera XML parser and its AprilTag detector.
#pragma once

#include <map>
#include <optional>
#include <string>
#include <vector>

#include "vision/camera_model.hpp"

namespace pickcell::cli {

/// Reads camera `name` from a vpXmlParserCamera file (the model with distortion if present, else
/// without). nullopt if ViSP cannot parse it. kud becomes OpenCV's k1: both scale normalised
/// coordinates by (1 + k r^2) from undistorted to distorted.
std::optional<vision::CameraIntrinsics> readVispCameraXml(const std::string& path,
                                                          const std::string& name);

/// How many times each tag id of `family` is seen across the greyscale images. nullopt when
/// ViSP does not know the family. For an image that cannot be read, `unreadable` gets the
/// loader's message (naming the file and why) and the votes so far are returned.
std::optional<std::map<int, int>> countAprilTagIds(const std::vector<std::string>& images,
                                                   const std::string& family,
                                                   std::string* unreadable);

}  // namespace pickcell::cli
