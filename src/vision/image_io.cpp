#include "vision/image_io.hpp"

#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <mutex>
#include <system_error>
#include <vector>

#include <opencv2/core/utils/logger.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "io/errors.hpp"
#include "vision/image_io_internal.hpp"

namespace pickcell::vision {
namespace {

namespace fs = std::filesystem;
using image_io_internal::Problem;

constexpr const char* kSupported =
    "supported: 8- or 16-bit unsigned or 32/64-bit float samples; 1 to 4 channels: grey, "
    "grey+alpha, colour or colour+alpha";

// OpenCV's imgcodecs warnings (and libtiff's, which OpenCV routes through its log level) go to
// stderr, once per image or thread, while the loader already turns every failure into an
// InputError. Lower the level to errors once, unless someone asked for debug output
// (OPENCV_LOG_LEVEL=DEBUG or VERBOSE), which is left alone.
void quietOpenCv() {
  static std::once_flag once;
  std::call_once(once, [] {
    namespace logging = cv::utils::logging;
    const auto level = logging::getLogLevel();
    if (level > logging::LOG_LEVEL_ERROR && level < logging::LOG_LEVEL_DEBUG) {
      logging::setLogLevel(logging::LOG_LEVEL_ERROR);
    }
  });
}

[[noreturn]] void fail(const fs::path& path, const std::string& reason) {
  throw InputError(path.string(), 0, "", reason);
}

std::string notReadable(const std::string& detail) {
  return "not a readable image (PNG, BMP, TIFF, JPEG or another format OpenCV decodes)" +
         (detail.empty() ? std::string() : ": " + detail);
}

int depthBits(int depth) {
  switch (depth) {
    case CV_8U:
    case CV_8S:
      return 8;
    case CV_16U:
    case CV_16S:
    case CV_16F:
      return 16;
    case CV_64F:
      return 64;
    default:
      return 32;
  }
}

// Linear map of [low, high] onto 0..255 (all 0 for a constant image).
cv::Mat stretch(const cv::Mat& gray, double low, double high) {
  cv::Mat out;
  const double scale = high > low ? 255.0 / (high - low) : 0.0;
  gray.convertTo(out, CV_8U, scale, -low * scale);
  return out;
}

cv::Mat floatToGray8(const cv::Mat& gray, const fs::path& path) {
  cv::Mat values;
  gray.convertTo(values, CV_64F);
  double low = std::numeric_limits<double>::infinity();
  double high = -low;
  for (int r = 0; r < values.rows; ++r) {
    const double* row = values.ptr<double>(r);
    for (int c = 0; c < values.cols; ++c) {
      if (!std::isfinite(row[c])) continue;
      low = std::min(low, row[c]);
      high = std::max(high, row[c]);
    }
  }
  if (!(low <= high)) fail(path, "float image without a single finite pixel value");
  // Non-finite pixels (no data) go to the low end, as black.
  for (int r = 0; r < values.rows; ++r) {
    double* row = values.ptr<double>(r);
    for (int c = 0; c < values.cols; ++c) {
      if (!std::isfinite(row[c])) row[c] = low;
    }
  }
  return stretch(values, low, high);
}

cv::Mat toGray8(const cv::Mat& decoded, const fs::path& path) {
  const int depth = decoded.depth();
  const int channels = decoded.channels();
  const bool supported_depth =
      depth == CV_8U || depth == CV_16U || depth == CV_32F || depth == CV_64F;
  if (!supported_depth || channels < 1 || channels > 4) {
    fail(path, layoutText(depthBits(depth), depth == CV_32F || depth == CV_64F || depth == CV_16F,
                          depth == CV_8S || depth == CV_16S || depth == CV_32S, channels) +
                   " images are not supported (" + kSupported + ")");
  }
  cv::Mat gray = decoded;
  if (channels == 2) {
    cv::extractChannel(decoded, gray, 0);  // grey + alpha: the grey
  } else if (channels > 2) {
    cv::Mat source = decoded;
    if (depth == CV_64F) decoded.convertTo(source, CV_32F);  // cvtColor takes 8U, 16U, 32F
    cv::cvtColor(source, gray, channels == 3 ? cv::COLOR_BGR2GRAY : cv::COLOR_BGRA2GRAY);
  }
  if (depth == CV_8U) return gray;
  if (depth == CV_16U) {
    double low = 0, high = 0;
    cv::minMaxLoc(gray, &low, &high);
    return stretch(gray, low, high);
  }
  return floatToGray8(gray, path);
}

}  // namespace

std::string layoutText(int depth_bits, bool is_float, bool is_signed, int channels) {
  return std::to_string(depth_bits) + "-bit " +
         (is_float ? "float" : is_signed ? "signed integer" : "unsigned") + ", " +
         std::to_string(channels) + (channels == 1 ? " channel" : " channels");
}

std::string readImageFile(const fs::path& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) fail(path, "no such image file");
  if (fs::is_directory(path, ec)) fail(path, "is a directory, expected an image file");
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(path, std::string("cannot open the image file: ") + std::strerror(errno));
  in.seekg(0, std::ios::end);
  const std::streamoff size = in.tellg();
  in.seekg(0, std::ios::beg);
  std::string bytes(size > 0 ? static_cast<std::size_t>(size) : 0, '\0');
  if (size < 0 || !in.read(bytes.data(), size)) fail(path, "cannot read the image file");
  return bytes;
}

