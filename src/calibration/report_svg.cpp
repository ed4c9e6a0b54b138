#include "calibration/report_svg.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>

#include "geometry/transform.hpp"

namespace pickcell::calibration::report_svg {
namespace {

using figures::ReportData;

// Figure widths in SVG units; the page scales them to its width.
constexpr double kWidth = 800;
// Arrows beyond this many are thinned evenly (the page stays a few hundred kB).
constexpr std::size_t kMaxArrows = 6000;

std::string num(double value, int decimals = 1) {
  if (!std::isfinite(value)) return "0";
  char text[48];
  std::snprintf(text, sizeof text, "%.*f", decimals, value);
  return text;
}

// A small SVG writer: marks with classes, optionally a hover title.
class Svg {
 public:
  Svg(double width, double height, const std::string& label, const std::string& id) {
    out_ = "<svg class=\"figure\" id=\"" + id +
           "\" viewBox=\"0 0 " + num(width, 0) + " " + num(height, 0) +
           "\" role=\"img\" aria-label=\"" + escape(label) + "\">\n";
  }
  void line(double x1, double y1, double x2, double y2, const char* cls) {
    out_ += "<line class=\"" + std::string(cls) + "\" x1=\"" + num(x1) + "\" y1=\"" + num(y1) +
            "\" x2=\"" + num(x2) + "\" y2=\"" + num(y2) + "\"/>\n";
  }
  void rect(double x, double y, double w, double h, const std::string& cls,
            const std::string& title = "", const std::string& style = "") {
    out_ += "<rect class=\"" + cls + "\" x=\"" + num(x) + "\" y=\"" + num(y) + "\" width=\"" +
            num(std::max(w, 0.0)) + "\" height=\"" + num(std::max(h, 0.0)) + "\"" +
            (style.empty() ? "" : " style=\"" + style + "\"") + close(title, "rect");
  }
  void circle(double cx, double cy, double r, const std::string& cls,
              const std::string& title = "") {
    out_ += "<circle class=\"" + cls + "\" cx=\"" + num(cx) + "\" cy=\"" + num(cy) + "\" r=\"" +
            num(r) + "\"" + close(title, "circle");
  }
  void text(double x, double y, const std::string& text, const char* anchor = "start") {
    out_ += "<text x=\"" + num(x) + "\" y=\"" + num(y) + "\" text-anchor=\"" + anchor + "\">" +
            escape(text) + "</text>\n";
  }
  std::string str() const { return out_ + "</svg>\n"; }

