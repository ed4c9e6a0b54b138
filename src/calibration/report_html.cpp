// The report page: index.html's text (report_html.hpp). The directory and the overlays are
// written in report_directory.cpp.
#include "calibration/report_html.hpp"

#include <cmath>
#include <cstdio>

#include "calibration/dataset.hpp"
#include "calibration/report_svg.hpp"

namespace pickcell::calibration::report_html {
namespace {

using figures::ReportData;
using report_svg::escape;

std::string num(double value, int decimals) {
  if (!std::isfinite(value)) return "-";
  char text[48];
  std::snprintf(text, sizeof text, "%.*f", decimals, value);
  return text;
}

// Colours: inliers blue, outliers red, rejected grey; the heat maps carry their own fill.
constexpr const char* kStyle = R"(
body{font-family:system-ui,sans-serif;margin:0 auto;max-width:60rem;padding:0.5rem 1rem;
color:#222;line-height:1.4}
h1{font-size:1.4rem}h2{font-size:1.15rem;margin-top:2rem;border-bottom:1px solid #ccc}
table{border-collapse:collapse;font-size:0.9rem}td,th{padding:0.15rem 0.6rem;text-align:left}
td.n{text-align:right;font-variant-numeric:tabular-nums}
tr.outlier td{color:#b01515}tr.rejected td{color:#777}
.verdict{padding:0.6rem 1rem;border-radius:0.4rem;font-weight:bold}
.verdict.ok{background:#dff3df}.verdict.bad{background:#fbe0e0}
svg.figure{width:100%;height:auto;display:block;margin:0.5rem 0;font-size:12px}
svg .axis{stroke:#444;stroke-width:1}svg .grid{stroke:#bbb;fill:none;stroke-width:0.7}
svg .inlier{fill:#2c6fbb;stroke:none}svg .outlier{fill:#d62728;stroke:none}
svg .rejected{fill:#999}svg .arrow{stroke:#2c6fbb;stroke-width:0.8}
svg .arrow.outlier{stroke:#d62728}svg .image-area{fill:#f4f4f4;stroke:#888}
svg .scale-bar{stroke:#000;stroke-width:3}svg .cell{stroke:none}
svg .empty-cell{fill:#fff;stroke:#d62728;stroke-width:1}svg .panel{fill:#f4f4f4}
.pair{display:flex;flex-wrap:wrap;gap:1rem}.pair>div{flex:1 1 18rem}
figure{margin:0.5rem 0}img.overlay{max-width:100%;height:auto;border:1px solid #888}
.missing{color:#b01515}
)";

// Marks each image with its natural size and each figure with its drawn element count, and
// says so on the page when an image did not load (what a reader and the browser test see).
constexpr const char* kScript = R"(
window.addEventListener('load', function () {
  document.querySelectorAll('img').forEach(function (img) {
    img.dataset.naturalWidth = img.naturalWidth;
    img.dataset.naturalHeight = img.naturalHeight;
    if (!img.naturalWidth) {
      var note = document.createElement('p');
      note.className = 'missing';
      note.textContent = 'image ' + img.getAttribute('src') + ' did not load';
      img.after(note);
    }
  });
  document.querySelectorAll('svg.figure').forEach(function (svg) {
    svg.dataset.drawn = svg.querySelectorAll('line,rect,circle,path,text').length;
  });
  document.body.dataset.checked = '1';
});
)";

std::string provenanceRows(const ReportData& d) {
  const Provenance& p = d.record.provenance;
  const auto known = [](const std::string& v) { return v.empty() ? std::string("unknown") : v; };
  return "<tr><th>created</th><td id=\"created\">" + escape(known(p.created)) + "</td></tr>\n" +
         "<tr><th>pickcell</th><td>" + escape(known(p.pickcell_version)) + "</td></tr>\n" +
         "<tr><th>host</th><td>" + escape(known(p.host)) + "</td></tr>\n" +
         "<tr><th>dataset</th><td>" + escape(d.dataset) + "</td></tr>\n" +
         "<tr><th>dataset hash</th><td>" + escape(known(p.dataset_hash)) + "</td></tr>\n";
}

std::string summaryTable(const ReportData& d) {
  const CalibrationRecord& r = d.record;
  const Judgement& j = d.judgement;
  std::string out = "<table>\n" + provenanceRows(d);
  out += "<tr><th>mount</th><td>" + std::string(mountName(r.mount)) + ", intrinsics " +
         std::string(intrinsicsModeName(r.intrinsics_mode)) + "</td></tr>\n";
  out += "<tr><th>samples</th><td>" + std::to_string(r.total) + " total, " +
         std::to_string(r.detected) + " detected, " + std::to_string(r.used) + " used, " +
         std::to_string(r.outliers) + " outliers</td></tr>\n";
  out += "<tr><th>reprojection</th><td>" + num(r.rms_px, 3) + " px RMS</td></tr>\n";
  out += "<tr><th>" + std::string(cameraKey(r.mount)) + " 1 sigma</th><td>" +
         num(j.sigma_mm, 3) + " mm, " + num(j.sigma_deg, 4) +
         " deg (largest axis)</td></tr>\n";
  out += "<tr><th>predicted pick error</th><td>" + num(j.predicted_error_mm, 3) +
         " mm (1 sigma, worst point of the workspace box)</td></tr>\n";
  out += "<tr><th>pose spread</th><td>rotation " + num(j.rotation_spread_deg, 1) +
         " deg, depth " + num(100 * j.depth_spread_ratio, 0) + " % of the distance</td></tr>\n";
  return out + "</table>\n";
}

std::string verdictSection(const ReportData& d) {
  const bool ok = d.judgement.verdict == Verdict::kOk;
  std::string out = "<h2 id=\"verdict-heading\">Verdict and what to do</h2>\n";
  out += "<p class=\"verdict " + std::string(ok ? "ok" : "bad") + "\" id=\"verdict\">" +
         std::string(verdictName(d.judgement.verdict)) + "</p>\n";
  out += "<p>" + escape(d.judgement.reason) + "</p>\n<ul id=\"advice\">\n";
  for (const std::string& a : d.advice) out += "<li>" + escape(a) + "</li>\n";
  return out + "</ul>\n";
}

std::string sampleTable(const ReportData& d) {
  std::string out =
      "<table id=\"samples\">\n<tr><th>image</th><th>status</th><th>RMS px</th><th>max px</th>"
      "<th>corr mm</th><th>corr deg</th><th>sigma</th><th>note</th></tr>\n";
  for (const SampleRecord& s : d.record.samples) {
    const std::string status(sampleStatusName(s.status));
    out += "<tr class=\"" + status + "\"><td>" + escape(s.image) + "</td><td>" + status + "</td>";
    if (s.status == SampleStatus::kRejected) {
      out += "<td colspan=\"5\"></td>";
    } else {
      for (const auto& [value, decimals] :
           {std::pair{s.rms_px, 3}, {s.max_px, 3}, {s.correction_mm, 3},
            {s.correction_deg, 4}, {s.error_sigma, 2}}) {
        out += "<td class=\"n\">" + num(value, decimals) + "</td>";
      }
    }
    out += "<td>" + escape(s.reason) + "</td></tr>\n";
  }
  return out + "</table>\n";
}

std::string worstSection(const ReportData& d, const std::vector<OverlayFile>& overlays) {
  std::string out =
      "<h2>Worst samples</h2>\n<p>Each image with the detected points (yellow rings), the "
      "target reprojected at the solution (magenta crosses) and its axes (x red, y green, z "
      "blue). Crosses off their rings show where the solution disagrees with the image.</p>\n";
  for (std::size_t i = 0; i < d.worst.size(); ++i) {
    const figures::WorstSample& w = d.worst[i];
    out += "<figure>\n";
    if (i < overlays.size() && !overlays[i].png.empty()) {
      out += "<img class=\"overlay\" src=\"" + escape(overlays[i].name) + "\" alt=\"" +
             escape(w.image) + "\">\n";
    } else {
      const std::string why = i < overlays.size() ? overlays[i].problem : "not drawn";
      out += "<p class=\"missing\">" + escape(w.image) + ": " + escape(why) + "</p>\n";
    }
    out += "<figcaption>" + escape(w.image) + ": " + escape(w.why) + "</figcaption>\n</figure>\n";
  }
  if (d.worst.empty()) out += "<p>No sample was used.</p>\n";
  return out;
}

std::string figureSections(const ReportData& d) {
  std::string out;
  out += "<h2>Per-sample errors</h2>\n<p>Per sample in dataset order: the reprojection RMS at "
         "the solution, and how far the solver had to move the recorded robot pose (mm, deg). "
         "Outliers are red, images without the target grey dots. One sample far above the rest "
         "is a bad robot pose or a bad image: see the worst samples below.</p>\n" +
         report_svg::sampleErrors(d);
  out += "<h2>Residuals over the image</h2>\n<p>Each detected point's residual (detected minus "
         "reprojected), drawn from the point and magnified as the scale bar says. Random "
         "directions are noise; arrows that line up or grow towards the edges mean the lens "
         "model does not fit (distortion) or the board is not flat.</p>\n" +
         report_svg::residuals(d);
  out += "<h2>Pose coverage</h2>\n<div class=\"pair\"><div><p>Viewing directions: where the "
         "camera was seen from the board (distance from the centre: tilt; angle: direction). "
         "Points spread over several rings and all around give a well-conditioned solve; a "
         "cluster at the centre means too little tilt.</p>\n" +
         report_svg::viewDirections(d) +
         "</div><div><p>Depth of the board centre along the camera axis. A narrow histogram "
         "leaves the depth (and the focal length) weakly determined: spread the poses in "
         "depth.</p>\n" +
         report_svg::depthHistogram(d) + "</div></div>\n";
  out += "<p>Image coverage: how many detected points fell in each image cell. Outlined cells "
         "hold none; the lens model is extrapolated there.</p>\n" + report_svg::coverage(d);
  out += "<h2>Predicted pick error over the workspace</h2>\n<p>" + escape(d.workspace.note) +
         ". The error grows with the distance from the camera (its rotation uncertainty times "
         "the lever arm); picks should stay where it is small.</p>\n" +
         report_svg::workspaceError(d);
  return out;
}

}  // namespace

std::string pageHtml(const ReportData& d, const std::vector<OverlayFile>& overlays) {
  std::string out =
      "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
      "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n"
      "<meta name=\"generator\" content=\"pickcell calibration report\">\n"
      "<title>pickcell calibration report</title>\n<style>" +
      std::string(kStyle) + "</style>\n<script>" + kScript + "</script>\n</head>\n<body>\n";
  out += "<h1>Calibration report</h1>\n" + summaryTable(d) + verdictSection(d);
  out += figureSections(d) + worstSection(d, overlays);
  out += "<h2>All samples</h2>\n" + sampleTable(d) + "</body>\n</html>\n";
  return out;
}

}  // namespace pickcell::calibration::report_html
