#include <iostream>
#include <sstream>

#include <visp3/core/vpCameraParameters.h>
#include <visp3/core/vpImage.h>
#include <visp3/core/vpImageConvert.h>
#include <visp3/core/vpXmlParserCamera.h>
#include <visp3/detection/vpDetectorAprilTag.h>
#include <opencv2/imgcodecs.hpp>

#include "app/visp_io.hpp"

namespace pickcell::app {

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
  const std::map<std::string, vpDetectorAprilTag::vpAprilTagFamily> families = {
      {"36h11", vpDetectorAprilTag::TAG_36h11},
      {"25h9", vpDetectorAprilTag::TAG_25h9},
      {"16h5", vpDetectorAprilTag::TAG_16h5},
      {"circle21h7", vpDetectorAprilTag::TAG_CIRCLE21h7},
      {"circle49h12", vpDetectorAprilTag::TAG_CIRCLE49h12},
      {"custom48h12", vpDetectorAprilTag::TAG_CUSTOM48h12},
      {"standard41h12", vpDetectorAprilTag::TAG_STANDARD41h12},
      {"standard52h13", vpDetectorAprilTag::TAG_STANDARD52h13}};
  const auto f = families.find(family);
  if (f == families.end()) return std::nullopt;
  std::map<int, int> votes;
  for (const auto& path : images) {
    const cv::Mat gray = cv::imread(path, cv::IMREAD_GRAYSCALE);
    if (gray.empty()) {
      if (unreadable != nullptr) *unreadable = path;
      return votes;
    }
    vpImage<unsigned char> image;
    vpImageConvert::convert(gray, image);
    vpDetectorAprilTag detector(f->second);
    detector.detect(image);
    for (int id : detector.getTagsId()) ++votes[id];
  }
  return votes;
}

}  // namespace pickcell::app