 private:
  // Empty, or with a <title>: the browser shows it on hover (no script needed).
  static std::string close(const std::string& title, const char* element) {
    return title.empty() ? "/>\n"
                         : "><title>" + escape(title) + "</title></" + element + ">\n";
  }
  std::string out_;
};

// The residual caption's note on thinning: "; one point in 3 drawn (4001 of 12001)".
std::string thinnedText(std::size_t points, std::size_t stride) {
  if (stride <= 1) return "";
  const std::size_t drawn = (points + stride - 1) / stride;
  return "; one point in " + std::to_string(stride) + " drawn (" + std::to_string(drawn) +
         " of " + std::to_string(points) + ")";
}

const char* sampleClass(const SampleRecord& s) {
  switch (s.status) {
    case SampleStatus::kOutlier:
      return "outlier";
    case SampleStatus::kRejected:
      return "rejected";
    case SampleStatus::kUsed:
      break;
  }
  return "inlier";
}

// One bar row of the sample figure: `value` per sample over [0, max], from y = top.
void barRow(Svg& svg, const std::vector<SampleRecord>& samples, double (*value)(const SampleRecord&),
            const std::string& label, const std::string& unit, double top, double height) {
  const double left = 10;
  const double plot = kWidth - left - 10;
  double max = 0;
  for (const auto& s : samples) {
    if (s.status != SampleStatus::kRejected) max = std::max(max, value(s));
  }
  if (!(max > 0)) max = 1;
  const double step = plot / static_cast<double>(std::max<std::size_t>(1, samples.size()));
  const double base = top + height;
  svg.line(left, base, left + plot, base, "axis");
  svg.text(left, top + 12, label + " (" + unit + "), tallest bar " + num(max, 3) + " " + unit);
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const SampleRecord& s = samples[i];
    const double x = left + step * static_cast<double>(i);
    const std::string title = s.image + ": " + sampleClass(s) +
                              (s.status == SampleStatus::kRejected
                                   ? " (" + s.reason + ")"
                                   : ", " + num(value(s), 4) + " " + unit);
    if (s.status == SampleStatus::kRejected) {
      svg.circle(x + step / 2, base - 3, std::min(3.0, step / 2), "rejected", title);
      continue;
    }
    const double h = (height - 20) * value(s) / max;
    svg.rect(x + step * 0.1, base - h, step * 0.8, std::max(h, 0.5), sampleClass(s), title);
  }
}

// The colour ramp of the heat maps: dark blue, teal, yellow (t in [0, 1]).
std::string rampColour(double t) {
  static constexpr std::array<std::array<double, 3>, 3> kStops = {
      {{{40, 40, 120}}, {{30, 150, 140}}, {{250, 220, 40}}}};
  t = std::clamp(std::isfinite(t) ? t : 0.0, 0.0, 1.0);
  const double at = t * 2;
  const std::size_t k = std::min<std::size_t>(1, static_cast<std::size_t>(at));
  const double f = at - static_cast<double>(k);
  char text[32];
  std::snprintf(text, sizeof text, "fill:rgb(%d,%d,%d)",
                static_cast<int>(kStops[k][0] + f * (kStops[k + 1][0] - kStops[k][0])),
                static_cast<int>(kStops[k][1] + f * (kStops[k + 1][1] - kStops[k][1])),
                static_cast<int>(kStops[k][2] + f * (kStops[k + 1][2] - kStops[k][2])));
  return text;
}

const char* axisName(int axis) { return axis == 0 ? "x" : axis == 1 ? "y" : "z"; }

// One error map at (left, top), `size` wide, with the shared colour range [lo, hi].
void errorMap(Svg& svg, const figures::ErrorMap& map, double left, double top, double size,
              double lo, double hi) {
  const double u_span = std::max(map.u_max - map.u_min, 1e-9);
  const double v_span = std::max(map.v_max - map.v_min, 1e-9);
  const double scale = size / std::max(u_span, v_span);
  const double cw = u_span * scale / map.columns;
  const double ch = v_span * scale / map.rows;
  const double bottom = top + v_span * scale;
  for (int r = 0; r < map.rows; ++r) {
    for (int c = 0; c < map.columns; ++c) {
      const double sigma = map.sigma_mm[static_cast<std::size_t>(r * map.columns + c)];
      // Row 0 is at v_min: drawn at the bottom, so v grows upwards as on a drawing.
      svg.rect(left + c * cw, bottom - (r + 1) * ch, cw + 0.3, ch + 0.3, "cell",
               num(sigma, 3) + " mm", rampColour((sigma - lo) / std::max(hi - lo, 1e-12)));
    }
  }
  svg.text(left, top - 6,
           std::string(axisName(map.u_axis)) + "-" + axisName(map.v_axis) + " plane at " +
               axisName(3 - map.u_axis - map.v_axis) + " = " + num(map.at_mm, 0) + " mm");
  svg.text(left, bottom + 16, std::string(axisName(map.u_axis)) + " " + num(map.u_min, 0) +
                                  " .. " + num(map.u_max, 0) + " mm");
  svg.text(left, bottom + 32, std::string(axisName(map.v_axis)) + " " + num(map.v_min, 0) +
                                  " .. " + num(map.v_max, 0) + " mm (upwards)");
}

}  // namespace

std::string escape(std::string_view text) {
  std::string out;
  for (const char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&#39;"; break;
      default: out += c;
    }
  }
  return out;
}

