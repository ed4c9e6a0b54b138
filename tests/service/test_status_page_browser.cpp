// The status page in a real browser: headless Chromium (Debian's `chromium`) loads "/" from a
// status server fed with a fixed snapshot and real PNG records, runs the page's script, and the
// DOM it rendered is checked (state, counts, the image loaded at its natural size). The
// screenshot, at a phone's width, is kept under the build directory as a test artefact. Skipped
// only when chromium is not installed. (tests/integration/test_records.cpp does the same
// against the real daemon after real picks.)
#include <gtest/gtest.h>

#include <iostream>
#include <regex>
#include <string>

#include <opencv2/imgcodecs.hpp>

#include "status_fixture.hpp"
#include "support/headless_chromium.hpp"

namespace pickcell::service {
namespace {

using pickcell::testing::elementText;
using pickcell::testing::startTag;

TEST(StatusPageBrowser, ChromiumRendersTheSnapshot) {
  const auto chromium = pickcell::testing::findChromium();
  if (!chromium) GTEST_SKIP() << pickcell::testing::kNoChromium;
  testing::StatusFixture f;
  auto& server = f.start();
  const std::string url = "http://127.0.0.1:" + std::to_string(server.port()) + "/";
  const pickcell::testing::PageLoad page =
      pickcell::testing::loadPage(*chromium, url, "status-page");
  const std::string& dom = page.dom;
  ASSERT_FALSE(page.timed_out) << "chromium did not finish; see " << page.screenshot;
  ASSERT_EQ(page.exit_code, 0) << page.log;

  // The script ran and rendered what /status.json said.
  std::smatch updates;
  ASSERT_TRUE(std::regex_search(dom, updates, std::regex("<body[^>]*data-updates=\"([0-9]+)\"")))
      << dom.substr(0, 2000);
  EXPECT_GE(std::stoi(updates[1].str()), 1);
  EXPECT_NE(dom.find("data-online=\"1\""), std::string::npos);
  EXPECT_EQ(elementText(dom, "state"), "fault");
  EXPECT_NE(startTag(dom, "state").find("class=\"fault\""), std::string::npos);
  EXPECT_EQ(elementText(dom, "fault"), "camera_fault");
  EXPECT_EQ(elementText(dom, "fault-reason"), "grab timed out after 2000 ms");
  EXPECT_NE(dom.find("data-result=\"success\" data-count=\"7\""), std::string::npos);
  EXPECT_NE(dom.find("data-result=\"target_not_found\" data-count=\"1\""), std::string::npos);
  EXPECT_NE(dom.find("data-result=\"camera_fault\" data-count=\"1\""), std::string::npos);
  EXPECT_EQ(elementText(dom, "cycles"), "9");
  EXPECT_EQ(elementText(dom, "p50"), "35.0 ms");
  EXPECT_EQ(elementText(dom, "p99"), "2000.0 ms");
  EXPECT_EQ(elementText(dom, "modbus-clients"), "2");
  EXPECT_EQ(elementText(dom, "records-dropped"), "3");
  EXPECT_EQ(elementText(dom, "cal-verdict"), "ok");
  EXPECT_EQ(elementText(dom, "cal-created"), "2024-05-17T08:30:00Z");
  // The overlay PNG loaded in the browser, at the size the file has.
  const std::string image = startTag(dom, "last-image");
  EXPECT_NE(image.find("src=\"/records/00000009.overlay.png\""), std::string::npos) << image;
  EXPECT_NE(image.find("data-natural-width=\"64\""), std::string::npos) << image;
  EXPECT_NE(image.find("data-natural-height=\"48\""), std::string::npos) << image;
  EXPECT_EQ(image.find("hidden"), std::string::npos) << image;
  EXPECT_NE(dom.find("<img src=\"/records/00000008.overlay.png\""), std::string::npos);

  const cv::Mat shot = cv::imread(page.screenshot.string(), cv::IMREAD_COLOR);
  ASSERT_FALSE(shot.empty()) << "no screenshot at " << page.screenshot;
  EXPECT_EQ(shot.cols, 412);
  std::cout << "screenshot: " << page.screenshot.string() << "\n";
}

}  // namespace
}  // namespace pickcell::service
