// kill -9 during commissioning against the real pickcelld: at any moment of a capture the set
// stays a valid dataset, and during accept/rollback the calibration files stay whole.
#include "commissioning_plc.hpp"

namespace pickcell::integration {
namespace {

/// What a kill left behind in the capture set: temporary files of an interrupted atomic write
/// and images that no row names yet (written, but poses.csv not yet replaced).
struct WriteEvidence {
  int temporaries = 0;
  int images_without_row = 0;
};
WriteEvidence writeEvidence(const fs::path& capture, int rows) {
  WriteEvidence e;
  for (const auto& entry : fs::recursive_directory_iterator(capture)) {
    const std::string name = entry.path().filename().string();
    if (name.find(".tmp-") != std::string::npos) ++e.temporaries;
    if (entry.path().parent_path().filename() == "images" && name.size() == 8 &&
        name.substr(4) == ".png" && std::stoi(name.substr(0, 4)) > rows) {
      ++e.images_without_row;
    }
  }
  return e;
}

TEST(Commissioning, KillDuringCaptureLeavesAValidDataset) {
  REQUIRE_PYMODBUS();
  ScratchDir dir;
  const fs::path capture = dir / "state" / "capture";
  const unsigned seed = std::random_device{}();
  SCOPED_TRACE("kill times from seed " + std::to_string(seed));
  std::mt19937 rng(seed);
  const std::string min_from = "min_samples: 15";
  const std::string min_to = "min_samples: 6";

  int acknowledged = 0;  // captures answered success, over all runs
  int in_doubt = 0;      // a kill may cut one capture after its write, before its answer
  int kills_in_a_write = 0;
  constexpr int kKills = 5;
  for (int round = 0; round <= kKills; ++round) {
    SCOPED_TRACE("run " + std::to_string(round));
    const int port = freePort();
    const fs::path config_file = startConfig(dir.path(), port, min_from, min_to);
    Process daemon(daemonArgs(config_file), dir / ("daemon-" + std::to_string(round) + ".log"));
    PyPlc plc(port, dir.path(), "pyplc-" + std::to_string(round));
    ASSERT_TRUE(plc.connected()) << daemon.log() << plc.stderrText();
    const Fields s = plc.waitStarted();
    ASSERT_EQ(num(s, "state"), 1) << describe(s) << daemon.log();

    // What the previous kill left: a dataset of which every acknowledged capture is part.
    const int count = static_cast<int>(num(plc.comm(), "sample_count"));
    const int rows = expectValidDataset(capture);
    EXPECT_EQ(count, rows);
    EXPECT_GE(count, acknowledged) << "an acknowledged capture was lost";
    EXPECT_LE(count, acknowledged + in_doubt);
    acknowledged = count;
    in_doubt = 0;

    if (round == kKills) {
      // The surviving set (topped up to min_samples) solves cleanly: every image belongs to
      // its pose; a stale image under a row would be an outlier or a failed solve.
      if (count < 6) {
        const CaptureRun more = captureFollowingPlan(plc, 6 - count);
        ASSERT_TRUE(more.stopped.empty()) << describe(more.stopped) << daemon.log();
      }
      const int total = std::max(count, 6);
      EXPECT_EQ(expectValidDataset(capture), total);
      ASSERT_EQ(code(plc.request(kSolve, 0)), 0);
      const Fields c = plc.call("wait_solve 60", milliseconds(70000));
      ASSERT_EQ(num(c, "solve_state"), 2) << describe(c);
      EXPECT_EQ(num(c, "used"), total) << describe(c) << daemon.log();
      EXPECT_EQ(num(c, "outliers"), 0) << describe(c);
      EXPECT_LT(num(c, "rms_px"), 0.5) << describe(c);
      std::cout << count << " captures survived " << kKills << " kills (" << kills_in_a_write
                << " of them inside a capture's file writes); solve of " << total << ": "
                << describe(c) << "\n";
      daemon.signal(SIGTERM);
      EXPECT_EQ(daemon.wait(milliseconds(10000)), 0) << daemon.log();
      break;
    }

    // Capture; kill at a random moment, every other run aimed at the end of a capture (where
    // the image and poses.csv are written): the mean capture time so far, less 0..150 ms.
    CaptureRun run = captureFollowingPlan(plc, 1);
    ASSERT_EQ(run.recorded, 1) << describe(run.stopped) << daemon.log();
    const bool aimed = round % 2 == 1;
    const int delay = aimed ? static_cast<int>(mean(run.ms)) -
                                  std::uniform_int_distribution<int>(0, 150)(rng)
                            : std::uniform_int_distribution<int>(100, 1500)(rng);
    {
      KillTimer timer(daemon, milliseconds(std::max(delay, 0)));
      const CaptureRun rest = captureFollowingPlan(plc, 1000);
      run.recorded += rest.recorded;
      run.stopped = rest.stopped;
    }
    ASSERT_EQ(daemon.wait(milliseconds(10000)), 128 + SIGKILL) << daemon.log();
    EXPECT_TRUE(run.stopped.count("error")) << "captures ended without the kill: "
                                            << describe(run.stopped);
    acknowledged += run.recorded;
    in_doubt = 1;
    // The files as the kill left them, before a restart could tidy them.
    const int rows_now = expectValidDataset(capture);
    EXPECT_GE(rows_now, acknowledged);
    EXPECT_LE(rows_now, acknowledged + in_doubt);
    const WriteEvidence e = writeEvidence(capture, rows_now);
    if (e.temporaries + e.images_without_row > 0) ++kills_in_a_write;
    std::cout << "run " << round << ": killed after " << delay << " ms"
              << (aimed ? " (aimed)" : "") << ", " << run.recorded
              << " captures acknowledged, " << rows_now << " rows, " << e.temporaries
              << " temporary files, " << e.images_without_row << " images without a row\n";
  }
}

// ---------------------------------------------------------------------------------------------

TEST(Commissioning, KillDuringAcceptKeepsTheOldOrNewCalibrationWhole) {
  REQUIRE_PYMODBUS();
  ScratchDir dir;
  const fs::path state = dir / "state";
  const unsigned seed = std::random_device{}();
  SCOPED_TRACE("kill delays from seed " + std::to_string(seed));
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> delay_ms(0, 250);
  const std::string min_from = "min_samples: 15";
  const std::string min_to = "min_samples: 6";
  const geometry::Transform truth = truthCamera(startConfig(dir.path(), freePort()));

  bool accepted = false;  // an accept was acknowledged: calibration.yaml must exist from then on
  constexpr int kKills = 4;
  int kills_after_accept = 0;
  int kills_in_a_write = 0;
  for (int round = 0; round <= kKills; ++round) {
    SCOPED_TRACE("run " + std::to_string(round));
    const int port = freePort();
    const fs::path config_file = startConfig(dir.path(), port, min_from, min_to);
    Process daemon(daemonArgs(config_file), dir / ("daemon-" + std::to_string(round) + ".log"));
    PyPlc plc(port, dir.path(), "pyplc-" + std::to_string(round));
    ASSERT_TRUE(plc.connected()) << daemon.log() << plc.stderrText();
    const Fields s = plc.waitStarted();
    ASSERT_EQ(num(s, "state"), 1) << describe(s) << daemon.log();

    // The restarted daemon serves the calibration the files hold, and picks with it.
    const auto active = fileBytes(state / "calibration.yaml");
    const Fields c = plc.comm();
    // A kept copy of the configuration's calibration as the active file: the configuration's.
    const bool accepted_active = active && active->rfind("# pickcelld: kept for rollback", 0) != 0;
    EXPECT_EQ(num(c, "source"), accepted_active ? 2 : 1) << describe(c);
    if (accepted) {
      EXPECT_TRUE(active) << "an acknowledged accept was lost";
    }
    {
      SCOPED_TRACE("pick after the restart");
      expectPickMatchesTruth(plc, config_file, 1, 2.0, 0.2);
    }
    if (round == kKills) {
      daemon.signal(SIGTERM);
      EXPECT_EQ(daemon.wait(milliseconds(10000)), 0) << daemon.log();
      break;
    }
    if (round == 0) {
      // A first accepted calibration, so that accept has one to replace and rollback one to
      // return to.
      const CaptureRun first = captureFollowingPlan(plc, 7);
      ASSERT_EQ(first.recorded, 7) << describe(first.stopped);
      ASSERT_EQ(code(plc.request(kSolve, 0)), 0);
      ASSERT_EQ(num(plc.call("wait_solve 60", milliseconds(70000)), "solve_state"), 2);
      ASSERT_EQ(code(plc.request(kAcceptOverride, 0)), 0) << daemon.log();
      accepted = true;
    }
    const auto active_before = fileBytes(state / "calibration.yaml");
    const auto previous_before = fileBytes(state / "calibration.previous.yaml");
    ASSERT_TRUE(active_before);

    // A new capture each run, so that each solve gives a calibration of its own.
    const CaptureRun run = captureFollowingPlan(plc, 1);
    ASSERT_EQ(run.recorded, 1) << describe(run.stopped);
    ASSERT_EQ(code(plc.request(kSolve, 0)), 0);
    const Fields solved = plc.call("wait_solve 60", milliseconds(70000));
    ASSERT_EQ(num(solved, "solve_state"), 2) << describe(solved) << daemon.log();

    // accept_override, then rollback after rollback, until the kill.
    const int delay = delay_ms(rng);
    Fields churn;
    {
      KillTimer timer(daemon, milliseconds(delay));
      churn = plc.call("churn 10", milliseconds(20000));
    }
    ASSERT_EQ(daemon.wait(milliseconds(10000)), 128 + SIGKILL) << daemon.log();
    EXPECT_TRUE(churn.count("error")) << "accept/rollback ended without the kill: "
                                      << describe(churn);
    const int ops = std::isnan(num(churn, "ops")) ? 0 : static_cast<int>(num(churn, "ops"));
    if (ops >= 1) ++kills_after_accept;

    // Both files are whole calibrations: the old content, or the one new calibration.
    const auto active_now = fileBytes(state / "calibration.yaml");
    const auto previous_now = fileBytes(state / "calibration.previous.yaml");
    std::set<std::string> fresh;
    for (const auto& now : {active_now, previous_now}) {
      if (now && now != active_before && now != previous_before) fresh.insert(*now);
    }
    EXPECT_LE(fresh.size(), 1u) << "more than one new calibration content appeared";
    ASSERT_TRUE(active_now) << "calibration.yaml vanished";
    EXPECT_TRUE(active_now == active_before || fresh.count(*active_now))
        << "calibration.yaml is neither the old nor the new calibration";
    EXPECT_TRUE(previous_now) << "calibration.previous.yaml vanished";
    int temporaries = 0;  // of an interrupted atomic write: the kill came inside one
    for (const auto& entry : fs::directory_iterator(state)) {
      if (entry.path().filename().string().find(".tmp-") != std::string::npos) ++temporaries;
    }
    // accept and rollback write two files, one after the other: equal files mean the kill came
    // between the two writes.
    const bool between_writes = active_now && previous_now && *active_now == *previous_now;
    if (temporaries > 0 || between_writes) ++kills_in_a_write;
    std::cout << "run " << round << ": killed after " << delay << " ms, " << ops
              << " accept/rollback acknowledged; calibration.yaml is the "
              << (active_now == active_before ? "old" : "new") << " one, " << temporaries
              << " temporary files" << (between_writes ? ", killed between the two writes" : "")
              << "\n";
    for (const char* name : {"calibration.yaml", "calibration.previous.yaml"}) {
      if (!fs::exists(state / name)) continue;
      try {
        const auto record = calibration::readCalibrationFile(state / name);
        EXPECT_EQ(record.mount, calibration::Mount::kEyeToHand) << name;
        EXPECT_LT(geometry::translationDistance(record.robot_T_camera, truth), 2.0) << name;
        EXPECT_LT(geometry::rotationAngleDeg(record.robot_T_camera, truth), 0.2) << name;
      } catch (const std::exception& e) {
        ADD_FAILURE() << name << " does not parse after the kill: " << e.what() << "\n"
                      << readText(state / name);
      }
    }
  }
  std::cout << kills_after_accept << " of " << kKills
            << " kills landed among the rollbacks after an acknowledged accept, "
            << kills_in_a_write << " inside an accept's or rollback's writes\n";
}
// ---------------------------------------------------------------------------------------------

}  // namespace
}  // namespace pickcell::integration
