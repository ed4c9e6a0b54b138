// Cycle records on a real directory: what a record says, which records keep their PNGs, the
// count and size bounds (measured on the files themselves), the drop counter while the writer
// is stuck, a write error logged once while submits go on, and a restart that continues the ring.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <fstream>
#include <mutex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <yaml-cpp/yaml.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "io/atomic_file.hpp"
#include "io/errors.hpp"
#include "service/cycle_records.hpp"
#include "service/logging.hpp"
#include "service/daemon_config.hpp"
#include "support/daemon_configs.hpp"
#include "support/run_pickcell.hpp"
#include "support/temp_dir.hpp"
#include "support/test_scenes.hpp"
#include "vision/target.hpp"

namespace pickcell::service {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using pickcell::testing::TempDir;

// A noise image: PNG cannot compress it, so its size on disk is predictable.
cv::Mat noiseImage(int width, int height, std::uint64_t seed) {
  cv::Mat image(height, width, CV_8UC1);
  cv::RNG rng(seed);
  rng.fill(image, cv::RNG::UNIFORM, 0, 256);
  return image;
}

RecordInput record(std::uint16_t request_id, cell::ResultCode code, int width = 64,
                   int height = 48) {
  RecordInput in;
  cell::CycleResult& r = in.outcome.result;
  r.response_id = request_id;
  r.command = static_cast<std::uint16_t>(cell::Command::kLocateAndPick);
  r.job = 3;
  r.code = code;
  r.cycle_time_ms = 42;
  r.reprojection_rms_px = 0.25;
  r.base_T_flange =
      geometry::makeTransform(geometry::rotZ(geometry::degToRad(30)), {400, -20, 150});
  in.outcome.detail = code == cell::ResultCode::kSuccess ? "" : "job 3 target not found: 0 circles";
  in.outcome.published = true;
  in.outcome.grab_ms = 10.5;
  in.outcome.detect_ms = 20.25;
  in.outcome.pnp_ms = 1.5;
  in.time = std::chrono::system_clock::time_point(std::chrono::milliseconds(1714566896789));
  in.calibration_id = "0123456789ab";
  auto view = std::make_shared<vision::FrameView>();
  view->image = noiseImage(width, height, request_id);
  view->detected_points = {{10.5, 12.25}, {30, 20}};
  view->camera = testing::makeCamera(width, height, 100, 100, width / 2.0, height / 2.0);
  view->camera_T_target = geometry::makeTransform(geometry::Matrix3::Identity(), {0, 0, 500});
  view->object_points = vision::objectPoints(testing::asymmetricGrid());
  view->axis_length_mm = 20;
  in.view = view;
  return in;
}

RecordsConfig limits(int max_count, double max_mb, int keep_successes) {
  RecordsConfig c;
  c.max_count = max_count;
  c.max_mb = max_mb;
  c.keep_successes = keep_successes;
  return c;
}

RecordsOptions at(const fs::path& dir) {
  RecordsOptions o;
  o.directory = dir;
  return o;
}

json readJson(const fs::path& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return json::parse(text.str());
}

// The record ids on disk, from the JSON files.
std::vector<std::uint64_t> idsIn(const fs::path& dir) {
  std::set<std::uint64_t> ids;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string name = e.path().filename().string();
    if (name.size() == 13 && name.ends_with(".json")) ids.insert(std::stoull(name.substr(0, 8)));
  }
  return {ids.begin(), ids.end()};
}

std::uint64_t bytesIn(const fs::path& dir) {
  std::uint64_t total = 0;
  for (const auto& e : fs::directory_iterator(dir)) total += e.file_size();
  return total;
}

