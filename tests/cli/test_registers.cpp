// `pickcell registers`: the register map in CSV and Markdown, shaped by a configuration's
// modbus keys, and refusing bad formats and bad keys with the key path.
#include <gtest/gtest.h>

#include <sstream>
#include <string>

#include "cli/commands.hpp"
#include "support/daemon_configs.hpp"
#include "support/temp_dir.hpp"

namespace pickcell::cli {
namespace {

using pickcell::testing::TempDir;

std::string minimalConfig() { return testing::minimalDaemonConfig(); }

TEST(RegistersCommand, PrintsTheMapWithTheConfiguredFormat) {
  std::ostringstream out;
  std::ostringstream err;
  const Console console{out, err, false};
  ASSERT_EQ(run({"registers"}, console, "test"), 0) << err.str();
  EXPECT_NE(out.str().find("setpoint_x"), std::string::npos) << out.str();
  EXPECT_NE(out.str().find("camera_fault"), std::string::npos) << out.str();

  TempDir dir;
  dir.write("pickcelld.yaml", minimalConfig() +
                                  "modbus: {pose_convention: xyz_m_rotvec_rad, value_encoding: "
                                  "scaled_int32}\n");
  std::ostringstream md;
  const Console md_console{md, err, false};
  ASSERT_EQ(run({"registers", "--format", "md", "--config", (dir / "pickcelld.yaml").string()},
                md_console, "test"),
            0)
      << err.str();
  EXPECT_NE(md.str().find("| "), std::string::npos);
  EXPECT_NE(md.str().find("setpoint_rx"), std::string::npos) << md.str();
  EXPECT_EQ(md.str().find("setpoint_roll"), std::string::npos);

  // The commissioning block, the command codes and the verdicts follow the map and result codes.
  for (const char* name : {"calib_sample_count", "next_pose_rx", "capture_sample", "clear_samples",
                           "insufficient_depth_spread", "verdict_not_ok"}) {
    EXPECT_NE(md.str().find(name), std::string::npos) << name;
  }
  EXPECT_LT(md.str().find("| 2 | capture_sample |"), md.str().find("| 3 | insufficient_depth"));

  std::ostringstream bad;
  const Console bad_console{bad, err, false};
  EXPECT_EQ(run({"registers", "--format", "xml"}, bad_console, "test"), 2);
  dir.write("bad.yaml", minimalConfig() + "modbus: {float_word_order: BADC}\n");
  EXPECT_EQ(run({"registers", "--config", (dir / "bad.yaml").string()}, bad_console, "test"), 2);
  EXPECT_NE(err.str().find("modbus.float_word_order"), std::string::npos) << err.str();
}

}  // namespace
}  // namespace pickcell::cli
