// The real pickcelld process on loopback, driven as a PLC would: setpoints against the rendered
// scene's truth (sim and file cameras), heartbeat, handshake rules and result codes, an
// independent client (pymodbus), the simulated PLC tool, start-up errors and camera recovery.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include <opencv2/imgcodecs.hpp>

#include "service/daemon_config.hpp"
#include "daemon_harness.hpp"
#include "sim/render.hpp"

namespace pickcell::integration {
namespace {

constexpr double kMaxErrorMm = 0.2;
constexpr double kMaxErrorDeg = 0.02;
constexpr auto kStart = milliseconds(20000);
constexpr auto kCycle = milliseconds(10000);

std::uint16_t locate(Plc& plc, std::uint16_t job) {
  return plc.sendRequest(static_cast<std::uint16_t>(cell::Command::kLocateAndPick), job);
}

void expectMatchesTruth(const Plc::Result& r, const std::vector<geometry::Transform>& truth) {
  ASSERT_EQ(r.code, cell::ResultCode::kSuccess);
  const Match m = nearestTruth(r.setpoint, truth);
  EXPECT_LT(m.mm, kMaxErrorMm) << "truth pose " << m.index;
  EXPECT_LT(m.deg, kMaxErrorDeg) << "truth pose " << m.index;
  EXPECT_GT(r.rms_px, 0.0);
  EXPECT_LT(r.rms_px, 0.5);
}

TEST(Service, SimCellAnswersTheTruthAndKeepsTheHandshakeRules) {
  ScratchDir dir;
  const int port = freePort();
  const fs::path config_file = copyShippedSimCell(dir.path(), port);
  const service::DaemonConfig config = service::loadDaemonConfig(config_file);
  Process daemon(daemonArgs(config_file), dir / "daemon.log");
  Plc plc(port);
  ASSERT_TRUE(plc.connect(kStart)) << daemon.log();
  ASSERT_TRUE(plc.waitForState(cell::CellState::kReady, kStart)) << daemon.log();

  // Status block: map version, encoding as configured, no fault.
  const auto status = plc.read(cell::reg::kStatusBase, cell::reg::kStatusEnd);
  ASSERT_TRUE(status);
  EXPECT_EQ((*status)[cell::reg::kMapVersion], cell::kRegisterMapVersion);
  EXPECT_EQ((*status)[cell::reg::kFaultCode], 0);
  EXPECT_EQ((*status)[cell::reg::kHeartbeatPeriodMs], 100);

  // Setpoints of both jobs match base_T_camera * camera_T_target * work_T_flange of the scene.
  for (std::uint16_t job : {1, 2, 1}) {
    const auto truth = service::simulatedSetpoints(config, job);
    ASSERT_EQ(truth.size(), 5u);
    const std::uint16_t id = locate(plc, job);
    const auto r = plc.waitForResult(id, kCycle);
    ASSERT_TRUE(r) << daemon.log();
    EXPECT_EQ(r->command, 1);
    EXPECT_EQ(r->job, job);
    expectMatchesTruth(*r, truth);
  }

  // Heartbeat: period 100 ms.
  const std::uint16_t beat0 = plc.reg(cell::reg::kHeartbeat);
  std::this_thread::sleep_for(milliseconds(600));
  const int beats = static_cast<std::uint16_t>(plc.reg(cell::reg::kHeartbeat) - beat0);
  EXPECT_GE(beats, 3);
  EXPECT_LE(beats, 9);

  // Unknown command and unknown job: answered with their codes, setpoint zero.
  {
    const std::uint16_t id = plc.sendRequest(99, 1);
    const auto r = plc.waitForResult(id, kCycle);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->code, cell::ResultCode::kUnknownCommand);
    EXPECT_EQ(r->setpoint, std::vector<double>(6, 0.0));
  }
  {
    const std::uint16_t id = locate(plc, 99);
    const auto r = plc.waitForResult(id, kCycle);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->code, cell::ResultCode::kUnknownJob);
    EXPECT_EQ(r->job, 99);
  }

