#include <iostream>
#include <sstream>

#include <visp3/core/vpCameraParameters.h>
#include <visp3/core/vpXmlParserCamera.h>

#include "cli/visp_io.hpp"
#include "io/errors.hpp"
#include "vision/detector.hpp"
#include "vision/image_io.hpp"

namespace pickcell::cli {

std::optional<vision::CameraIntrinsics> readVispCameraXml(const std::string& path,
                                                          const std::string& name) {
  // The parser chats on stdout ("Found camera with name"), which is the tool's result channel.
  std::ostringstream chatter;
  std::streambuf* const stdout_buffer = std::cout.rdbuf(chatter.rdbuf());
  struct Restore {
    std::streambuf* buffer;
    ~Restore() { std::cout.rdbuf(buffer); }
  } restore{stdout_buffer};
  for (auto model : {vpCameraParameters::perspectiveProjWithDistortion,
                     vpCameraParameters::perspectiveProjWithoutDistortion}) {
    vpXmlParserCamera parser;
    vpCameraParameters cam;
    // Size 0: accept the camera whatever image size it was calibrated at.
    if (parser.parse(cam, path, name, model, 0, 0) != vpXmlParserCamera::SEQUENCE_OK) continue;
    vision::CameraIntrinsics c;
    c.width = static_cast<int>(parser.getWidth());
    c.height = static_cast<int>(parser.getHeight());
    c.fx = cam.get_px();
    c.fy = cam.get_py();
    c.cx = cam.get_u0();
    c.cy = cam.get_v0();
    const double k1 =
        model == vpCameraParameters::perspectiveProjWithDistortion ? cam.get_kud() : 0;
    c.distortion = {k1 == 0 ? 0.0 : k1, 0, 0, 0, 0};  // ViSP writes "-0"
    c.calibrated = true;
    return c;
  }
  return std::nullopt;
}

std::optional<std::map<int, int>> countAprilTagIds(const std::vector<std::string>& images,
                                                   const std::string& family,
                                                   std::string* unreadable) {
  std::map<int, int> votes;
  for (const auto& path : images) {
    cv::Mat gray;
    try {
      gray = vision::loadGrayImage(path);
    } catch (const InputError& e) {
      if (unreadable != nullptr) *unreadable = e.what();
      return votes;
    }
    const auto ids = vision::detectAprilTagIds(gray, family);
    if (!ids) return std::nullopt;
    for (int id : *ids) ++votes[id];
  }
  return votes;
}

}  // namespace pickcell::cli
