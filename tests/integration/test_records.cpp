// Cycle records and the status page against the real pickcelld on the simulated cell: picks by
// a real Modbus client leave one JSON record each under <state_directory>/records/, failures
// and successes with their image and overlay; /status.json, /metrics and /records/ serve them
// over HTTP; headless Chromium renders the page with the counts of the cycles run and the last
// overlay at its natural size; `pickcell records` lists the ring.
#include <gtest/gtest.h>

#include <csignal>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "daemon_harness.hpp"
#include "support/headless_chromium.hpp"

#include <httplib.h>  // last: its resolv.h defines macros that break Eigen

namespace pickcell::integration {
namespace {

using json = nlohmann::json;
constexpr auto kStart = milliseconds(20000);
constexpr auto kCycle = milliseconds(10000);

bool logShows(const Process& daemon, const std::string& text, milliseconds timeout = kCycle) {
  return waitForLog(daemon, text, timeout);
}

// The JSON records in the directory, by id.
std::map<int, json> readRecords(const fs::path& dir) {
  std::map<int, json> records;
  if (!fs::exists(dir)) return records;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.path().extension() != ".json") continue;
    const json record = json::parse(readText(entry.path()));
    records[record.at("id").get<int>()] = record;
  }
  return records;
}

std::map<int, json> waitForRecords(const fs::path& dir, std::size_t count) {
  const auto deadline = Clock::now() + kCycle;
  std::map<int, json> records = readRecords(dir);
  while (records.size() < count && Clock::now() < deadline) {
    std::this_thread::sleep_for(milliseconds(50));
    records = readRecords(dir);
  }
  return records;
}

class Records : public ::testing::Test {
 protected:
  void SetUp() override {
    std::signal(SIGPIPE, SIG_IGN);  // cpp-httplib's client sends without MSG_NOSIGNAL
    http_port = freePort();
    config_file =
        copyShippedSimCell(dir.path(), freePort(), "(http:\n  bind: 127.0.0.1\n  port:) 0",
                           "$1 " + std::to_string(http_port));
    daemon.emplace(daemonArgs(config_file), dir / "daemon.log");
    plc.emplace(modbusPort());
    ASSERT_TRUE(plc->connect(kStart)) << daemon->log();
    ASSERT_TRUE(plc->waitForState(cell::CellState::kReady, kStart)) << daemon->log();
  }
  int modbusPort() const {
    const std::string text = readText(config_file);
    const auto at = text.find("port: ", text.find("modbus:"));
    return std::stoi(text.substr(at + 6));
  }
  Plc::Result pick(std::uint16_t job) {
    const std::uint16_t id =
        plc->sendRequest(static_cast<std::uint16_t>(cell::Command::kLocateAndPick), job);
    const auto result = plc->waitForResult(id, kCycle);
    EXPECT_TRUE(result) << daemon->log();
    return result.value_or(Plc::Result{});
  }
  json getJson(const std::string& path) {
    httplib::Client client("127.0.0.1", http_port);
    const auto res = client.Get(path);
    if (!res || res->status != 200) return json();
    return json::parse(res->body);
  }

  ScratchDir dir;
  int http_port = 0;
  fs::path config_file;
  std::optional<Process> daemon;
  std::optional<Plc> plc;
};

