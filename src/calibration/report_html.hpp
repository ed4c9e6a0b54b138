// The calibration report as a directory a browser opens: index.html with the figures as inline
// SVG (report_svg.hpp) and the worst samples as PNG overlays beside it. No JavaScript build step
// and nothing from outside: one style sheet and a few lines of script in the page itself.
//
// Writing is atomic as a directory: the files go to a temporary directory beside the target
// (each written with io::writeFileAtomically), which is then renamed into place; an existing
// report is exchanged for the new one in one rename (renameat2 RENAME_EXCHANGE) and removed.
// A reader sees the old report or the new one, whole; a crash leaves one of them and at most a
// hidden temporary directory, which the next write removes.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "calibration/report_figures.hpp"

namespace pickcell::calibration::report_html {

/// The name of the page in a report directory.
constexpr const char* kIndexFile = "index.html";

/// One overlay image of a worst sample: its file name in the directory ("worst-1.png") and its
/// PNG bytes; empty bytes when the image could not be read (`problem` says why).
struct OverlayFile {
  std::string name;
  std::string png;
  std::string problem;
};

/// The page. `overlays` are data.worst's, in order (missing ones are said so on the page).
std::string pageHtml(const figures::ReportData& data, const std::vector<OverlayFile>& overlays);

/// The worst samples' overlays: each image read again (vision::loadGrayImage), drawn with its
/// detected points, the reprojected target at the solution and its axes (vision::drawOverlay),
/// scaled down to at most 960 px wide and encoded as PNG. An image that cannot be read gives an
/// OverlayFile with a problem, never an exception.
std::vector<OverlayFile> drawOverlays(const figures::ReportData& data);

/// Throws pickcell::InputError naming `directory` when a report cannot be written there: its
/// parent is not a directory, or it exists and is neither empty nor a pickcell report (so a
/// mistyped path never replaces someone's files). Call before the long part.
void checkReportTarget(const std::filesystem::path& directory);

/// Writes the report for `data` to `directory` (drawOverlays, pageHtml) atomically, replacing a
/// previous report there. Throws pickcell::InputError naming the path when it cannot be
/// written; then `directory` is as it was.
void writeReport(const std::filesystem::path& directory, const figures::ReportData& data);

/// Whether `directory` holds a report pickcell wrote (its index.html says so).
bool isReportDirectory(const std::filesystem::path& directory);

}  // namespace pickcell::calibration::report_html
