#include "file_camera.hpp"

#include <algorithm>
#include <array>
#include <cctype>
#include <system_error>

#include "io/errors.hpp"
#include "vision/image_io.hpp"

namespace pickcell::camera {
namespace {

bool isImageName(const std::filesystem::path& path) {
  static constexpr std::array<std::string_view, 8> kExtensions = {".png", ".jpg",  ".jpeg", ".bmp",
                                                                  ".tif", ".tiff", ".pgm",  ".ppm"};
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return std::find(kExtensions.begin(), kExtensions.end(), ext) != kExtensions.end();
}

// The shared loader (16-bit, float and colour files become 8-bit grey); empty with `error` set
// when it refuses the file.
cv::Mat readGray(const std::filesystem::path& file, std::string* error) {
  try {
    return vision::loadGrayImage(file);
  } catch (const InputError& e) {
    *error = e.what();
    return {};
  }
}

}  // namespace

FileCamera::FileCamera(const FileCameraConfig& config) : config_(config) {
  std::error_code ec;
  const auto& path = config_.path;
  if (path.empty()) throw InputError("", 0, "file.path", "no image file or directory given");
  if (std::filesystem::is_directory(path, ec)) {
    for (const auto& entry : std::filesystem::directory_iterator(path, ec)) {
      if (entry.is_regular_file(ec) && isImageName(entry.path())) files_.push_back(entry.path());
    }
    if (ec)
      throw InputError(path.string(), 0, "file.path", "cannot list directory: " + ec.message());
    // Name order is the replay order; file names are what the operator controls.
    std::sort(files_.begin(), files_.end());
    if (files_.empty()) {
      throw InputError(path.string(), 0, "file.path",
                       "directory holds no image (.png .jpg .jpeg .bmp .tif .tiff .pgm .ppm)");
    }
  } else if (std::filesystem::exists(path, ec)) {
    files_.push_back(path);
  } else {
    throw InputError(path.string(), 0, "file.path", "no such image file or directory");
  }
}

GrabResult FileCamera::grab(std::chrono::milliseconds /*timeout*/) {
  GrabResult result;
  const bool single = files_.size() == 1 && !std::filesystem::is_directory(config_.path);
  cv::Mat image;
  std::filesystem::path file;
  std::string error;
  if (single) {
    file = files_.front();
    if (single_.empty()) single_ = readGray(file, &error);
    image = single_.clone();
  } else {
    if (next_ >= files_.size()) {
      if (!config_.loop) {
        result.status = GrabStatus::kError;
        result.message = "end of image sequence in " + config_.path.string() + " (" +
                         std::to_string(files_.size()) + " images, loop off)";
        return result;
      }
      next_ = 0;
    }
    file = files_[next_++];
    image = readGray(file, &error);
  }
  if (image.empty()) {
    result.status = GrabStatus::kError;
    result.message = "cannot read image " + (error.empty() ? file.string() : error);
    return result;
  }
  result.status = GrabStatus::kOk;
  result.image = std::move(image);
  result.timestamp = std::chrono::steady_clock::now();
  result.frame_counter = ++counter_;
  width_ = result.image.cols;
  height_ = result.image.rows;
  return result;
}

CameraInfo FileCamera::info() const {
  CameraInfo info{"file", config_.path.string(), "", width_, height_, "Mono8", 0};
  info.finite_sequence = true;  // the constructor has checked the images instead of a probe grab
  return info;
}

}  // namespace pickcell::camera