std::string sampleErrors(const ReportData& data) {
  const double row = 130;
  Svg svg(kWidth, 3 * row + 10, "per-sample reprojection RMS and pose corrections",
          "fig-samples");
  const auto& samples = data.record.samples;
  barRow(svg, samples, [](const SampleRecord& s) { return s.rms_px; }, "reprojection RMS", "px", 5, row - 10);
  barRow(svg, samples, [](const SampleRecord& s) { return s.correction_mm; }, "pose correction", "mm",
         5 + row, row - 10);
  barRow(svg, samples, [](const SampleRecord& s) { return s.correction_deg; }, "pose correction", "deg",
         5 + 2 * row, row - 10);
  return svg.str();
}

std::string residuals(const ReportData& data) {
  const double w = std::max(1, data.image_width);
  const double h = std::max(1, data.image_height);
  const double f = kWidth / w;
  Svg svg(kWidth, h * f + 40, "residual vectors over the image", "fig-residuals");
  svg.rect(0, 0, kWidth, h * f, "image-area");
  const std::size_t stride = std::max<std::size_t>(1, (data.residuals.size() + kMaxArrows - 1) /
                                                         kMaxArrows);
  for (std::size_t i = 0; i < data.residuals.size(); i += stride) {
    const figures::Residual& r = data.residuals[i];
    const Eigen::Vector2d tip = r.detected + r.error * data.residual_scale;
    svg.line(r.detected.x() * f, r.detected.y() * f, tip.x() * f, tip.y() * f,
             r.outlier ? "arrow outlier" : "arrow");
  }
  // Scale bar: a round residual near the p95 one, drawn at the arrows' magnification.
  // The smallest round residual (1, 2 or 5 times a power of ten) at least as long as the p95 one.
  const double bar_px = 1 / figures::arrowScale(std::max(data.residual_p95_px, 1e-6), 1);
  const double bar = bar_px * data.residual_scale * f;
  const double y = h * f + 20;
  svg.line(10, y, 10 + bar, y, "scale-bar");
  svg.text(20 + bar, y + 5,
           "= " + num(bar_px, bar_px < 0.1 ? 3 : 2) + " px of residual (arrows drawn " +
               num(data.residual_scale, data.residual_scale < 1 ? 2 : 0) + " x their length)" +
               thinnedText(data.residuals.size(), stride));
  return svg.str();
}

std::string viewDirections(const ReportData& data) {
  double max_tilt = 45;
  for (const auto& v : data.views) max_tilt = std::max(max_tilt, v.tilt_deg);
  max_tilt = std::ceil(max_tilt / 15) * 15;
  const double size = 360;
  const double c = size / 2;
  const double radius = c - 50;
  Svg svg(size, size, "viewing directions of the board", "fig-views");
  for (double ring = 15; ring <= max_tilt; ring += 15) {
    svg.circle(c, c, radius * ring / max_tilt, "grid");
    svg.text(c + 3, c - radius * ring / max_tilt - 2, num(ring, 0) + " deg");
  }
  svg.line(c - radius, c, c + radius, c, "grid");
  svg.line(c, c - radius, c, c + radius, "grid");
  svg.text(c + radius, c + 14, "board x", "end");
  svg.text(c + 3, c + radius + 14, "board y");
  for (const auto& v : data.views) {
    const double r = radius * v.tilt_deg / max_tilt;
    const double a = geometry::degToRad(v.azimuth_deg);
    svg.circle(c + r * std::cos(a), c + r * std::sin(a), 4, v.outlier ? "outlier" : "inlier",
               v.image + ": tilt " + num(v.tilt_deg) +
                   " deg, azimuth " + num(v.azimuth_deg, 0) + " deg");
  }
  return svg.str();
}

