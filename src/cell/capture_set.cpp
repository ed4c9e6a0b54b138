#include "cell/capture_set.hpp"

#include <chrono>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <sstream>

#include "calibration/dataset.hpp"
#include "calibration/report.hpp"
#include "io/atomic_file.hpp"
#include "io/errors.hpp"
#include "io/json_write.hpp"
#include "io/yaml_write.hpp"
#include "vision/image_io.hpp"

namespace pickcell::cell {
namespace {

namespace fs = std::filesystem;

// The same tolerance for "the same pose" as a robot's repeatability is far coarser than: two
// captures this close carry no new information and would make the solve's views identical.
constexpr double kSamePoseMm = 1e-3;
constexpr double kSamePoseDeg = 1e-3;

std::string readText(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path.string(), 0, "", "cannot be read");
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

std::string utcStamp() {
  const std::time_t now = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  std::tm utc{};
  gmtime_r(&now, &utc);
  char text[32];
  std::strftime(text, sizeof text, "%Y%m%dT%H%M%SZ", &utc);
  return text;
}

std::string imageName(std::size_t number) {
  char text[32];
  std::snprintf(text, sizeof text, "images/%04zu.png", number);
  return text;
}

}  // namespace

CaptureSet::CaptureSet(fs::path directory, vision::TargetSpec target,
                       vision::CameraIntrinsics camera)
    : directory_(std::move(directory)), target_(std::move(target)), camera_(camera) {
  std::error_code ec;
  // Header only (posesText() of the still empty set): no samples, start it afresh.
  if (fs::exists(directory_ / "poses.csv", ec) &&
      readText(directory_ / "poses.csv") != posesText()) {
    load();
    // Samples of another board or lens must not be solved with this one: keep them apart.
    if (readText(directory_ / "target.yaml") != vision::targetYaml(target_) ||
        readText(directory_ / "camera.yaml") != cameraYaml()) {
      archived_at_open_ = archive();
    }
  } else {
    create();
  }
}

void CaptureSet::create() {
  io::createDirectoriesDurably(directory_ / "images");
  io::writeFileAtomically(directory_ / "target.yaml", vision::targetYaml(target_));
  io::writeFileAtomically(directory_ / "camera.yaml", cameraYaml());
  io::writeFileAtomically(directory_ / "dataset.yaml",
                          "# Recorded by pickcelld capture_sample (eye-to-hand).\n"
                          "mount: eye_to_hand\npose_format: xyz_mm_rpy_deg\n");
  // poses.csv last: its presence marks a complete, loadable set.
  io::writeFileAtomically(directory_ / "poses.csv", posesText());
}

void CaptureSet::load() {
  const fs::path file = directory_ / "poses.csv";
  const auto entries = calibration::parsePosesCsv(
      readText(file), file.string(), geometry::PoseConvention::kXyzMmRpyDeg, directory_);
  poses_.clear();
  images_.clear();
  for (const auto& entry : entries) {
    poses_.push_back(entry.base_T_flange);
    images_.push_back(entry.image_text);
  }
  io::createDirectoriesDurably(directory_ / "images");
}

std::string CaptureSet::cameraYaml() const {
  return io::yaml_write::toYaml(calibration::report::cameraValue(camera_), 2);
}

bool CaptureSet::contains(const geometry::Transform& base_T_flange) const {
  for (const auto& pose : poses_) {
    if (geometry::translationDistance(pose, base_T_flange) <= kSamePoseMm &&
        geometry::rotationAngleDeg(pose, base_T_flange) <= kSamePoseDeg) {
      return true;
    }
  }
  return false;
}

std::string CaptureSet::posesText() const {
  std::string text = "image,x,y,z,roll,pitch,yaw\n";
  for (std::size_t i = 0; i < poses_.size(); ++i) {
    text += images_[i];
    for (double value : geometry::toValues(geometry::PoseConvention::kXyzMmRpyDeg, poses_[i])) {
      text += "," + io::json_write::numberText(value);
    }
    text += "\n";
  }
  return text;
}

void CaptureSet::append(const cv::Mat& image, const geometry::Transform& base_T_flange) {
  const std::string name = imageName(poses_.size() + 1);
  const std::string png = vision::encodePng(image, vision::PngEffort::kFast);
  if (png.empty()) {
    throw InputError((directory_ / name).string(), 0, "", "the image could not be encoded");
  }
  io::writeFileAtomically(directory_ / name, png);
  poses_.push_back(base_T_flange);
  images_.push_back(name);
  try {
    io::writeFileAtomically(directory_ / "poses.csv", posesText());
  } catch (...) {
    poses_.pop_back();
    images_.pop_back();
    throw;
  }
}

fs::path CaptureSet::archive() {
  if (poses_.empty()) return {};  // already a new, empty set
  fs::path archived = directory_.string() + "-" + utcStamp();
  std::error_code ec;  // a name the file system refuses is no match: renameDurably reports it
  for (int n = 2; fs::exists(archived, ec); ++n) {
    archived = directory_.string() + "-" + utcStamp() + "-" + std::to_string(n);
  }
  io::renameDurably(directory_, archived);
  poses_.clear();
  images_.clear();
  create();
  return archived;
}

}  // namespace pickcell::cell
