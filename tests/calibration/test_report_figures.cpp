// The calibration report's numbers (report_figures) and its directory (report_html): the
// helpers on known input, then one real solve of a rendered synthetic cell whose residuals must
// reproduce the solver's own per-sample RMS, whose planted outliers must be the worst samples,
// and whose report directory must be written whole, replaced whole and never over other files.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include <opencv2/imgcodecs.hpp>

#include "calibration/calibration_file.hpp"
#include "calibration/report_figures.hpp"
#include "calibration/report_html.hpp"
#include "calibration/report_svg.hpp"
#include "io/errors.hpp"
#include "sim/synth_cell.hpp"
#include "support/temp_dir.hpp"

namespace pickcell::calibration {
namespace {

namespace fs = std::filesystem;
using pickcell::testing::TempDir;

TEST(ReportFigures, ArrowScaleIsARoundNumberAtMostTheTarget) {
  EXPECT_DOUBLE_EQ(figures::arrowScale(0.012, 58), 2000);  // 4833 wanted
  EXPECT_DOUBLE_EQ(figures::arrowScale(0.5, 40), 50);       // 80 wanted
  EXPECT_DOUBLE_EQ(figures::arrowScale(2, 10), 5);
  EXPECT_DOUBLE_EQ(figures::arrowScale(0, 10), 1);  // no residuals: drawn as they are
}

TEST(ReportFigures, HistogramBinsEveryValueInRoundBins) {
  const figures::Histogram h = figures::histogram({850, 900, 1149, 1000}, 10);
  EXPECT_DOUBLE_EQ(h.bin_width, 50);  // 29.9 rounded up to 50
  EXPECT_DOUBLE_EQ(h.start, 850);
  ASSERT_EQ(h.counts.size(), 6u);
  EXPECT_EQ(h.counts[0], 1);
  EXPECT_EQ(h.counts[1], 1);
  EXPECT_EQ(h.counts[3], 1);
  EXPECT_EQ(h.counts[5], 1);
  EXPECT_TRUE(figures::histogram({}, 10).counts.empty());
}

TEST(ReportFigures, CoverageCountsInlierPointsPerCell) {
  std::vector<figures::Residual> points(4);
  points[0].detected = {1, 1};
  points[1].detected = {99, 49};
  points[2].detected = {2, 3};
  points[3].detected = {60, 10};
  points[3].outlier = true;  // not counted
  const figures::CoverageGrid g = figures::coverageGrid(points, 100, 50, 4, 2);
  ASSERT_EQ(g.counts.size(), 8u);
  EXPECT_EQ(g.counts[0], 2);
  EXPECT_EQ(g.counts[7], 1);
  EXPECT_EQ(g.max_count, 2);
  EXPECT_DOUBLE_EQ(g.covered_fraction, 2.0 / 8.0);
}

// One rendered cell solved once for the tests below (20 views at 640 x 480, 3 planted outliers).
struct Solved {
  TempDir dir{"pickcell-report"};
  Dataset dataset;
  DatasetSolve solve;
  Judgement judgement;
  std::vector<int> planted;
};

const Solved& solved() {
  static const Solved* s = [] {
    auto* out = new Solved;
    sim::SceneConfig config;
    config.calibration_samples = 20;
    config.validation_samples = 1;
    sim::setImageSize(config, 640, 480);
    const sim::SyntheticCell cell = sim::generateCell(config);
    sim::writeDataset(cell, out->dir.path(), {2});
    out->planted = cell.outlier_indices;
    out->dataset = loadDataset(out->dir / "calibration");
    out->solve = solveDataset(out->dataset, defaultIntrinsicsMode(out->dataset), 2);
    const auto box = figures::boardBox(out->solve.result, out->solve.samples,
                                       vision::objectPoints(out->dataset.target));
    out->judgement = judge(out->solve.result, out->solve.samples, {}, box->min, box->max);
    return out;
  }();
  return *s;
}

TEST(ReportFigures, ResidualsReproduceTheSolversPerSampleRms) {
  const Solved& s = solved();
  ASSERT_EQ(s.solve.result.status, Status::kSuccess) << s.solve.result.message;
  const figures::ReportData data = figures::buildReportData(s.dataset, s.solve, s.judgement, {});
  std::vector<double> sum(s.solve.samples.size(), 0);
  std::vector<int> count(s.solve.samples.size(), 0);
  for (const figures::Residual& r : data.residuals) {
    sum[static_cast<std::size_t>(r.sample)] += r.error.squaredNorm();
    ++count[static_cast<std::size_t>(r.sample)];
  }
  int checked = 0;
  for (std::size_t i = 0; i < s.solve.samples.size(); ++i) {
    const SampleReport& report = s.solve.result.samples[i];
    if (!report.used || report.outlier) continue;
    ASSERT_GT(count[i], 0);
    EXPECT_NEAR(std::sqrt(sum[i] / count[i]), report.rms_px, 1e-6 + 1e-3 * report.rms_px) << i;
    ++checked;
  }
  EXPECT_GE(checked, 15);
  EXPECT_GT(data.residual_scale, 1);  // sub-pixel residuals are magnified
}

TEST(ReportFigures, PlantedOutliersAreTheWorstSamplesAndCoverageAddsUp) {
  const Solved& s = solved();
  const figures::ReportData data = figures::buildReportData(s.dataset, s.solve, s.judgement, {});
  ASSERT_EQ(data.worst.size(), static_cast<std::size_t>(figures::kWorstSamples));
  std::vector<int> worst_entries;
  for (std::size_t k = 0; k < s.planted.size(); ++k) {
    worst_entries.push_back(s.solve.index[static_cast<std::size_t>(data.worst[k].sample)]);
  }
  std::sort(worst_entries.begin(), worst_entries.end());
  EXPECT_EQ(worst_entries, s.planted);
  int inliers = 0, inlier_points = 0;
  for (const figures::Residual& r : data.residuals) inlier_points += r.outlier ? 0 : 1;
  for (const auto& v : data.views) inliers += v.outlier ? 0 : 1;
  EXPECT_EQ(inliers, s.solve.result.samples_used);  // used: the inliers
  int depth_count = 0;
  for (const int n : data.depth.counts) depth_count += n;
  EXPECT_EQ(depth_count, inliers);
  int covered = 0;
  for (const int n : data.coverage.counts) covered += n;
  EXPECT_EQ(covered, inlier_points);
  for (const auto& v : data.views) EXPECT_LE(v.tilt_deg, 60) << v.image;  // sim: <= 35 + view
}

TEST(ReportFigures, WorkspaceMapIsThePredictedErrorAtEachPoint) {
  const Solved& s = solved();
  const figures::WorkspaceBox box{{400, -50, 200}, {800, 250, 400}, "a test box"};
  const figures::ReportData data = figures::buildReportData(s.dataset, s.solve, s.judgement, box);
  ASSERT_TRUE(data.workspace.available) << data.workspace.note;
  const figures::ErrorMap& top = data.workspace.maps[0];
  EXPECT_DOUBLE_EQ(top.at_mm, 300);
  ASSERT_EQ(top.sigma_mm.size(), static_cast<std::size_t>(top.columns * top.rows));
  const Eigen::Vector3d first(400 + 0.5 * 400 / top.columns, -50 + 0.5 * 300 / top.rows, 300);
  EXPECT_DOUBLE_EQ(top.sigma_mm[0],
                   predictedPickErrorMm(s.solve.result.camera_covariance,
                                        s.solve.result.robot_T_camera, first, first));
  EXPECT_GT(top.max_mm, top.min_mm);
  EXPECT_LE(top.max_mm, s.judgement.sigma_mm * 10);
}

std::size_t countOf(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (auto at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

TEST(ReportHtml, WritesTheWholeDirectoryAndReplacesOnlyAReport) {
  const Solved& s = solved();
  const figures::ReportData data = figures::buildReportData(s.dataset, s.solve, s.judgement, {});
  TempDir out("pickcell-report-out");
  const fs::path dir = out / "report";
  report_html::writeReport(dir, data);
  std::ifstream in(dir / "index.html");
  std::ostringstream text;
  text << in.rdbuf();
  const std::string html = text.str();
  EXPECT_EQ(countOf(html, "<svg "), 6u);
  for (const char* id : {"fig-samples", "fig-residuals", "fig-views", "fig-depth", "fig-coverage",
                         "fig-workspace"}) {
    EXPECT_NE(html.find(std::string("id=\"") + id + "\""), std::string::npos) << id;
  }
  EXPECT_EQ(html.find("http"), std::string::npos);  // nothing from outside (no xmlns in HTML)
  int inlier_overlays = 0;
  for (int k = 1; k <= figures::kWorstSamples; ++k) {
    const cv::Mat png = cv::imread((dir / ("worst-" + std::to_string(k) + ".png")).string());
    ASSERT_EQ(png.cols, 640) << k;
    // The band's corner (BGR): red only under an outlier, green under an inlier.
    const cv::Vec3b band = png.at<cv::Vec3b>(png.rows - 1, 0);
    const figures::WorstSample& worst = data.worst[static_cast<std::size_t>(k - 1)];
    const bool outlier = worst.outlier;
    EXPECT_EQ(outlier, s.solve.result.samples[static_cast<std::size_t>(worst.sample)].outlier);
    EXPECT_EQ(band[2] > band[1], outlier) << k << ": band " << band;
    inlier_overlays += outlier ? 0 : 1;
  }
  EXPECT_EQ(inlier_overlays, figures::kWorstSamples - static_cast<int>(s.planted.size()));
  // Again over it: replaced whole, no temporary left beside it.
  report_html::writeReport(dir, data);
  int entries = 0;
  for (const auto& e : fs::directory_iterator(out.path())) entries += e.is_directory() ? 1 : 0;
  EXPECT_EQ(entries, 1);
  // A directory of someone else's files is never replaced.
  out.write("other/notes.txt", "mine");
  EXPECT_THROW(report_html::writeReport(out / "other", data), InputError);
  EXPECT_TRUE(fs::exists(out / "other" / "notes.txt"));
  EXPECT_THROW(report_html::checkReportTarget(out / "missing" / "report"), InputError);
}

TEST(ReportSvg, ThinnedResidualsSayHowManyAreDrawn) {
  figures::ReportData data;
  data.image_width = 640;
  data.image_height = 480;
  data.residual_scale = 100;
  data.residuals.resize(6000);  // kMaxArrows: all drawn
  EXPECT_EQ(report_svg::residuals(data).find("one point in"), std::string::npos);
  EXPECT_EQ(countOf(report_svg::residuals(data), "class=\"arrow\""), 6000u);
  data.residuals.resize(6001);  // beyond kMaxArrows (6000): every second one
  std::string svg = report_svg::residuals(data);
  EXPECT_NE(svg.find("; one point in 2 drawn (3001 of 6001)"), std::string::npos) << svg;
  data.residuals.resize(12001);
  svg = report_svg::residuals(data);
  EXPECT_NE(svg.find("; one point in 3 drawn (4001 of 12001)"), std::string::npos);
  EXPECT_EQ(svg.find("th point"), std::string::npos);
  EXPECT_EQ(countOf(svg, "class=\"arrow\""), 4001u);
}

TEST(CalibrationFileProvenance, RoundTripsAndOldFilesLoadWithoutIt) {
  const Solved& s = solved();
  CalibrationRecord record = s.solve.record;
  record.provenance = provenanceNow(s.dataset);
  EXPECT_EQ(record.provenance.created.size(), 20u) << record.provenance.created;
  EXPECT_EQ(record.provenance.created.back(), 'Z');
  EXPECT_EQ(record.provenance.dataset_hash.rfind("fnv1a64:", 0), 0u);
  EXPECT_EQ(record.provenance.dataset_hash, datasetHash(s.dataset));  // the same dataset
  TempDir t;
  writeCalibrationFile(t / "cal.yaml", record);
  const CalibrationRecord back = readCalibrationFile(t / "cal.yaml");
  EXPECT_EQ(back.provenance.created, record.provenance.created);
  EXPECT_EQ(back.provenance.pickcell_version, std::string(pickcellVersion()));
  EXPECT_EQ(back.provenance.host, record.provenance.host);
  EXPECT_EQ(back.provenance.dataset_hash, record.provenance.dataset_hash);
  // A file from before: the same without the keys.
  CalibrationRecord old = s.solve.record;
  old.provenance = {};
  writeCalibrationFile(t / "old.yaml", old);
  const CalibrationRecord old_back = readCalibrationFile(t / "old.yaml");
  EXPECT_TRUE(old_back.provenance.created.empty());
  EXPECT_NE(provenanceText(old_back.provenance).find("unknown"), std::string::npos);
  // Another pose: another hash.
  Dataset changed = s.dataset;
  changed.entries[0].base_T_flange.translation().x() += 0.001;
  EXPECT_NE(datasetHash(changed), record.provenance.dataset_hash);
}

}  // namespace
}  // namespace pickcell::calibration
