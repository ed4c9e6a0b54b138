#include "vision/overlay.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <opencv2/imgproc.hpp>

namespace pickcell::vision {
namespace {

// BGR, as OpenCV draws and cv::imencode writes.
const cv::Scalar kDetected(0, 255, 255);     // yellow
const cv::Scalar kReprojected(255, 0, 255);  // magenta
const cv::Scalar kAxisX(0, 0, 255);
const cv::Scalar kAxisY(0, 255, 0);
const cv::Scalar kAxisZ(255, 0, 0);
const cv::Scalar kBandOk(40, 110, 40);
const cv::Scalar kBandFailed(40, 40, 150);
const cv::Scalar kText(255, 255, 255);

constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;
constexpr int kShift = 4;  // sub-pixel drawing: coordinates in 1/16 px
constexpr int kMaxDetailLines = 4;

cv::Point fixedPoint(const Eigen::Vector2d& p) {
  constexpr double scale = 1 << kShift;
  return {static_cast<int>(std::lround(p.x() * scale)),
          static_cast<int>(std::lround(p.y() * scale))};
}

// Far outside the image a coordinate would overflow the fixed-point int; such points are not
// drawn (nor are non-finite ones).
bool drawable(const Eigen::Vector2d& p, const cv::Size& size) {
  const double limit = 4.0 * std::max(size.width, size.height) + 1000.0;
  return p.allFinite() && std::abs(p.x()) < limit && std::abs(p.y()) < limit;
}

std::optional<Eigen::Vector2d> projected(const FrameView& view, const Eigen::Vector3d& p) {
  const Eigen::Vector3d in_camera = *view.camera_T_target * p;
  if (!(in_camera.z() > 0)) return std::nullopt;  // behind the camera: no image
  return project(view.camera, in_camera);
}

std::string printable(const std::string& text) {
  std::string out = text;
  for (char& c : out) {
    if (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) > 0x7e) c = '?';
  }
  return out;
}

int textWidth(const std::string& text, double scale, int thickness) {
  int baseline = 0;
  return cv::getTextSize(text, kFont, scale, thickness, &baseline).width;
}

// Greedy word wrap to `width` pixels; at most kMaxDetailLines, the last cut with "...".
std::vector<std::string> wrap(const std::string& text, int width, double scale, int thickness) {
  std::vector<std::string> lines;
  std::string line;
  std::size_t pos = 0;
  while (pos < text.size()) {
    const std::size_t end = std::min(text.find(' ', pos), text.size());
    const std::string word = text.substr(pos, end - pos);
    pos = end + 1;
    std::string candidate = line;
    if (!candidate.empty()) candidate += ' ';
    candidate += word;
    if (line.empty() || textWidth(candidate, scale, thickness) <= width) {
      line = candidate;
      continue;
    }
    lines.push_back(line);
    line = word;
  }
  if (!line.empty()) lines.push_back(line);
  if (lines.size() > kMaxDetailLines) {
    lines.resize(kMaxDetailLines);
    lines.back() += " ...";
  }
  return lines;
}

int lineHeight(double scale, int thickness) {
  int baseline = 0;
  const cv::Size size = cv::getTextSize("Ag", kFont, scale, thickness, &baseline);
  return size.height + baseline + thickness + 4;
}

std::vector<std::string> bandLines(const OverlayText& text, int width, const OverlayStyle& s) {
  const int thickness = std::max(1, static_cast<int>(std::lround(s.font_scale * 1.5)));
  std::string first = text.result.empty() ? "?" : text.result;
  if (!text.facts.empty()) first += "   " + text.facts;
  std::vector<std::string> lines = {printable(first)};
  const int margin = static_cast<int>(std::lround(8 * s.font_scale)) + 4;
  for (std::string& l : wrap(printable(text.detail), width - 2 * margin, s.font_scale, thickness))
    lines.push_back(std::move(l));
  return lines;
}

void drawBand(cv::Mat& canvas, int image_rows, const OverlayText& text, const OverlayStyle& s) {
  const cv::Rect band(0, image_rows, canvas.cols, canvas.rows - image_rows);
  canvas(band).setTo(text.success ? kBandOk : kBandFailed);
  const int thickness = std::max(1, static_cast<int>(std::lround(s.font_scale * 1.5)));
  const int step = lineHeight(s.font_scale, thickness);
  const int margin = static_cast<int>(std::lround(8 * s.font_scale)) + 4;
  int baseline_y = image_rows + margin / 2 + step - thickness - 4;
  bool first = true;
  for (const std::string& line : bandLines(text, canvas.cols, s)) {
    // The result name a little heavier than the reason.
    cv::putText(canvas, line, {margin, baseline_y}, kFont, s.font_scale, kText,
                first ? thickness + 1 : thickness, cv::LINE_AA);
    baseline_y += step;
    first = false;
  }
}

void drawCross(cv::Mat& canvas, const Eigen::Vector2d& p, const OverlayStyle& s) {
  const double r = s.marker_radius_px * 0.5;  // inside the ring: both stay visible
  cv::line(canvas, fixedPoint(p + Eigen::Vector2d(-r, -r)), fixedPoint(p + Eigen::Vector2d(r, r)),
           kReprojected, s.line_thickness_px, cv::LINE_AA, kShift);
  cv::line(canvas, fixedPoint(p + Eigen::Vector2d(-r, r)), fixedPoint(p + Eigen::Vector2d(r, -r)),
           kReprojected, s.line_thickness_px, cv::LINE_AA, kShift);
}

void drawPose(cv::Mat& canvas, const FrameView& view, const OverlayStyle& s) {
  for (const Eigen::Vector3d& p : view.object_points) {
    const auto pixel = projected(view, p);
    if (pixel && drawable(*pixel, view.image.size())) drawCross(canvas, *pixel, s);
  }
}

void drawAxes(cv::Mat& canvas, const FrameView& view, const OverlayStyle& s) {
  const cv::Size size = view.image.size();
  const auto origin = projected(view, Eigen::Vector3d::Zero());
  if (!origin || !drawable(*origin, size) || !(view.axis_length_mm > 0)) return;
  const double l = view.axis_length_mm;
  // z first, x last: where they cross at the origin, x stays visible.
  const std::pair<Eigen::Vector3d, cv::Scalar> axes[] = {
      {{0, 0, l}, kAxisZ}, {{0, l, 0}, kAxisY}, {{l, 0, 0}, kAxisX}};
  for (const auto& [end, colour] : axes) {
    const auto tip = projected(view, end);
    if (!tip || !drawable(*tip, size)) continue;
    cv::line(canvas, fixedPoint(*origin), fixedPoint(*tip), colour, s.line_thickness_px + 1,
             cv::LINE_AA, kShift);
  }
}

}  // namespace