TEST_F(Records, PicksAreRecordedServedAndRenderedInTheBrowser) {
  for (const std::uint16_t job : {1, 2, 1}) EXPECT_EQ(pick(job).code, cell::ResultCode::kSuccess);
  EXPECT_EQ(pick(99).code, cell::ResultCode::kUnknownJob);  // answered without a grab
  // A fit limit no view can meet, applied live: a failure that has an image and a pose.
  writeText(config_file,
            std::regex_replace(readText(config_file), std::regex("max_reprojection_rms_px: 1.0"),
                               "max_reprojection_rms_px: 0.0001"));
  daemon->signal(SIGHUP);
  ASSERT_TRUE(logShows(*daemon, "SIGHUP: applied between cycles")) << daemon->log();
  EXPECT_EQ(pick(1).code, cell::ResultCode::kPoorDetection);

  const fs::path records_dir = dir / "state" / "records";
  const auto records = waitForRecords(records_dir, 5);
  ASSERT_EQ(records.size(), 5u) << daemon->log();
  const std::vector<std::string> results = {"success", "success", "success", "unknown_job",
                                            "poor_detection"};
  int id = 0;
  for (const auto& [record_id, record] : records) {
    SCOPED_TRACE(record.dump());
    EXPECT_EQ(record_id, ++id);
    EXPECT_EQ(record.at("result"), results[static_cast<std::size_t>(id - 1)]);
    const bool grabbed = id != 4;
    EXPECT_EQ(record.at("image").is_string(), grabbed);
    EXPECT_EQ(record.at("overlay").is_string(), grabbed);
    if (!grabbed) continue;
    const cv::Mat image = cv::imread((records_dir / record.at("image").get<std::string>()).string(),
                                     cv::IMREAD_UNCHANGED);
    const cv::Mat overlay = cv::imread(
        (records_dir / record.at("overlay").get<std::string>()).string(), cv::IMREAD_UNCHANGED);
    ASSERT_FALSE(image.empty());
    ASSERT_FALSE(overlay.empty());
    EXPECT_EQ(image.channels(), 1);
    EXPECT_EQ(overlay.channels(), 3);
    EXPECT_EQ(overlay.cols, image.cols);
    EXPECT_GT(overlay.rows, image.rows);  // the band with the result below the image
  }
  EXPECT_TRUE(records.at(5).at("reprojection_rms_px").get<double>() > 0.0001);

  // /status.json: the counts of the cycles run, nothing dropped, the failure's overlay last.
  const json status = getJson("/status.json");
  ASSERT_TRUE(status.is_object()) << daemon->log();
  EXPECT_EQ(status.at("counts").at("success"), 3);
  EXPECT_EQ(status.at("counts").at("unknown_job"), 1);
  EXPECT_EQ(status.at("counts").at("poor_detection"), 1);
  EXPECT_EQ(status.at("records_dropped"), 0);
  EXPECT_EQ(status.at("last_overlay"), "00000005.overlay");
  ASSERT_EQ(status.at("last_failures").size(), 1u);
  EXPECT_EQ(status.at("last_failures")[0], "00000005.overlay");
  httplib::Client client("127.0.0.1", http_port);
  const auto png = client.Get("/records/00000005.overlay.png");
  ASSERT_TRUE(png);
  EXPECT_EQ(png->status, 200);
  EXPECT_EQ(png->body, readText(records_dir / "00000005.overlay.png"));
  const auto metrics = client.Get("/metrics");
  ASSERT_TRUE(metrics);
  EXPECT_NE(metrics->body.find("pickcell_cycles_total{result=\"success\"} 3"), std::string::npos)
      << metrics->body;

  daemon->signal(SIGUSR1);
  EXPECT_TRUE(logShows(*daemon, "records 5 written, 0 dropped")) << daemon->log();

  const auto chromium = testing::findChromium();
  if (!chromium) GTEST_SKIP() << testing::kNoChromium;
  const std::string url = "http://127.0.0.1:" + std::to_string(http_port) + "/";
  const testing::PageLoad page = testing::loadPage(*chromium, url, "status-page-daemon");
  ASSERT_FALSE(page.timed_out);
  ASSERT_EQ(page.exit_code, 0) << page.log;
  EXPECT_EQ(testing::elementText(page.dom, "state"), "ready");
  EXPECT_EQ(testing::elementText(page.dom, "cycles"), "5") << page.dom;
  EXPECT_NE(page.dom.find("data-result=\"success\" data-count=\"3\""), std::string::npos);
  EXPECT_NE(page.dom.find("data-result=\"poor_detection\" data-count=\"1\""), std::string::npos);
  const cv::Mat overlay =
      cv::imread((records_dir / "00000005.overlay.png").string(), cv::IMREAD_UNCHANGED);
  const std::string image = testing::startTag(page.dom, "last-image");
  EXPECT_NE(image.find("src=\"/records/00000005.overlay.png\""), std::string::npos) << image;
  EXPECT_NE(image.find("data-natural-width=\"" + std::to_string(overlay.cols) + "\""),
            std::string::npos)
      << image;
  EXPECT_NE(image.find("data-natural-height=\"" + std::to_string(overlay.rows) + "\""),
            std::string::npos)
      << image;
  EXPECT_FALSE(cv::imread(page.screenshot.string()).empty()) << page.screenshot;
}

TEST_F(Records, PickcellRecordsListsTheDaemonsRing) {
  EXPECT_EQ(pick(1).code, cell::ResultCode::kSuccess);
  EXPECT_EQ(pick(99).code, cell::ResultCode::kUnknownJob);
  ASSERT_EQ(waitForRecords(dir / "state" / "records", 2).size(), 2u) << daemon->log();
  Process list({PICKCELL_TOOL_BINARY, "records", (dir / "state").string(), "--failures", "--json"},
               dir / "records.out");
  ASSERT_EQ(list.wait(milliseconds(10000)), 0) << list.log();
  const json listed = json::parse(list.log());
  ASSERT_EQ(listed.size(), 1u) << list.log();
  EXPECT_EQ(listed[0].at("result"), "unknown_job");
  EXPECT_EQ(listed[0].at("request_id"), plc->reg(cell::reg::kResponseId));
}