  // A request written while busy is answered busy; the service is ready again afterwards.
  {
    const std::uint16_t first = locate(plc, 1);
    ASSERT_TRUE(plc.waitForState(cell::CellState::kBusy, kCycle));
    const std::uint16_t second = locate(plc, 1);
    ASSERT_EQ(second, static_cast<std::uint16_t>(first + 1));
    const auto r = plc.waitForResult(second, kCycle);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->code, cell::ResultCode::kBusy);
    EXPECT_TRUE(plc.waitForState(cell::CellState::kReady, kCycle));
    const std::uint16_t third = locate(plc, 1);
    const auto ok = plc.waitForResult(third, kCycle);
    ASSERT_TRUE(ok);
    expectMatchesTruth(*ok, service::simulatedSetpoints(config, 1));
  }

  // Writes to read-only or unmapped registers: exception 02, nothing changed.
  {
    const auto before =
        plc.read(cell::reg::kResultBase, cell::reg::kResultEnd - cell::reg::kResultBase);
    ASSERT_TRUE(before);
    EXPECT_FALSE(plc.writeSingle(cell::reg::kState, 3));
    EXPECT_EQ(plc.last_errno, EMBXILADD);
    EXPECT_FALSE(plc.write(cell::reg::kResponseId, {1, 2}));
    EXPECT_EQ(plc.last_errno, EMBXILADD);
    EXPECT_FALSE(plc.writeSingle(50, 1));
    EXPECT_EQ(plc.last_errno, EMBXILADD);
    // A write spanning the request block and beyond it is refused whole.
    const std::uint16_t job_before = plc.reg(cell::reg::kJob);
    EXPECT_FALSE(plc.write(cell::reg::kRequestEnd - 2, {5, 5, 5}));
    EXPECT_EQ(plc.last_errno, EMBXILADD);
    EXPECT_EQ(plc.reg(cell::reg::kJob), job_before);
    EXPECT_EQ(plc.state(), cell::CellState::kReady);
    const auto after =
        plc.read(cell::reg::kResultBase, cell::reg::kResultEnd - cell::reg::kResultBase);
    EXPECT_EQ(before, after);
  }

  daemon.signal(SIGTERM);
  EXPECT_EQ(daemon.wait(milliseconds(10000)), 0) << daemon.log();
  const std::string log = daemon.log();
  EXPECT_NE(log.find("Z info request"), std::string::npos) << log;
  EXPECT_NE(log.find("Z notice pickcelld stopped"), std::string::npos) << log;
}

TEST(Service, IndependentPymodbusClient) {
  std::string probe_log;
  if (std::system("/usr/bin/python3 -c 'import pymodbus.client' 2>/dev/null") != 0) {
    GTEST_SKIP() << "python3-pymodbus missing (tests/setup-debian.sh installs it)";
  }
  ScratchDir dir;
  const int port = freePort();
  const fs::path config_file = copyShippedSimCell(dir.path(), port);
  const service::DaemonConfig config = service::loadDaemonConfig(config_file);
  Process daemon(daemonArgs(config_file), dir / "daemon.log");
  std::vector<std::string> args = {"/usr/bin/python3", PICKCELL_PYMODBUS_PLC, "--port",
                                   std::to_string(port)};
  for (const auto& t : service::simulatedSetpoints(config, 1)) {
    const std::vector<double> v = geometry::toValues(geometry::PoseConvention::kXyzMmRpyDeg, t);
    std::string text;
    for (double x : v) text += (text.empty() ? "" : ",") + std::to_string(x);
    args.push_back("--truth");
    args.push_back(text);
  }
  Process client(args, dir / "client.log");
  const auto code = client.wait(milliseconds(40000));
  EXPECT_EQ(code, 0) << client.log() << "\n" << daemon.log();
  EXPECT_NE(client.log().find("all checks passed"), std::string::npos) << client.log();
  daemon.signal(SIGTERM);
  EXPECT_EQ(daemon.wait(milliseconds(10000)), 0) << daemon.log();
}

