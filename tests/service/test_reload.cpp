// What SIGHUP may change in a running pickcelld: the keys that need a restart are found by
// comparing the file as written (restartOnlyChanges), and the file of the calibration in service
// is watched for a change on disk (FileWatch). The reload itself, against the real daemon, is in
// tests/integration/test_reload.cpp.
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "io/atomic_file.hpp"
#include "service/cell_service.hpp"
#include "service/daemon_config.hpp"
#include "support/daemon_configs.hpp"
#include "support/temp_dir.hpp"

namespace pickcell::service {
namespace {

namespace fs = std::filesystem;
using pickcell::testing::TempDir;

DaemonConfig load(const TempDir& dir, const std::string& text) {
  dir.write("pickcelld.yaml", text + "state_directory: state\n");
  return loadDaemonConfig(dir / "pickcelld.yaml");
}

std::string replaced(std::string text, const std::string& from, const std::string& to) {
  const auto at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}

TEST(RestartOnlyChanges, LiveKeysAndTheSameFileNeedNoRestart) {
  TempDir dir;
  const std::string base =
      testing::minimalDaemonConfig() + "modbus: {port: 1502, bind: 127.0.0.1}\n";
  const DaemonConfig running = load(dir, base);
  EXPECT_TRUE(restartOnlyChanges(running, load(dir, base)).empty());
  // jobs, workspace, the RMS limit and the log level are applied live.
  const std::string live = replaced(base, "z: -100", "z: -120") +
                           "workspace: {max_tilt_deg: 30}\n"
                           "cycle: {max_reprojection_rms_px: 0.5}\nlog: {level: debug}\n";
  EXPECT_TRUE(restartOnlyChanges(running, load(dir, live)).empty());
  // Comments and layout are not changes.
  EXPECT_TRUE(restartOnlyChanges(
                  running, load(dir, "# a comment\n" +
                                         replaced(base, "modbus: {port: 1502, bind: 127.0.0.1}",
                                                  "modbus:\n  port: 1502\n  bind: 127.0.0.1")))
                  .empty());
}

TEST(RestartOnlyChanges, NamesEachKeyWithItsValues) {
  TempDir dir;
  const std::string base = testing::minimalDaemonConfig() + "modbus: {port: 1502}\n";
  const DaemonConfig running = load(dir, base);
  const std::string edited =
      replaced(replaced(base, "port: 1502", "port: 1503, max_clients: 2"), "cx: 320", "cx: 321") +
      "cycle: {grab_timeout_ms: 500}\n";
  const std::vector<std::string> changes = restartOnlyChanges(running, load(dir, edited));
  const std::vector<std::string> expected = {"camera.sim", "cycle.grab_timeout_ms (default -> 500)",
                                             "modbus.max_clients (default -> 2)",
                                             "modbus.port (1502 -> 1503)"};
  EXPECT_EQ(changes, expected);
  // A key taken out goes back to its default: that too needs a restart.
  const std::vector<std::string> removed =
      restartOnlyChanges(running, load(dir, testing::minimalDaemonConfig()));
  EXPECT_EQ(removed, std::vector<std::string>{"modbus.port (1502 -> default)"});
}

TEST(RestartOnlyChanges, StateDirectoryNeedsARestart) {
  TempDir dir;
  const DaemonConfig running = load(dir, testing::minimalDaemonConfig());
  dir.write("other.yaml", testing::minimalDaemonConfig() + "state_directory: elsewhere\n");
  const DaemonConfig moved = loadDaemonConfig(dir / "other.yaml");
  EXPECT_EQ(restartOnlyChanges(running, moved),
            std::vector<std::string>{"state_directory (state -> elsewhere)"});
}

void touchLater(const fs::path& path, const std::string& text) {
  // A new modification time even on file systems with coarse timestamps.
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  std::ofstream(path, std::ios::binary | std::ios::trunc) << text;
}

TEST(FileWatch, ReportsEachChangeOnceAndNothingWithoutOne) {
  TempDir dir;
  const fs::path file = dir / "calibration.yaml";
  dir.write("calibration.yaml", "first\n");
  FileWatch watch;
  watch.watch(file);
  EXPECT_EQ(watch.check(), std::nullopt);
  EXPECT_EQ(watch.check(), std::nullopt);

  io::writeFileAtomically(file, "second, longer\n");  // a rename: another inode
  const auto replaced_text = watch.check();
  ASSERT_TRUE(replaced_text);
  EXPECT_EQ(*replaced_text, "was replaced (another file, 6 -> 15 bytes)");
  EXPECT_EQ(watch.check(), std::nullopt) << "reported twice";

  watch.watch(file);
  touchLater(file, "third!!\n");  // the same inode, rewritten in place
  EXPECT_EQ(watch.check(),
            std::optional<std::string>("was rewritten (15 -> 8 bytes, new modification time)"));
  EXPECT_EQ(watch.check(), std::nullopt);

  fs::remove(file);
  const auto gone = watch.check();
  ASSERT_TRUE(gone);
  EXPECT_EQ(gone->rfind("is gone (", 0), 0u) << *gone;
  EXPECT_EQ(watch.check(), std::nullopt);

  watch.watch(file);  // as after a reload: the state now is the new baseline
  EXPECT_EQ(watch.check(), std::nullopt);
  dir.write("calibration.yaml", "back\n");
  EXPECT_EQ(watch.check(), std::optional<std::string>("is back"));
}

TEST(FileWatch, AnEmptyPathWatchesNothing) {
  FileWatch watch;
  EXPECT_EQ(watch.check(), std::nullopt);
  watch.watch({});
  EXPECT_EQ(watch.check(), std::nullopt);
}

}  // namespace
}  // namespace pickcell::service