// `pickcell replay` runs the recorded images through the configuration now: the same one gives
// the same setpoints; a calibration moved by 10 mm moves them by 10 mm, which a limit catches.
TEST_F(Records, ReplayRunsEveryRecordedImageOnceThroughTheConfigurationNow) {
  for (const std::uint16_t job : {1, 2, 1}) EXPECT_EQ(pick(job).code, cell::ResultCode::kSuccess);
  EXPECT_EQ(pick(99).code, cell::ResultCode::kUnknownJob);
  ASSERT_EQ(waitForRecords(dir / "state" / "records", 4).size(), 4u) << daemon->log();
  daemon->signal(SIGTERM);
  ASSERT_EQ(daemon->wait(milliseconds(10000)), 0) << daemon->log();

  const auto replay = [&](const std::vector<std::string>& extra) {
    std::vector<std::string> argv = {PICKCELL_TOOL_BINARY, "replay", "--config",
                                     config_file.string()};
    argv.insert(argv.end(), extra.begin(), extra.end());
    Process run(argv, dir / "replay.out");
    const auto code = run.wait(milliseconds(30000));
    return std::pair{code.value_or(-1), run.log()};
  };
  const auto [same_code, same_log] = replay({"--json"});
  ASSERT_EQ(same_code, 0) << same_log;
  // stderr's line first (the log holds both): which calibration the records ran through.
  const std::size_t json_at = same_log.find('[');
  ASSERT_NE(json_at, std::string::npos) << same_log;
  EXPECT_NE(same_log.substr(0, json_at).find("pickcell replay: calibration " +
                                             (dir / "sim-calibration.yaml").string() +
                                             " (the configuration's calibration key)"),
            std::string::npos)
      << same_log;
  const std::string same_text = same_log.substr(json_at);
  const json same = json::parse(same_text);
  ASSERT_EQ(same.size(), 4u) << same_text;
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(same[i].at("id"), i + 1);
    EXPECT_EQ(same[i].at("replayed"), "success") << same[i].dump();
    EXPECT_LT(same[i].at("moved_mm").get<double>(), 1e-6) << same[i].dump();
    EXPECT_LT(same[i].at("moved_deg").get<double>(), 1e-6) << same[i].dump();
  }
  EXPECT_EQ(same[3].at("recorded"), "unknown_job");
  EXPECT_TRUE(same[3].at("replayed").is_null());
  EXPECT_EQ(same[3].at("skipped"), "no image kept");

  // A candidate calibration, given on the command line: the configuration is not touched.
  const fs::path calibration = dir / "sim-calibration.yaml";
  const fs::path candidate = dir / "candidate.yaml";
  writeText(candidate, std::regex_replace(readText(calibration), std::regex("\\{x: 500, y: 0"),
                                          "{x: 510, y: 0"));
  const auto [candidate_code, candidate_text] =
      replay({"--calibration", candidate.string(), "--max-position-mm", "1"});
  EXPECT_EQ(candidate_code, 1) << candidate_text;
  EXPECT_NE(candidate_text.find(candidate.string() + " (given with --calibration)"),
            std::string::npos)
      << candidate_text;
  EXPECT_NE(candidate_text.find("setpoints moved at most 10.000 mm"), std::string::npos)
      << candidate_text;
  // A gate that replays nothing (only the failure, which kept no image) does not pass.
  const auto [none_code, none_text] = replay({"--failures", "--max-position-mm", "1"});
  EXPECT_EQ(none_code, 1) << none_text;
  EXPECT_NE(none_text.find("nothing was replayed from " + (dir / "state" / "records").string() +
                          ": 1 record read, none with a kept image"),
            std::string::npos)
      << none_text;

  fs::copy_file(candidate, calibration, fs::copy_options::overwrite_existing);
  const auto [moved_code, moved_text] = replay({"--max-position-mm", "1"});
  EXPECT_EQ(moved_code, 1) << moved_text;
  EXPECT_NE(moved_text.find("replayed 3 of 4 records: 3 with the recorded result, 0 changed; "
                            "setpoints moved at most 10.000 mm"),
            std::string::npos)
      << moved_text;
  EXPECT_NE(moved_text.find("a setpoint moved 10.000 mm > 1.000 mm"), std::string::npos)
      << moved_text;
  EXPECT_EQ(replay({"--max-position-mm", "11"}).first, 0);
}

}  // namespace
}  // namespace pickcell::integration
