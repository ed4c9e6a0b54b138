// AprilTag corners through ViSP's detector. Compiled as C++17: ViSP 3.5's headers are not valid
// C++20 (see src/CMakeLists.txt).
#include <algorithm>
#include <map>
#include <optional>
#include <string>
#include <utility>

#include <visp3/core/vpImage.h>
#include <visp3/core/vpImageConvert.h>
#include <visp3/detection/vpDetectorAprilTag.h>

#include "vision/detector_internal.hpp"

namespace pickcell::vision::internal {
namespace {

std::optional<vpDetectorAprilTag::vpAprilTagFamily> familyFromName(std::string name) {
  if (name.rfind("tag", 0) == 0) name = name.substr(3);  // "tag36h11" and "36h11" both work
  static const std::pair<const char*, vpDetectorAprilTag::vpAprilTagFamily> kFamilies[] = {
      {"36h11", vpDetectorAprilTag::TAG_36h11},
      {"25h9", vpDetectorAprilTag::TAG_25h9},
      {"16h5", vpDetectorAprilTag::TAG_16h5},
      {"circle21h7", vpDetectorAprilTag::TAG_CIRCLE21h7},
      {"circle49h12", vpDetectorAprilTag::TAG_CIRCLE49h12},
      {"custom48h12", vpDetectorAprilTag::TAG_CUSTOM48h12},
      {"standard41h12", vpDetectorAprilTag::TAG_STANDARD41h12},
      {"standard52h13", vpDetectorAprilTag::TAG_STANDARD52h13},
  };
  for (const auto& [n, f] : kFamilies) {
    if (name == n) return f;
  }
  return std::nullopt;
}

std::string joinIds(const std::vector<int>& ids) {
  std::string s;
  for (const int id : ids) s += (s.empty() ? "" : ", ") + std::to_string(id);
  return s.empty() ? "none" : s;
}

}  // namespace

std::optional<vpDetectorAprilTag::vpAprilTagFamily> aprilTagFamily(const std::string& name) {
  return familyFromName(name);
}

Detection detectAprilTags(const cv::Mat& gray, const TargetSpec& target) {
  Detection out;
  const auto family = familyFromName(target.family);
  if (!family) {
    out.failure = "unknown AprilTag family '" + target.family +
                  "' (expected 36h11, 25h9, 16h5, circle21h7, circle49h12, custom48h12, "
                  "standard41h12 or standard52h13)";
    return out;
  }
  if (target.tags.empty()) {
    out.failure = "apriltag target lists no tags";
    return out;
  }
  vpImage<unsigned char> image;
  vpImageConvert::convert(gray, image);
  vpDetectorAprilTag detector(*family);
  detector.setAprilTagNbThreads(1);        // the caller decides about parallelism
  detector.setAprilTagQuadDecimate(1.0f);  // full resolution: corner accuracy over speed
  detector.setAprilTagRefineEdges(true);
  detector.detect(image);
  const std::vector<int> ids = detector.getTagsId();
  std::map<int, int> seen;
  for (const int id : ids) ++seen[id];
  std::vector<int> duplicated;
  for (std::size_t k = 0; k < target.tags.size(); ++k) {
    const int id = target.tags[k].id;
    const auto it = seen.find(id);
    if (it == seen.end()) continue;
    // Two tags with one id: no way to tell which one is on the board.
    if (it->second > 1) {
      duplicated.push_back(id);
      continue;
    }
    const std::size_t index =
        static_cast<std::size_t>(std::find(ids.begin(), ids.end(), id) - ids.begin());
    const std::vector<vpImagePoint>& polygon = detector.getPolygon(index);
    if (polygon.size() != 4) continue;
    for (int corner = 0; corner < 4; ++corner) {
      const vpImagePoint& p = polygon[static_cast<std::size_t>(corner)];
      out.image_points.emplace_back(p.get_u(), p.get_v());
      out.object_indices.push_back(4 * static_cast<int>(k) + corner);
    }
  }
  if (out.image_points.empty()) {
    std::vector<int> listed;
    for (const auto& tag : target.tags) listed.push_back(tag.id);
    out.failure = "target not found: none of the listed " + target.family + " tag ids (" +
                  joinIds(listed) + ") detected once; detected ids: " + joinIds(ids);
    if (!duplicated.empty()) out.failure += "; seen more than once: " + joinIds(duplicated);
    return out;
  }
  out.found = true;
  return out;
}

}  // namespace pickcell::vision::internal

namespace pickcell::vision {

std::optional<std::vector<int>> detectAprilTagIds(const cv::Mat& gray, const std::string& family) {
  const auto f = internal::aprilTagFamily(family);
  if (!f) return std::nullopt;
  vpImage<unsigned char> image;
  vpImageConvert::convert(gray, image);
  vpDetectorAprilTag detector(*f);
  detector.detect(image);
  return detector.getTagsId();
}

}  // namespace pickcell::vision