OverlayStyle overlayStyle(int image_width, const OverlayText& text) {
  OverlayStyle s;
  s.marker_radius_px = std::max(4.0, image_width / 240.0);
  s.line_thickness_px = std::max(1, static_cast<int>(std::lround(image_width / 900.0)));
  s.font_scale = std::clamp(image_width / 1400.0, 0.4, 1.4);
  const int thickness = std::max(1, static_cast<int>(std::lround(s.font_scale * 1.5)));
  const int margin = static_cast<int>(std::lround(8 * s.font_scale)) + 4;
  const auto lines = static_cast<int>(bandLines(text, image_width, s).size());
  s.band_height_px = lines * lineHeight(s.font_scale, thickness) + margin;
  return s;
}

cv::Mat drawOverlay(const FrameView& view, const OverlayText& text) {
  const cv::Mat& image = view.image;
  if (image.empty() || (image.type() != CV_8UC1 && image.type() != CV_8UC3)) {
    throw std::invalid_argument("drawOverlay: expected a non-empty 8-bit grey or BGR image");
  }
  const OverlayStyle style = overlayStyle(image.cols, text);
  cv::Mat canvas(image.rows + style.band_height_px, image.cols, CV_8UC3);
  cv::Mat top = canvas(cv::Rect(0, 0, image.cols, image.rows));
  if (image.channels() == 1) {
    cv::cvtColor(image, top, cv::COLOR_GRAY2BGR);
  } else {
    image.copyTo(top);
  }
  // Drawing on `top` clips at the image's border, so nothing spills into the band.
  if (view.camera_T_target) drawPose(top, view, style);
  for (const Eigen::Vector2d& p : view.detected_points) {
    if (!drawable(p, image.size())) continue;
    cv::circle(top, fixedPoint(p), static_cast<int>(std::lround(style.marker_radius_px * 16)),
               kDetected, style.line_thickness_px, cv::LINE_AA, kShift);
  }
  if (view.camera_T_target) drawAxes(top, view, style);
  drawBand(canvas, image.rows, text, style);
  return canvas;
}

double overlayAxisLengthMm(const TargetSpec& target) {
  if (target.type == TargetType::kAprilTag) {
    return target.tags.empty() ? 0.0 : target.tags.front().size_mm;
  }
  return target.spacing_mm;
}

}  // namespace pickcell::vision