TEST(Service, SimulatedPlcToolPrintsSetpointsBesideTheTruth) {
  ScratchDir dir;
  const int port = freePort();
  const fs::path config_file = copyShippedSimCell(dir.path(), port);
  Process daemon(daemonArgs(config_file), dir / "daemon.log");
  Plc plc(port);
  ASSERT_TRUE(plc.connect(kStart)) << daemon.log();
  Process tool({PICKCELL_SIM_PLC_BINARY, "--config", config_file.string(), "--port",
                std::to_string(port), "--cycles", "3"},
               dir / "tool.log");
  EXPECT_EQ(tool.wait(milliseconds(40000)), 0) << tool.log() << daemon.log();
  const std::string out = tool.log();
  EXPECT_NE(out.find("3 of 3 cycles good"), std::string::npos) << out;
  EXPECT_NE(out.find("truth"), std::string::npos) << out;
  daemon.signal(SIGINT);
  EXPECT_EQ(daemon.wait(milliseconds(10000)), 0) << daemon.log();
}

TEST(Service, FileCameraAnswersTheTruthAndRecoversFromALostCamera) {
  ScratchDir dir;
  const int port = freePort();
  // Render the sim cell's scenes into images and serve them with the file camera instead.
  const fs::path sim_file = copyShippedSimCell(dir.path(), port);
  const service::DaemonConfig sim = service::loadDaemonConfig(sim_file);
  const fs::path images = dir / "images";
  fs::create_directories(images);
  const sim::PixelRayGrid rays(sim.camera.sim.intrinsics);
  std::mt19937_64 rng(7);
  std::vector<geometry::Transform> truth;
  for (std::size_t i = 0; i < sim.camera.sim.camera_T_targets.size(); ++i) {
    const auto& camera_T_target = sim.camera.sim.camera_T_targets[i];
    const cv::Mat image =
        sim::renderTarget(rays, sim.camera.sim.target, camera_T_target, {}, rng);
    ASSERT_TRUE(cv::imwrite((images / ("frame_" + std::to_string(i) + ".png")).string(), image));
    truth.push_back(sim.calibration->base_T_camera * camera_T_target * sim.jobs[0].work_T_flange);
  }
  std::string text = readText(sim_file);
  const std::size_t camera_begin = text.find("camera:\n");
  const std::size_t camera_end = text.find("\n# Written by");
  ASSERT_NE(camera_begin, std::string::npos);
  ASSERT_NE(camera_end, std::string::npos);
  text.replace(camera_begin, camera_end - camera_begin,
               "camera:\n  driver: file\n  file: {path: images, loop: true}\n");
  writeText(dir / "file-cell.yaml", text);

  Process daemon(daemonArgs(dir / "file-cell.yaml"), dir / "daemon.log");
  Plc plc(port);
  ASSERT_TRUE(plc.connect(kStart)) << daemon.log();
  ASSERT_TRUE(plc.waitForState(cell::CellState::kReady, kStart)) << daemon.log();
  for (int k = 0; k < 3; ++k) {
    const auto r = plc.waitForResult(locate(plc, 1), kCycle);
    ASSERT_TRUE(r) << daemon.log();
    expectMatchesTruth(*r, truth);
  }

  // The camera goes away: the request is answered camera_fault and the cell shows the fault.
  fs::rename(images, dir / "images.away");
  {
    const auto r = plc.waitForResult(locate(plc, 1), kCycle);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->code, cell::ResultCode::kCameraFault);
    EXPECT_EQ(plc.state(), cell::CellState::kFault);
    EXPECT_EQ(plc.reg(cell::reg::kFaultCode),
              static_cast<std::uint16_t>(cell::ResultCode::kCameraFault));
    // While in fault, requests are answered at once with the fault.
    const auto again = plc.waitForResult(locate(plc, 1), kCycle);
    ASSERT_TRUE(again);
    EXPECT_EQ(again->code, cell::ResultCode::kCameraFault);
  }
  // The heartbeat keeps going in fault: alive, but cannot pick.
  const std::uint16_t beat0 = plc.reg(cell::reg::kHeartbeat);
  std::this_thread::sleep_for(milliseconds(300));
  EXPECT_NE(plc.reg(cell::reg::kHeartbeat), beat0);

  // It comes back: the cell returns to ready by itself and picks again.
  fs::rename(dir / "images.away", images);
  ASSERT_TRUE(plc.waitForState(cell::CellState::kReady, milliseconds(10000))) << daemon.log();
  EXPECT_EQ(plc.reg(cell::reg::kFaultCode), 0);
  const auto r = plc.waitForResult(locate(plc, 1), kCycle);
  ASSERT_TRUE(r);
  expectMatchesTruth(*r, truth);

  daemon.signal(SIGTERM);
  EXPECT_EQ(daemon.wait(milliseconds(10000)), 0);
  const std::string log = daemon.log();
  EXPECT_NE(log.find("Z warning status: fault: camera_fault"), std::string::npos) << log;
}

