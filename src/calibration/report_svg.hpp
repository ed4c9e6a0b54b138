// The calibration report's figures as inline SVG elements (report_html.hpp puts them on the page).
// Pure text: no files. Each function returns one complete <svg> element with a viewBox (it
// scales to the page width), a <title> per mark where a value is worth hovering over, and CSS
// classes the page's style sheet colours (inlier, outlier, rejected, axis, grid, ...).
#pragma once

#include <string>
#include <string_view>

#include "calibration/report_figures.hpp"

namespace pickcell::calibration::report_svg {

/// Text made safe inside HTML/SVG text and attribute values (& < > " ').
std::string escape(std::string_view text);

/// Per sample: reprojection RMS (px), pose correction (mm) and (deg), bars; outliers red,
/// rejected samples a grey cross at the baseline.
std::string sampleErrors(const figures::ReportData& data);

/// The image area with every inlier's and outlier's residual vector drawn from its detected
/// point, data.residual_scale times its length, and a scale bar.
std::string residuals(const figures::ReportData& data);

/// Viewing directions: tilt (radius) and azimuth of the camera seen from the board.
std::string viewDirections(const figures::ReportData& data);

/// Histogram of the board centre's depth along the camera axis (mm).
std::string depthHistogram(const figures::ReportData& data);

/// The image cells shaded by how many inlier points fell in them; empty cells outlined.
std::string coverage(const figures::ReportData& data);

/// The predicted 1-sigma pick error on the workspace's two middle planes, with a colour key;
/// a text panel when it is not available.
std::string workspaceError(const figures::ReportData& data);

}  // namespace pickcell::calibration::report_svg