std::string depthHistogram(const ReportData& data) {
  const double width = 400;
  const double height = 240;
  const double left = 40, bottom = height - 40, plot_w = width - left - 10, plot_h = bottom - 20;
  Svg svg(width, height, "depth histogram along the camera axis", "fig-depth");
  const auto& h = data.depth;
  int max = 1;
  for (const int n : h.counts) max = std::max(max, n);
  svg.line(left, bottom, left + plot_w, bottom, "axis");
  svg.line(left, bottom, left, bottom - plot_h, "axis");
  svg.text(left - 4, bottom - plot_h + 10, std::to_string(max), "end");
  svg.text(left - 4, bottom, "0", "end");
  const double step = plot_w / static_cast<double>(std::max<std::size_t>(1, h.counts.size()));
  for (std::size_t b = 0; b < h.counts.size(); ++b) {
    const double lo = h.start + h.bin_width * static_cast<double>(b);
    const double bar = plot_h * h.counts[b] / max;
    svg.rect(left + step * static_cast<double>(b) + 1, bottom - bar, step - 2, bar, "inlier",
             num(lo, 0) + " .. " + num(lo + h.bin_width, 0) + " mm: " +
                 std::to_string(h.counts[b]) + " samples");
  }
  if (!h.counts.empty()) {
    svg.text(left, bottom + 16, num(h.start, 0) + " mm");
    svg.text(left + plot_w, bottom + 16,
             num(h.start + h.bin_width * static_cast<double>(h.counts.size()), 0) + " mm", "end");
  }
  svg.text(left + plot_w / 2, bottom + 32, "board centre z in the camera (mm)", "middle");
  return svg.str();
}

std::string coverage(const ReportData& data) {
  const auto& g = data.coverage;
  const double f = kWidth / std::max(1, data.image_width);
  const double height = std::max(1, data.image_height) * f;
  Svg svg(kWidth, height + 24, "image coverage by the detected points", "fig-coverage");
  for (int r = 0; r < g.rows; ++r) {
    for (int c = 0; c < g.columns; ++c) {
      const int n = g.counts[static_cast<std::size_t>(r * g.columns + c)];
      const std::string title = std::to_string(n) + " points";
      const double x = c * g.cell_width_px * f;
      const double y = r * g.cell_height_px * f;
      if (n == 0) {
        svg.rect(x + 1, y + 1, g.cell_width_px * f - 2, g.cell_height_px * f - 2, "empty-cell",
                 title);
      } else {
        svg.rect(x, y, g.cell_width_px * f, g.cell_height_px * f, "cell", title,
                 rampColour(static_cast<double>(n) / std::max(1, g.max_count)));
      }
    }
  }
  svg.text(4, height + 18, num(100 * g.covered_fraction, 0) + " % of the cells hold points; " +
                               "brightest: " + std::to_string(g.max_count) +
                               " points a cell; outlined cells hold none");
  return svg.str();
}

std::string workspaceError(const ReportData& data) {
  const auto& w = data.workspace;
  if (!w.available) {
    Svg svg(kWidth, 60, "predicted pick error over the workspace", "fig-workspace");
    svg.rect(0, 0, kWidth, 60, "panel");
    svg.text(10, 34, w.note);
    return svg.str();
  }
  const double size = 340;
  const auto span = [](const figures::ErrorMap& m) {
    return (m.v_max - m.v_min) / std::max({m.u_max - m.u_min, m.v_max - m.v_min, 1e-9});
  };
  const double maps_height = size * std::max(span(w.maps[0]), span(w.maps[1]));
  const double key_y = 24 + maps_height + 50;
  Svg svg(kWidth, key_y + 50, "predicted pick error over the workspace", "fig-workspace");
  const double lo = std::min(w.maps[0].min_mm, w.maps[1].min_mm);
  const double hi = std::max(w.maps[0].max_mm, w.maps[1].max_mm);
  errorMap(svg, w.maps[0], 20, 24, size, lo, hi);
  errorMap(svg, w.maps[1], 40 + size, 24, size, lo, hi);
  const Eigen::Vector3d& cam = w.camera_origin;
  svg.text(340, key_y + 10, "camera origin at x " + num(cam.x(), 0) + ", y " + num(cam.y(), 0) +
                                ", z " + num(cam.z(), 0) + " mm (base frame)");
  for (int k = 0; k < 20; ++k) {
    svg.rect(20 + k * 15, key_y, 15.5, 12, "cell", "", rampColour(k / 19.0));
  }
  svg.text(20, key_y + 26, num(lo, 3) + " mm");
  svg.text(320, key_y + 26, num(hi, 3) + " mm (1 sigma)", "end");
  return svg.str();
}

}  // namespace pickcell::calibration::report_svg