cv::Mat decodeGrayImage(const std::string& bytes, const fs::path& path) {
  quietOpenCv();
  if (bytes.empty()) fail(path, notReadable("the file is empty"));
  std::string png_pixels_only;
  const image_io_internal::Check check =
      image_io_internal::checkContainer(bytes, &png_pixels_only);
  if (check.problem == Problem::kUnreadable) fail(path, notReadable(check.detail));
  if (check.problem == Problem::kUnsupported) {
    fail(path, check.detail + " images are not supported (" + kSupported + ")");
  }
  const std::string& source = png_pixels_only.empty() ? bytes : png_pixels_only;
  // IMREAD_UNCHANGED keeps every channel (ANYCOLOR turns grey + alpha into a wrong colour
  // image); a JPEG, always 8-bit grey or colour, is read with ANYCOLOR so that its EXIF
  // orientation is applied as cv::imread(IMREAD_GRAYSCALE) did.
  const cv::Mat buffer(1, static_cast<int>(source.size()), CV_8U,
                       const_cast<char*>(source.data()));
  const bool jpeg = source.compare(0, 3, "\xFF\xD8\xFF") == 0;
  cv::Mat decoded;
  try {
    decoded = cv::imdecode(buffer, jpeg ? cv::IMREAD_ANYDEPTH | cv::IMREAD_ANYCOLOR
                                        : cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    fail(path, notReadable(e.what()));
  }
  if (decoded.empty()) fail(path, notReadable("OpenCV cannot decode it (damaged or truncated?)"));
  return toGray8(decoded, path);
}

cv::Mat loadGrayImage(const fs::path& path) { return decodeGrayImage(readImageFile(path), path); }

std::string encodePng(const cv::Mat& image, PngEffort effort) {
  const int level = effort == PngEffort::kSmall ? 6 : 1;
  const int strategy = effort == PngEffort::kFastHuffman ? cv::IMWRITE_PNG_STRATEGY_HUFFMAN_ONLY
                                                         : cv::IMWRITE_PNG_STRATEGY_DEFAULT;
  std::vector<unsigned char> buffer;
  if (image.empty() ||
      !cv::imencode(".png", image, buffer,
                    {cv::IMWRITE_PNG_COMPRESSION, level, cv::IMWRITE_PNG_STRATEGY, strategy})) {
    return {};
  }
  return std::string(buffer.begin(), buffer.end());
}

}  // namespace pickcell::vision
