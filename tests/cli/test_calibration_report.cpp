// pickcell calibrate --report through the real binary on a rendered synthetic cell, and the
// page it wrote loaded in headless Chromium (Debian's `chromium`): no console error, every SVG
// figure drew elements, every overlay image loaded with a size. Skipped only when chromium is
// not installed (the directory checks run regardless).
#include <gtest/gtest.h>

#include <regex>
#include <string>

#include "sim/synth_cell.hpp"
#include "support/headless_chromium.hpp"
#include "support/run_pickcell.hpp"
#include "support/temp_dir.hpp"

namespace pickcell::cli {
namespace {

namespace fs = std::filesystem;
using pickcell::testing::RunResult;
using pickcell::testing::runPickcell;
using pickcell::testing::TempDir;

TEST(CalibrationReport, CalibrateWritesAReportChromiumRendersWhole) {
  TempDir dir("pickcell-report-cli");
  sim::SceneConfig config;
  config.calibration_samples = 20;
  config.validation_samples = 1;
  sim::setImageSize(config, 640, 480);
  sim::writeDataset(sim::generateCell(config), dir.path(), {2});
  const fs::path report = dir / "report";
  const RunResult cal = runPickcell({"calibrate", (dir / "calibration").string(), "--report",
                                     report.string()});
  ASSERT_EQ(cal.exit_code, 0) << cal.err;
  EXPECT_NE(cal.err.find("report written to " + report.string()), std::string::npos) << cal.err;
  EXPECT_NE(cal.out.find("created 20"), std::string::npos) << cal.out;  // the provenance line
  ASSERT_TRUE(fs::exists(report / "index.html"));

  // A directory of other files is refused before the long part, and kept.
  dir.write("notes/mine.txt", "keep");
  const RunResult refused = runPickcell({"calibrate", (dir / "calibration").string(),
                                         "--report", (dir / "notes").string()});
  EXPECT_EQ(refused.exit_code, 2) << refused.err;
  EXPECT_NE(refused.err.find("not a pickcell report"), std::string::npos) << refused.err;
  EXPECT_TRUE(fs::exists(dir / "notes" / "mine.txt"));

  const auto chromium = pickcell::testing::findChromium();
  if (!chromium) GTEST_SKIP() << pickcell::testing::kNoChromium;
  const pickcell::testing::PageLoad page = pickcell::testing::loadPage(
      *chromium, "file://" + (report / "index.html").string(), "calibration-report",
      {1000, 1400, 2000});
  ASSERT_FALSE(page.timed_out);
  ASSERT_EQ(page.exit_code, 0) << page.log;
  ASSERT_NE(page.dom.find("data-checked=\"1\""), std::string::npos) << page.dom.substr(0, 1500);
  // Console messages are logged as "CONSOLE(line)"; errors and failed loads would show there.
  EXPECT_EQ(page.log.find("CONSOLE"), std::string::npos) << page.log;
  EXPECT_EQ(page.dom.find("class=\"missing\""), std::string::npos);
  const std::regex figure("<svg class=\"figure\" id=\"([a-z-]+)\"[^>]*data-drawn=\"([0-9]+)\"");
  int figures = 0;
  for (auto it = std::sregex_iterator(page.dom.begin(), page.dom.end(), figure);
       it != std::sregex_iterator(); ++it, ++figures) {
    EXPECT_GT(std::stoi((*it)[2].str()), 3) << (*it)[1].str();
  }
  EXPECT_EQ(figures, 6);
  const std::regex image("<img class=\"overlay\"[^>]*data-natural-width=\"([0-9]+)\"");
  int images = 0;
  for (auto it = std::sregex_iterator(page.dom.begin(), page.dom.end(), image);
       it != std::sregex_iterator(); ++it, ++images) {
    EXPECT_EQ((*it)[1].str(), "640");
  }
  EXPECT_EQ(images, 4);
}

}  // namespace
}  // namespace pickcell::cli
