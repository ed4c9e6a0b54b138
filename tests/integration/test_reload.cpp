// SIGHUP and the calibration file against the real pickcelld: a calibration replaced on disk is
// logged once and only used after SIGHUP, which applies it between cycles while the PLC sees the
// cell ready with a running heartbeat; a bad file is refused and the old one stays in service;
// keys that need a restart are named and keep their running value; a reload is refused while a
// commissioning solve runs; the daemon's own accept is not taken for a change from outside.
#include <gtest/gtest.h>

#include <atomic>
#include <csignal>
#include <set>
#include <thread>

#include "daemon_harness.hpp"
#include "service/daemon_config.hpp"

namespace pickcell::integration {
namespace {

constexpr auto kStartTimeout = milliseconds(20000);
constexpr auto kAnswerTimeout = milliseconds(10000);
constexpr double kMaxErrorMm = 0.2;
constexpr double kMaxErrorDeg = 0.02;
// The daemon checks the calibration file once a second: allow two checks and some load.
constexpr auto kNoticed = milliseconds(5000);
constexpr auto kTwoChecks = milliseconds(2500);

bool logShows(const Process& daemon, const std::string& text, milliseconds timeout = kNoticed) {
  return waitForLog(daemon, text, timeout);
}

std::size_t count(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (auto at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

std::string replaced(std::string text, const std::string& from, const std::string& to) {
  const auto at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

// As an editor or `pickcell calibrate` saves: a new file renamed over the old one.
void replaceFile(const fs::path& path, const std::string& text) {
  const fs::path temporary = path.string() + ".new";
  writeText(temporary, text);
  fs::rename(temporary, path);
}

// Any command with a robot pose in robot_*; the answer, or nullopt.
std::optional<Plc::Result> request(Plc& plc, cell::Command command, std::uint16_t job,
                                   const std::vector<double>& pose = {400, 0, 500, 180, 0, 0}) {
  const auto id = static_cast<std::uint16_t>(plc.reg(cell::reg::kRequestId) + 1);
  std::vector<std::uint16_t> words = {static_cast<std::uint16_t>(command), job};
  for (double v : pose) {
    const cell::Words w = cell::encodeFloat32(static_cast<float>(v), cell::WordOrder::kAbcd);
    words.insert(words.end(), w.begin(), w.end());
  }
  words.push_back(id);
  if (!plc.write(cell::reg::kCommand, words)) return std::nullopt;
  return plc.waitForResult(id, milliseconds(30000));
}

std::optional<Plc::Result> pick(Plc& plc) {
  return request(plc, cell::Command::kLocateAndPick, 1);
}

// The shipped cell's truth for job 1, moved by `dx_mm` along the base x axis: what a
// calibration whose base_T_camera is off by that much answers.
std::vector<geometry::Transform> truth(const fs::path& config_file, double dx_mm = 0) {
  std::vector<geometry::Transform> poses =
      service::simulatedSetpoints(service::loadDaemonConfig(config_file), 1);
  for (auto& pose : poses) pose.translation().x() += dx_mm;
  return poses;
}

void expectTruth(const std::optional<Plc::Result>& r, const std::vector<geometry::Transform>& poses,
                 const std::string& what) {
  ASSERT_TRUE(r) << what << ": no answer";
  ASSERT_EQ(r->code, cell::ResultCode::kSuccess) << what;
  const Match m = nearestTruth(r->setpoint, poses);
  EXPECT_LT(m.mm, kMaxErrorMm) << what;
  EXPECT_LT(m.deg, kMaxErrorDeg) << what;
}

// A second PLC connection reading state, fault_code and heartbeat every 5 ms for the whole test.
class RegisterWatch {
 public:
  explicit RegisterWatch(int port) : plc_(port) {
    connected_ = plc_.connect(kStartTimeout);
    thread_ = std::thread([this] { loop(); });
  }
  ~RegisterWatch() { stop(); }
  RegisterWatch(const RegisterWatch&) = delete;
  RegisterWatch& operator=(const RegisterWatch&) = delete;

  void stop() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
  }
  // After stop():
  bool connected() const { return connected_; }
  const std::set<int>& states() const { return states_; }
  const std::set<int>& faults() const { return faults_; }
  double maxBeatGapMs() const { return max_gap_ms_; }
  int failedReads() const { return failed_reads_; }

 private:
  void loop() {
    std::optional<std::uint16_t> beat;
    auto beat_at = Clock::now();
    while (!stop_) {
      const auto words = plc_.read(0, cell::reg::kStatusEnd);
      if (!words) {
        ++failed_reads_;
      } else {
        states_.insert((*words)[cell::reg::kState]);
        faults_.insert((*words)[cell::reg::kFaultCode]);
        const auto now = Clock::now();
        if (beat != (*words)[cell::reg::kHeartbeat]) {
          if (beat) {
            max_gap_ms_ = std::max(
                max_gap_ms_, std::chrono::duration<double, std::milli>(now - beat_at).count());
          }
          beat = (*words)[cell::reg::kHeartbeat];
          beat_at = now;
        }
      }
      std::this_thread::sleep_for(milliseconds(5));
    }
  }

  Plc plc_;
  bool connected_ = false;
  std::atomic<bool> stop_{false};
  std::thread thread_;
  std::set<int> states_;
  std::set<int> faults_;
  double max_gap_ms_ = 0;
  int failed_reads_ = 0;
};

class Reload : public ::testing::Test {
 protected:
  bool startReady(const std::string& edit_from = "", const std::string& edit_to = "") {
    config_file = copyShippedSimCell(dir.path(), port, edit_from, edit_to);
    calibration_file = dir / "sim-calibration.yaml";
    good_calibration = readText(calibration_file);
    daemon = std::make_unique<Process>(daemonArgs(config_file), dir / "daemon.log");
    return plc.connect(kStartTimeout) && plc.waitForState(cell::CellState::kReady, kStartTimeout);
  }

  ScratchDir dir;
  const int port = freePort();
  fs::path config_file;
  fs::path calibration_file;
  std::string good_calibration;
  std::unique_ptr<Process> daemon;
  Plc plc{port};
};

TEST_F(Reload, ACalibrationReplacedOnDiskIsLoggedOnceAndUsedOnlyAfterSighup) {
  ASSERT_TRUE(startReady()) << daemon->log();
  RegisterWatch watch(port);
  expectTruth(pick(plc), truth(config_file), "before");

  // The camera "moved" 10 mm along the base x axis: a new calibration says so.
  replaceFile(calibration_file,
              replaced(good_calibration, "{x: 500, y: 0, z: 720", "{x: 510, y: 0, z: 720"));
  const std::string noticed =
      "calibration file " + calibration_file.string() + " was replaced (another file";
  ASSERT_TRUE(logShows(*daemon, noticed)) << daemon->log();
  EXPECT_NE(daemon->log().find("not applied: the running calibration stays in service until "
                               "SIGHUP or a commissioning accept"),
            std::string::npos)
      << daemon->log();
  std::this_thread::sleep_for(kTwoChecks);
  EXPECT_EQ(count(daemon->log(), "on disk; not applied"), 1u) << daemon->log();
  expectTruth(pick(plc), truth(config_file), "replaced on disk, before SIGHUP");

  daemon->signal(SIGHUP);
  ASSERT_TRUE(logShows(*daemon, "SIGHUP: applied between cycles: calibration " +
                                    calibration_file.string() +
                                    " replaced (base_T_camera moved 10.000 mm 0.0000 deg)"))
      << daemon->log();
  expectTruth(pick(plc), truth(config_file, 10.0), "after SIGHUP");
  expectTruth(pick(plc), truth(config_file, 10.0), "after SIGHUP, again");
  // The new file is the one in service now: no further report of the same change.
  std::this_thread::sleep_for(kTwoChecks);
  EXPECT_EQ(count(daemon->log(), "on disk; not applied"), 1u) << daemon->log();
  EXPECT_EQ(daemon->log().find("needs a restart"), std::string::npos) << daemon->log();

  watch.stop();
  ASSERT_TRUE(watch.connected());
  EXPECT_EQ(watch.failedReads(), 0);
  EXPECT_EQ(watch.states(), (std::set<int>{1, 2})) << "only ready and busy";
  EXPECT_EQ(watch.faults(), std::set<int>{0});
  EXPECT_LT(watch.maxBeatGapMs(), 500) << "the heartbeat stalled";
}

TEST_F(Reload, ABadFileIsRefusedNamingFileAndKeyAndTheRunningOneStays) {
  ASSERT_TRUE(startReady()) << daemon->log();
  RegisterWatch watch(port);
  const auto poses = truth(config_file);  // read while the calibration file is good

  // A key the calibration format does not know.
  writeText(calibration_file, replaced(good_calibration, "intrinsics_mode: fixed",
                                       "intrinsics_mode: fixed\ncolour: red"));
  daemon->signal(SIGHUP);
  ASSERT_TRUE(logShows(*daemon, "SIGHUP: configuration on disk refused, the running one stays"))
      << daemon->log();
  EXPECT_NE(daemon->log().find(calibration_file.string() + ":"), std::string::npos)
      << daemon->log();
  EXPECT_NE(daemon->log().find("key 'colour'"), std::string::npos) << daemon->log();
  expectTruth(pick(plc), poses, "after the refused calibration");

  // A calibration of another image size than the camera's: refused, naming the key.
  writeText(calibration_file, replaced(good_calibration, "width: 1920", "width: 1280"));
  daemon->signal(SIGHUP);
  ASSERT_TRUE(logShows(*daemon,
                       "key 'calibration': is for 1280x1200 images, but the camera "
                       "delivers 1920x1200"))
      << daemon->log();
  // A base_T_camera that is not a rigid transform.
  writeText(calibration_file, replaced(good_calibration,
                                       "xyz_mm_rpy_deg: {x: 500, y: 0, z: 720, roll: 179, "
                                       "pitch: 1.5, yaw: 90}",
                                       "matrix: [2,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]"));
  daemon->signal(SIGHUP);
  ASSERT_TRUE(logShows(*daemon, "base_T_camera")) << daemon->log();
  expectTruth(pick(plc), poses, "after three refused files");
  EXPECT_EQ(daemon->log().find("SIGHUP: applied"), std::string::npos) << daemon->log();

  watch.stop();
  EXPECT_EQ(watch.states(), (std::set<int>{1, 2}));
  EXPECT_EQ(watch.faults(), std::set<int>{0});
  EXPECT_LT(watch.maxBeatGapMs(), 500);
}

TEST_F(Reload, KeysThatNeedARestartAreNamedAndKeepTheirRunningValue) {
  ASSERT_TRUE(startReady()) << daemon->log();
  const int other_port = freePort();
  std::string text = readText(config_file);
  text = replaced(text, "port: " + std::to_string(port), "port: " + std::to_string(other_port));
  text = replaced(text, "grab_timeout_ms: 2000", "grab_timeout_ms: 1500");
  text = replaced(text, "noise_sigma: 2.0", "noise_sigma: 3.0");
  // Live: no PnP fit is this good, so every pick answers poor_detection.
  text = replaced(text, "max_reprojection_rms_px: 1.0", "max_reprojection_rms_px: 0.001");
  text = replaced(text, "level: info", "level: notice");
  writeText(config_file, text);
  daemon->signal(SIGHUP);
  ASSERT_TRUE(logShows(*daemon, "SIGHUP: applied between cycles")) << daemon->log();
  const std::string log = daemon->log();
  EXPECT_NE(log.find("SIGHUP: modbus.port (" + std::to_string(port) + " -> " +
                     std::to_string(other_port) +
                     ") changed: needs a restart, the running "
                     "value stays"),
            std::string::npos)
      << log;
  EXPECT_NE(log.find("SIGHUP: cycle.grab_timeout_ms (2000 -> 1500) changed: needs a restart"),
            std::string::npos)
      << log;
  EXPECT_NE(log.find("SIGHUP: camera.sim changed: needs a restart"), std::string::npos) << log;
  EXPECT_NE(log.find("cycle.max_reprojection_rms_px 0.001, log.level notice"), std::string::npos)
      << log;

  // Still served on the old port, and the live limit is in force.
  const auto r = pick(plc);
  ASSERT_TRUE(r) << daemon->log();
  EXPECT_EQ(r->code, cell::ResultCode::kPoorDetection) << daemon->log();
  Plc elsewhere(other_port);
  EXPECT_FALSE(elsewhere.connect());
  // log.level notice: the info line of each request is gone now, the warning stays.
  std::this_thread::sleep_for(milliseconds(200));
  EXPECT_EQ(daemon->log().find("Z info request", log.size()), std::string::npos) << daemon->log();
}

// The next pose the commissioning plan suggests (next_pose_*), or nullopt.
std::optional<std::vector<double>> nextPose(Plc& plc) {
  if (plc.reg(cell::reg::kNextPoseIndex) == 0xFFFF) return std::nullopt;
  const auto words = plc.read(cell::reg::kNextPose, 2 * cell::reg::kPoseValues);
  if (!words) return std::nullopt;
  std::vector<double> pose;
  for (std::size_t i = 0; i < words->size(); i += 2) {
    pose.push_back(cell::decodeFloat32({(*words)[i], (*words)[i + 1]}, cell::WordOrder::kAbcd));
  }
  return pose;
}

TEST_F(Reload, IsRefusedDuringASolveAndTheDaemonsOwnAcceptIsNoChangeFromOutside) {
  ASSERT_TRUE(startReady("min_samples: 15", "min_samples: 12")) << daemon->log();
  int recorded = 0;
  for (int attempt = 0; recorded < 12 && attempt < 40; ++attempt) {
    const auto pose = nextPose(plc);
    ASSERT_TRUE(pose) << "the plan ran out";
    const auto r = request(plc, cell::Command::kCaptureSample, 0, *pose);
    ASSERT_TRUE(r) << daemon->log();
    if (r->code == cell::ResultCode::kSuccess)
      ++recorded;
    else
      ASSERT_EQ(r->code, cell::ResultCode::kTargetNotFound) << daemon->log();
  }
  ASSERT_EQ(recorded, 12);
  const auto solve = request(plc, cell::Command::kSolve, 0);
  ASSERT_TRUE(solve && solve->code == cell::ResultCode::kSuccess) << daemon->log();
  const auto solve_started = Clock::now();
  daemon->signal(SIGHUP);
  ASSERT_TRUE(logShows(*daemon,
                       "SIGHUP: refused, nothing changed: a commissioning solve is "
                       "running") ||
              logShows(*daemon, "SIGHUP: applied", milliseconds(0)))
      << daemon->log();
  EXPECT_EQ(daemon->log().find("SIGHUP: applied"), std::string::npos)
      << "the solve ended after "
      << std::chrono::duration<double>(Clock::now() - solve_started).count()
      << " s, before the reload\n"
      << daemon->log();

  const auto deadline = Clock::now() + milliseconds(120000);
  while (plc.reg(cell::reg::kSolveState) != 2 && Clock::now() < deadline) {
    std::this_thread::sleep_for(milliseconds(50));
  }
  ASSERT_EQ(plc.reg(cell::reg::kSolveState), 2) << daemon->log();
  const auto accept = request(plc, cell::Command::kAcceptOverride, 0);  // whatever the verdict
  ASSERT_TRUE(accept && accept->code == cell::ResultCode::kSuccess) << daemon->log();
  const fs::path accepted = dir / "state" / "calibration.yaml";
  ASSERT_TRUE(logShows(*daemon, "now active: " + accepted.string())) << daemon->log();
  std::this_thread::sleep_for(kTwoChecks);
  EXPECT_EQ(daemon->log().find("on disk; not applied"), std::string::npos) << daemon->log();

  daemon->signal(SIGHUP);
  EXPECT_TRUE(logShows(
      *daemon, "SIGHUP: applied between cycles: calibration " + accepted.string() + " unchanged"))
      << daemon->log();
  // The accepted file is the one watched now.
  replaceFile(accepted, readText(accepted) + "# edited by hand\n");
  EXPECT_TRUE(logShows(*daemon, "calibration file " + accepted.string() + " was replaced"))
      << daemon->log();
  EXPECT_EQ(plc.state(), cell::CellState::kReady);
}

}  // namespace
}  // namespace pickcell::integration
