// The report directory on disk (report_html.hpp): the overlays, the atomic write, the swaps the
// daemon makes on accept and rollback.

#include <exception>
#include <fstream>

#include <opencv2/imgproc.hpp>

#include "calibration/report_html.hpp"
#include "io/atomic_file.hpp"
#include "io/errors.hpp"
#include "io/output_directory.hpp"
#include "vision/image_io.hpp"
#include "vision/overlay.hpp"

namespace pickcell::calibration::report_html {
namespace {

namespace fs = std::filesystem;

// Overlays wider than this are scaled down: the page stays small and a phone shows them whole.
constexpr int kMaxOverlayWidth = 960;
constexpr const char* kGeneratorMark = "<meta name=\"generator\" content=\"pickcell calibration";

fs::path cleanPath(const fs::path& directory) {
  const fs::path absolute = fs::absolute(directory).lexically_normal();
  return absolute.has_filename() ? absolute : absolute.parent_path();
}

OverlayFile drawOne(const figures::ReportData& data, const figures::WorstSample& w,
                    std::size_t index) {
  OverlayFile file;
  file.name = "worst-" + std::to_string(index + 1) + ".png";
  vision::FrameView view;
  view.detected_points = w.detected;
  view.camera_T_target = w.camera_T_target;
  view.camera = data.camera;
  view.object_points = data.object_points;
  view.axis_length_mm = data.axis_length_mm;
  vision::OverlayText text;
  text.result = w.image;
  text.facts = w.why;
  text.success = !w.outlier;  // the band: green for an inlier, red (the outliers' colour) else
  try {
    view.image = vision::loadGrayImage(w.path);
    cv::Mat overlay = vision::drawOverlay(view, text);
    if (overlay.cols > kMaxOverlayWidth) {
      cv::Mat small;
      const double f = static_cast<double>(kMaxOverlayWidth) / overlay.cols;
      cv::resize(overlay, small, cv::Size(), f, f, cv::INTER_AREA);
      overlay = small;
    }
    file.png = vision::encodePng(overlay, vision::PngEffort::kSmall);
    if (file.png.empty()) file.problem = "PNG encoding failed";
  } catch (const std::exception& e) {
    file.problem = std::string("the overlay could not be drawn: ") + e.what();
  }
  return file;
}

void writeFiles(const fs::path& directory, const figures::ReportData& data) {
  const std::vector<OverlayFile> overlays = drawOverlays(data);
  for (const OverlayFile& o : overlays) {
    if (!o.png.empty()) io::writeFileAtomically(directory / o.name, o.png);
  }
  io::writeFileAtomically(directory / kIndexFile, pageHtml(data, overlays));
}

}  // namespace

std::vector<OverlayFile> drawOverlays(const figures::ReportData& data) {
  std::vector<OverlayFile> files;
  for (std::size_t i = 0; i < data.worst.size(); ++i) {
    files.push_back(drawOne(data, data.worst[i], i));
  }
  return files;
}

bool isReportDirectory(const fs::path& directory) {
  std::ifstream in(directory / kIndexFile);
  if (!in) return false;
  std::string head(2048, '\0');
  in.read(head.data(), static_cast<std::streamsize>(head.size()));
  head.resize(static_cast<std::size_t>(in.gcount()));
  return head.find(kGeneratorMark) != std::string::npos;
}

void checkReportTarget(const fs::path& directory) {
  const fs::path target = cleanPath(directory);
  std::error_code ec;
  if (!fs::is_directory(target.parent_path(), ec)) {
    throw InputError(
        directory.string(), 0, "",
        "cannot be written: directory '" + target.parent_path().string() + "' does not exist");
  }
  if (!fs::exists(target, ec)) return;
  if (!fs::is_directory(target, ec)) {
    throw InputError(directory.string(), 0, "", "cannot be written: it is not a directory");
  }
  if (fs::is_empty(target, ec) || isReportDirectory(target)) return;
  throw InputError(directory.string(), 0, "",
                   "is a directory that holds other files, not a pickcell report; give a new or "
                   "empty directory (a report replaces the directory as a whole)");
}

void writeReport(const fs::path& directory, const figures::ReportData& data) {
  checkReportTarget(directory);
  // Built beside it and exchanged in one rename: a browser or a crash sees one whole report.
  io::replaceDirectory(cleanPath(directory),
                       [&](const fs::path& temporary) { writeFiles(temporary, data); });
}

}  // namespace pickcell::calibration::report_html