std::size_t countOf(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (std::size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

TEST(CycleRecords, ARecordSaysWhatTheCycleDidAndKeepsReadablePngs) {
  TempDir dir;
  std::ostringstream log_text;
  Logger log(log_text);
  const RecordInput failure = record(7, cell::ResultCode::kTargetNotFound);
  {
    CycleRecords records(limits(10, 10, 2), at(dir / "records"), log);
    ASSERT_TRUE(records.submit(failure));
    ASSERT_TRUE(records.submit(record(8, cell::ResultCode::kSuccess)));
    records.flush();
    EXPECT_EQ(records.written(), 2u);
  }
  const json f = readJson(dir / "records" / "00000001.json");
  EXPECT_EQ(f["format"], "pickcell-record-1");
  EXPECT_EQ(f["id"], 1);
  EXPECT_EQ(f["time"], "2024-05-01T12:34:56.789Z");
  EXPECT_EQ(f["request_id"], 7);
  EXPECT_EQ(f["command"], "locate_and_pick");
  EXPECT_EQ(f["job"], 3);
  EXPECT_EQ(f["result"], "target_not_found");
  EXPECT_EQ(f["detail"], "job 3 target not found: 0 circles");
  EXPECT_TRUE(f["setpoint"].is_null());  // no setpoint for a failure
  EXPECT_EQ(f["grab_ms"], 10.5);
  EXPECT_EQ(f["detect_ms"], 20.25);
  EXPECT_EQ(f["pnp_ms"], 1.5);
  EXPECT_EQ(f["total_ms"], 42);
  EXPECT_EQ(f["reprojection_rms_px"], 0.25);
  EXPECT_EQ(f["calibration_id"], "0123456789ab");
  ASSERT_EQ(f["image"], "00000001.png");
  ASSERT_EQ(f["overlay"], "00000001.overlay.png");
  // The image is the grabbed one, bit for bit; the overlay is a colour picture with its band.
  const cv::Mat image =
      cv::imread((dir / "records" / "00000001.png").string(), cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(image.empty());
  EXPECT_EQ(cv::norm(image, failure.view->image, cv::NORM_INF), 0.0);
  const cv::Mat overlay =
      cv::imread((dir / "records" / "00000001.overlay.png").string(), cv::IMREAD_UNCHANGED);
  ASSERT_FALSE(overlay.empty());
  EXPECT_EQ(overlay.type(), CV_8UC3);
  EXPECT_EQ(overlay.cols, image.cols);
  EXPECT_GT(overlay.rows, image.rows);

  const json s = readJson(dir / "records" / "00000002.json");
  EXPECT_EQ(s["result"], "success");
  EXPECT_EQ(s["pose_convention"], "xyz_mm_rpy_deg");
  ASSERT_TRUE(s["setpoint"].is_object());
  EXPECT_DOUBLE_EQ(s["setpoint"]["x"].get<double>(), 400);
  EXPECT_DOUBLE_EQ(s["setpoint"]["y"].get<double>(), -20);
  EXPECT_DOUBLE_EQ(s["setpoint"]["z"].get<double>(), 150);
  EXPECT_NEAR(s["setpoint"]["yaw"].get<double>(), 30, 1e-9);
  EXPECT_EQ(s["image"], "00000002.png");
}

TEST(CycleRecords, EveryFailureKeepsItsImagesButOnlyTheLastSuccessesDo) {
  TempDir dir;
  std::ostringstream log_text;
  Logger log(log_text);
  {
    CycleRecords records(limits(100, 100, 2), at(dir.path()), log);
    // ids 1..8: failure, 4 successes, failure, 2 successes
    const cell::ResultCode codes[] = {
        cell::ResultCode::kPoorDetection, cell::ResultCode::kSuccess,
        cell::ResultCode::kSuccess,       cell::ResultCode::kSuccess,
        cell::ResultCode::kSuccess,       cell::ResultCode::kCameraFault,
        cell::ResultCode::kSuccess,       cell::ResultCode::kSuccess};
    std::uint16_t request = 1;
    for (const cell::ResultCode code : codes) {
      ASSERT_TRUE(records.submit(record(request++, code)));
      records.flush();
    }
  }
  ASSERT_EQ(idsIn(dir.path()), (std::vector<std::uint64_t>{1, 2, 3, 4, 5, 6, 7, 8}));
  for (const std::uint64_t id : {1, 6, 7, 8}) {
    const std::string name = recordImageName(id);
    EXPECT_TRUE(fs::exists(dir / name)) << name;
    EXPECT_TRUE(fs::exists(dir / recordOverlayName(id))) << id;
    EXPECT_EQ(readJson(dir / recordJsonName(id))["image"], name);
  }
  for (const std::uint64_t id : {2, 3, 4, 5}) {
    EXPECT_FALSE(fs::exists(dir / recordImageName(id))) << id;
    EXPECT_FALSE(fs::exists(dir / recordOverlayName(id))) << id;
    // The older success says it has no image any more, and is otherwise whole.
    const json r = readJson(dir / recordJsonName(id));
    EXPECT_TRUE(r["image"].is_null()) << id;
    EXPECT_TRUE(r["overlay"].is_null()) << id;
    EXPECT_EQ(r["result"], "success");
  }
}

TEST(CycleRecords, TheRingIsBoundedByCount) {
  TempDir dir;
  std::ostringstream log_text;
  Logger log(log_text);
  CycleRecords records(limits(5, 100, 1), at(dir.path()), log);
  for (std::uint16_t request = 1; request <= 12; ++request) {
    ASSERT_TRUE(records.submit(record(request, cell::ResultCode::kTargetNotFound)));
    records.flush();
    EXPECT_LE(idsIn(dir.path()).size(), 5u);
  }
  EXPECT_EQ(idsIn(dir.path()), (std::vector<std::uint64_t>{8, 9, 10, 11, 12}));
  EXPECT_FALSE(fs::exists(dir / recordImageName(7)));  // gone with its record
}

TEST(CycleRecords, TheRingIsBoundedBySizeCountingTheImages) {
  TempDir dir;
  std::ostringstream log_text;
  Logger log(log_text);
  const double max_mb = 0.25;
  const auto max_bytes = static_cast<std::uint64_t>(max_mb * 1024 * 1024);
  CycleRecords records(limits(1000, max_mb, 20), at(dir.path()), log);
  for (std::uint16_t request = 1; request <= 10; ++request) {
    // 200 x 150 noise: about 30 kB as PNG, the colour overlay about three times that.
    ASSERT_TRUE(records.submit(record(request, cell::ResultCode::kTargetNotFound, 200, 150)));
    records.flush();
    EXPECT_LE(bytesIn(dir.path()), max_bytes) << "after record " << request;
  }
  const std::vector<std::uint64_t> ids = idsIn(dir.path());
  ASSERT_FALSE(ids.empty());
  EXPECT_LT(ids.size(), 5u);  // the sizes forced it, not the count
  EXPECT_EQ(ids.back(), 10u);
  EXPECT_EQ(ids.front(), 10u - ids.size() + 1);  // oldest removed first
  EXPECT_TRUE(fs::exists(dir / recordImageName(10)));
  EXPECT_GT(bytesIn(dir.path()), max_bytes / 3);

  // A record that alone is over the bound is kept without its pictures.
  TempDir small;
  CycleRecords tiny(limits(1000, 0.01, 20), at(small.path()), log);
  ASSERT_TRUE(tiny.submit(record(1, cell::ResultCode::kTargetNotFound, 200, 150)));
  tiny.flush();
  ASSERT_EQ(idsIn(small.path()), std::vector<std::uint64_t>{1});
  EXPECT_TRUE(readJson(small / recordJsonName(1))["image"].is_null());
  EXPECT_LE(bytesIn(small.path()), 0.01 * 1024 * 1024);
}

// A writer that blocks until released: the disk as slow as it gets.
struct StuckDisk {
  std::mutex mutex;
  std::condition_variable changed;
  bool entered = false;
  bool released = false;
  bool waitUntilEntered() {
    std::unique_lock<std::mutex> lock(mutex);
    return changed.wait_for(lock, std::chrono::seconds(10), [this] { return entered; });
  }
  void release() {
    {
      const std::lock_guard<std::mutex> lock(mutex);
      released = true;
    }
    changed.notify_all();
  }
  RecordRing::WriteFile writer() {
    return [this](const fs::path& path, std::string_view bytes) {
      std::unique_lock<std::mutex> lock(mutex);
      entered = true;
      changed.notify_all();
      changed.wait(lock, [this] { return released; });
      lock.unlock();
      io::writeFileAtomically(path, bytes);
    };
  }
};

TEST(CycleRecords, AStuckWriterDropsAndCountsInsteadOfQueueing) {
  TempDir dir;
  std::ostringstream log_text;
  Logger log(log_text);
  StuckDisk disk;
  RecordsOptions options = at(dir.path());
  options.write = disk.writer();
  options.queue_capacity = 8;
  options.frame_capacity = 8;
  CycleRecords records(limits(100, 100, 20), options, log);
  ASSERT_TRUE(records.submit(record(1, cell::ResultCode::kTargetNotFound)));
  ASSERT_TRUE(disk.waitUntilEntered());
  // The worker is stuck in a write: eight more fit in the queue, the rest are dropped, and no
  // submit waits for the disk.
  const auto start = std::chrono::steady_clock::now();
  int accepted = 0;
  for (std::uint16_t request = 2; request <= 12; ++request) {
    accepted += records.submit(record(request, cell::ResultCode::kTargetNotFound)) ? 1 : 0;
  }
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::milliseconds(500));
  EXPECT_EQ(accepted, 8);
  EXPECT_EQ(records.dropped(), 3u);
  // Images gave way first: once half the queue (4 of 8) waits, a failure waits without its
  // frame (6 to 9).
  EXPECT_EQ(records.imagesSkipped(), 4u);
  disk.release();
  records.flush();
  EXPECT_EQ(records.written(), 9u);
  EXPECT_EQ(records.failed(), 0u);
  // The written ones got consecutive ids: a dropped record leaves no hole.
  EXPECT_EQ(idsIn(dir.path()), (std::vector<std::uint64_t>{1, 2, 3, 4, 5, 6, 7, 8, 9}));
  EXPECT_EQ(readJson(dir / recordJsonName(9))["request_id"], 9);
  EXPECT_TRUE(readJson(dir / recordJsonName(9))["image"].is_null());
  EXPECT_TRUE(readJson(dir / recordJsonName(6))["image"].is_null());
  EXPECT_EQ(readJson(dir / recordJsonName(5))["image"], recordImageName(5));
}

// What waits holds at most frame_capacity frames, also when the outcome shares the frame (as
// the daemon's does: CycleOutcome::view); and a record left without its images still says how
// many points were found and that a pose was fitted.
TEST(CycleRecords, QueuedRecordsHoldNoMoreFramesThanTheBoundAndKeepTheirFacts) {
  TempDir dir;
  std::ostringstream log_text;
  Logger log(log_text);
  StuckDisk disk;
  RecordsOptions options = at(dir.path());
  options.write = disk.writer();
  options.queue_capacity = 32;
  options.frame_capacity = 4;
  CycleRecords records(limits(100, 100, 0), options, log);
  std::vector<std::weak_ptr<const vision::FrameView>> frames;
  const auto submit = [&](std::uint16_t request, cell::ResultCode code) {
    RecordInput in = record(request, code);
    in.outcome.view = in.view;  // shared, as locate() hands it on
    frames.push_back(in.view);
    ASSERT_TRUE(records.submit(std::move(in)));
  };
  submit(1, cell::ResultCode::kTargetNotFound);
  ASSERT_TRUE(disk.waitUntilEntered());
  for (std::uint16_t request = 2; request <= 20; ++request) {
    submit(request, request % 2 ? cell::ResultCode::kTargetNotFound : cell::ResultCode::kSuccess);
  }
  // The one in hand and what waits: at most frame_capacity frames alive.
  const auto alive = std::count_if(frames.begin(), frames.end(),
                                   [](const auto& frame) { return !frame.expired(); });
  EXPECT_LE(alive, 4);
  disk.release();
  records.flush();
  ASSERT_EQ(records.written(), 20u);
  for (std::uint64_t id = 1; id <= 20; ++id) {
    const json doc = readJson(dir / recordJsonName(id));
    SCOPED_TRACE(doc.dump());
    EXPECT_EQ(doc["detected_points"], 2);  // also a success without images (keep_successes 0)
    EXPECT_EQ(doc["reprojection_rms_px"], 0.25);
  }
}

TEST(CycleRecords, WhileBehindTheImagesGoFirstSuccessesBeforeFailures) {
  TempDir dir;
  std::ostringstream log_text;
  Logger log(log_text);
  StuckDisk disk;
  RecordsOptions options = at(dir.path());
  options.write = disk.writer();
  options.frame_capacity = 8;
  CycleRecords records(limits(100, 100, 20), options, log);
  ASSERT_TRUE(records.submit(record(1, cell::ResultCode::kSuccess)));
  ASSERT_TRUE(disk.waitUntilEntered());
  // Behind record 1 (its frame in hand): a failure, seven successes, a failure (ids 2..10).
  ASSERT_TRUE(records.submit(record(2, cell::ResultCode::kPoorDetection)));
  for (std::uint16_t request = 3; request <= 9; ++request) {
    ASSERT_TRUE(records.submit(record(request, cell::ResultCode::kSuccess)));
  }
  ASSERT_TRUE(records.submit(record(10, cell::ResultCode::kTargetNotFound)));
  disk.release();
  records.flush();
  ASSERT_EQ(records.written(), 10u);
  EXPECT_EQ(records.dropped(), 0u);
  // A success keeps its frame only while fewer than 2 records wait (record 3: 1 waits); the
  // later ones are written without images, and say why. The failure behind them (10: 8 wait, of
  // a queue of 64) keeps its frame.
  EXPECT_EQ(records.imagesSkipped(), 6u);
  for (const std::uint64_t id : {4, 5, 6, 7, 8, 9}) {
    const json r = readJson(dir / recordJsonName(id));
    EXPECT_TRUE(r["image"].is_null()) << id;
    EXPECT_EQ(r["image_note"], "not kept: the records writer was behind (3 images and " +
                                   std::to_string(id - 2) + " records waiting)")
        << id;
  }
  for (const std::uint64_t id : {1, 2, 3, 10}) {
    const json r = readJson(dir / recordJsonName(id));
    EXPECT_EQ(r["image"], recordImageName(id)) << id;
    EXPECT_FALSE(r.contains("image_note")) << id;
  }
}

TEST(CycleRecords, TheImageNoteCountsInTheSingularToo) {
  TempDir dir;
  std::ostringstream log_text;
  Logger log(log_text);
  StuckDisk disk;
  RecordsOptions options = at(dir.path());
  options.write = disk.writer();
  options.frame_capacity = 2;  // a success keeps its frame while fewer than 1 is held
  CycleRecords records(limits(100, 100, 20), options, log);
  ASSERT_TRUE(records.submit(record(1, cell::ResultCode::kSuccess)));
  ASSERT_TRUE(disk.waitUntilEntered());  // record 1 and its frame in hand, nothing queued
  ASSERT_TRUE(records.submit(record(2, cell::ResultCode::kSuccess)));
  ASSERT_TRUE(records.submit(record(3, cell::ResultCode::kSuccess)));
  disk.release();
  records.flush();
  EXPECT_EQ(readJson(dir / recordJsonName(2))["image_note"],
            "not kept: the records writer was behind (1 image and 0 records waiting)");
  EXPECT_EQ(readJson(dir / recordJsonName(3))["image_note"],
            "not kept: the records writer was behind (1 image and 1 record waiting)");
}

// A disk that fills up: every write fails with ENOSPC's message while `full` is set.
struct FullDisk {
  std::atomic<bool> full{true};
  std::atomic<int> attempts{0};
  RecordRing::WriteFile writer() {
    return [this](const fs::path& path, std::string_view bytes) {
      ++attempts;
      if (full) throw InputError(path.string(), 0, "", "cannot write: No space left on device");
      io::writeFileAtomically(path, bytes);
    };
  }
};

TEST(CycleRecords, AFullDiskIsLoggedOnceAndNothingStops) {
  TempDir dir;
  std::ostringstream log_text;
  Logger log(log_text);
  FullDisk disk;
  RecordsOptions options = at(dir.path());
  options.write = disk.writer();
  CycleRecords records(limits(100, 100, 20), options, log);
  for (std::uint16_t request = 1; request <= 6; ++request) {
    EXPECT_TRUE(records.submit(record(request, cell::ResultCode::kTargetNotFound)));
    records.flush();
  }
  EXPECT_EQ(records.failed(), 6u);
  EXPECT_EQ(records.written(), 0u);
  EXPECT_GE(disk.attempts.load(), 6);
  EXPECT_TRUE(idsIn(dir.path()).empty());
  std::string text = log_text.str();
  EXPECT_EQ(countOf(text, "No space left on device"), 1u) << text;
  EXPECT_EQ(countOf(text, "Z warning records:"), 1u) << text;

  // Space again: the next record is written (id 1: the lost ones took none), and the log says so.
  disk.full = false;
  ASSERT_TRUE(records.submit(record(7, cell::ResultCode::kTargetNotFound)));
  records.flush();
  EXPECT_EQ(records.written(), 1u);
  EXPECT_EQ(idsIn(dir.path()), std::vector<std::uint64_t>{1});
  text = log_text.str();
  EXPECT_NE(text.find("records: writing again after 6 records"), std::string::npos) << text;
  // A second outage is logged again, once.
  disk.full = true;
  for (std::uint16_t request = 8; request <= 10; ++request) {
    records.submit(record(request, cell::ResultCode::kTargetNotFound));
    records.flush();
  }
  EXPECT_EQ(countOf(log_text.str(), "No space left on device"), 2u) << log_text.str();
}

TEST(CycleRecords, ARecordsDirectoryThatCannotBeMadeIsAWriteErrorNotAStop) {
  // A file where the directory should be: refused even for root, on any file system.
  TempDir dir;
  dir.write("records", "not a directory");
  std::ostringstream log_text;
  Logger log(log_text);
  CycleRecords records(limits(100, 100, 20), at(dir / "records"), log);
  for (std::uint16_t request = 1; request <= 3; ++request) {
    EXPECT_TRUE(records.submit(record(request, cell::ResultCode::kCameraFault)));
    records.flush();
  }
  EXPECT_EQ(records.failed(), 3u);
  EXPECT_EQ(countOf(log_text.str(), "Z warning records:"), 1u) << log_text.str();
  // Once the way is clear, the same instance writes again.
  fs::remove(dir / "records");
  ASSERT_TRUE(records.submit(record(4, cell::ResultCode::kCameraFault)));
  records.flush();
  EXPECT_EQ(records.written(), 1u);
  EXPECT_EQ(idsIn(dir / "records"), std::vector<std::uint64_t>{1});
}

TEST(CycleRecords, ARestartContinuesTheRingAndItsBounds) {
  TempDir dir;
  std::ostringstream log_text;
  Logger log(log_text);
  {
    CycleRecords records(limits(4, 100, 3), at(dir.path()), log);
    for (std::uint16_t request = 1; request <= 3; ++request) {
      records.submit(record(request, cell::ResultCode::kSuccess));
      records.flush();
    }
  }
  // What a crash while writing record 4 leaves (its image, a temporary JSON), and a file of
  // the operator's that is none of the ring's business.
  dir.write(recordImageName(4), "partial");
  dir.write("." + recordJsonName(4) + ".tmp-Ab12Cd", "{");
  dir.write("notes.txt", "keep me");
  {
    // Restarted with tighter bounds: one success keeps its images, four records at most.
    CycleRecords records(limits(4, 100, 1), at(dir.path()), log);
    records.flush();
    for (std::uint16_t request = 4; request <= 5; ++request) {
      records.submit(record(request, cell::ResultCode::kSuccess));
      records.flush();
    }
  }
  EXPECT_EQ(idsIn(dir.path()), (std::vector<std::uint64_t>{2, 3, 5, 6}));
  EXPECT_FALSE(fs::exists(dir / recordImageName(4)));
  EXPECT_FALSE(fs::exists(dir / ("." + recordJsonName(4) + ".tmp-Ab12Cd")));
  EXPECT_TRUE(fs::exists(dir / "notes.txt"));
  EXPECT_EQ(readJson(dir / recordJsonName(6))["request_id"], 5);
  for (const std::uint64_t id : {2, 3, 5})
    EXPECT_FALSE(fs::exists(dir / recordImageName(id))) << id;
  EXPECT_TRUE(fs::exists(dir / recordImageName(6)));
  EXPECT_NE(log_text.str().find("records: 3 in"), std::string::npos) << log_text.str();
}

RecordsConfig parsed(const std::string& yaml) {
  return parseRecordsConfig(YAML::Load(yaml)["records"], "pickcelld.yaml", "records");
}

TEST(RecordsConfig, DefaultsAndValues) {
  const RecordsConfig d = parsed("records: {}\n");
  EXPECT_TRUE(d.enabled);
  EXPECT_EQ(d.max_count, 1000);
  EXPECT_EQ(d.max_mb, 500);
  EXPECT_EQ(d.keep_successes, 20);
  const RecordsConfig c =
      parsed("records:\n  enabled: false\n  max_count: 50\n  max_mb: 0.5\n  keep_successes: 0\n");
  EXPECT_FALSE(c.enabled);
  EXPECT_EQ(c.max_count, 50);
  EXPECT_EQ(c.max_mb, 0.5);
  EXPECT_EQ(c.keep_successes, 0);
}

TEST(RecordsConfig, ErrorsNameTheKeyAndLine) {
  const std::pair<const char*, const char*> cases[] = {
      {"records:\n  max_cnt: 5\n", "records.max_cnt"},
      {"records:\n  max_count: 0\n", "records.max_count"},
      {"records:\n  max_count: many\n", "records.max_count"},
      {"records:\n  max_mb: -1\n", "records.max_mb"},
      {"records:\n  max_count: 10\n  keep_successes: 11\n", "records.keep_successes"},
      {"records:\n  enabled: perhaps\n", "records.enabled"},
  };
  for (const auto& [yaml, key] : cases) {
    try {
      parsed(yaml);
      ADD_FAILURE() << "accepted: " << yaml;
    } catch (const InputError& e) {
      EXPECT_EQ(e.key(), key) << e.what();
      EXPECT_EQ(e.file(), "pickcelld.yaml");
      EXPECT_GE(e.line(), 2) << e.what();
    }
  }
}

TEST(RecordsConfig, CalibrationIdFollowsTheNumbers) {
  cell::CellCalibration a;
  a.camera = testing::smallCamera();
  a.base_T_camera = geometry::makeTransform(geometry::rotX(0.1), {100, 200, 900});
  cell::CellCalibration b = a;
  b.file = "elsewhere.yaml";
  EXPECT_EQ(calibrationId(a), calibrationId(b));
  EXPECT_EQ(calibrationId(a).size(), 12u);
  b.base_T_camera.translation().x() += 0.001;
  EXPECT_NE(calibrationId(a), calibrationId(b));
}

// With the integration patch applied: the command line reads what the writer wrote.
TEST(CycleRecords, PickcellRecordsListsWhatTheWriterWrote) {
  TempDir state;
  std::ostringstream log_text;
  Logger log(log_text);
  {
    CycleRecords records(limits(10, 10, 1), at(state / "records"), log);
    for (const auto& [request, code] :
         {std::pair{1, cell::ResultCode::kTargetNotFound}, std::pair{2, cell::ResultCode::kSuccess},
          std::pair{3, cell::ResultCode::kSuccess}}) {
      records.submit(record(static_cast<std::uint16_t>(request), code));
      records.flush();
    }
  }
  const testing::RunResult listed =
      testing::runPickcell({"records", state.path().string(), "--json"});
  ASSERT_EQ(listed.exit_code, 0) << listed.err;
  const json array = json::parse(listed.out);
  ASSERT_EQ(array.size(), 3u) << listed.out;
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(array[i], readJson(state / "records" / recordJsonName(i + 1))) << i;
  }
  const testing::RunResult failures =
      testing::runPickcell({"records", state.path().string(), "--failures"});
  ASSERT_EQ(failures.exit_code, 0) << failures.err;
  EXPECT_EQ(countOf(failures.out, "\n"), 2u) << failures.out;  // the header and record 1
  EXPECT_NE(failures.out.find("target_not_found"), std::string::npos) << failures.out;
  const testing::RunResult all = testing::runPickcell({"records", state.path().string()});
  // Record 2 lost its image to keep_successes 1; record 3 has it. Columns: id time result job
  // total_ms image setpoint...
  std::istringstream lines(all.out);
  std::vector<std::vector<std::string>> rows;
  for (std::string line; std::getline(lines, line);) {
    std::istringstream words(line);
    rows.emplace_back();
    for (std::string word; words >> word;) rows.back().push_back(word);
  }
  ASSERT_EQ(rows.size(), 4u) << all.out;
  ASSERT_GE(rows[2].size(), 7u) << all.out;
  EXPECT_EQ(rows[2][0], "2");
  EXPECT_EQ(rows[2][5], "no");
  EXPECT_EQ(rows[3][0], "3");
  EXPECT_EQ(rows[3][5], "yes");
  EXPECT_EQ(rows[3][6], "x=400.000");
}

// With the integration patch applied: `records:` in pickcelld.yaml.
TEST(RecordsConfig, ComesFromTheDaemonConfiguration) {
  const std::string base = testing::minimalDaemonConfig() + "state_directory: state\n";
  const DaemonConfig defaults = parseDaemonConfig(YAML::Load(base), "pickcelld.yaml", "/tmp");
  EXPECT_TRUE(defaults.records.enabled);
  EXPECT_EQ(defaults.records.max_count, 1000);
  const DaemonConfig set = parseDaemonConfig(
      YAML::Load(base + "records: {max_count: 7, keep_successes: 2}\n"), "pickcelld.yaml", "/tmp");
  EXPECT_EQ(set.records.max_count, 7);
  EXPECT_EQ(set.records.keep_successes, 2);
  try {
    parseDaemonConfig(YAML::Load(base + "records: {max_cont: 7}\n"), "pickcelld.yaml", "/tmp");
    ADD_FAILURE() << "accepted records.max_cont";
  } catch (const InputError& e) {
    EXPECT_EQ(e.key(), "records.max_cont") << e.what();
  }
}

}  // namespace
}  // namespace pickcell::service