struct StartupCase {
  const char* name;
  const char* from;  // regex on the shipped config ("" = none)
  const char* to;
  int exit_code;
  const char* message;  // expected in the log
};

class StartupError : public ::testing::TestWithParam<StartupCase> {};

TEST_P(StartupError, ExitsWithTheCodeAndNamesTheProblem) {
  const StartupCase& c = GetParam();
  ScratchDir dir;
  const int port = freePort();
  const fs::path config_file = copyShippedSimCell(dir.path(), port, c.from, c.to);
  Process daemon(daemonArgs(config_file), dir / "daemon.log");
  EXPECT_EQ(daemon.wait(milliseconds(20000)), c.exit_code) << daemon.log();
  const std::string log = daemon.log();
  EXPECT_NE(log.find(c.message), std::string::npos) << log;
  EXPECT_NE(log.find("Z error "), std::string::npos) << log;
  // It never listened.
  Plc plc(port);
  EXPECT_FALSE(plc.connect());
}

INSTANTIATE_TEST_SUITE_P(
    Cases, StartupError,
    ::testing::Values(
        StartupCase{"unknown_key", "modbus:\n", "modbus:\n  prot: 1\n", 2, "key 'modbus.prot'"},
        StartupCase{"wrong_type", "heartbeat_period_ms: 100", "heartbeat_period_ms: often", 2,
                    "key 'modbus.heartbeat_period_ms'"},
        StartupCase{"missing_calibration", "calibration: sim-calibration.yaml",
                    "calibration: gone.yaml", 2, "key 'calibration'"},
        StartupCase{"impossible_workspace", "max: \\[800, 400, 400\\]", "max: [800, 400, -400]", 2,
                    "key 'workspace.max'"},
        StartupCase{"bad_word_order", "float_word_order: ABCD", "float_word_order: DCBA", 2,
                    "key 'modbus.float_word_order'"}),
    [](const ::testing::TestParamInfo<StartupCase>& param) {
      return std::string(param.param.name);
    });

TEST(Service, UsageAndMissingFileAreConfigErrors) {
  ScratchDir dir;
  {
    Process p({PICKCELLD_BINARY}, dir / "a.log");
    EXPECT_EQ(p.wait(milliseconds(10000)), 2);
    EXPECT_NE(p.log().find("--config FILE is required"), std::string::npos) << p.log();
  }
  {
    Process p({PICKCELLD_BINARY, "--config", (dir / "absent.yaml").string()}, dir / "b.log");
    EXPECT_EQ(p.wait(milliseconds(10000)), 2);
    EXPECT_NE(p.log().find("absent.yaml"), std::string::npos) << p.log();
  }
  {
    const fs::path config_file = copyShippedSimCell(dir.path(), freePort());
    Process p({PICKCELLD_BINARY, "--config", config_file.string(), "--check"}, dir / "c.log");
    EXPECT_EQ(p.wait(milliseconds(10000)), 0) << p.log();
    EXPECT_NE(p.log().find("configuration OK"), std::string::npos) << p.log();
  }
}

TEST(Service, PortInUseIsARuntimeFailure) {
  ScratchDir dir;
  // Hold the port with a listening socket of our own.
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)), 0);
  ASSERT_EQ(::listen(fd, 1), 0);
  socklen_t len = sizeof(addr);
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len);
  const fs::path config_file = copyShippedSimCell(dir.path(), ntohs(addr.sin_port));
  Process daemon(daemonArgs(config_file), dir / "daemon.log");
  EXPECT_EQ(daemon.wait(milliseconds(20000)), 1) << daemon.log();
  EXPECT_NE(daemon.log().find("Z error Modbus server"), std::string::npos) << daemon.log();
  ::close(fd);
}

}  // namespace
}  // namespace pickcell::integration
