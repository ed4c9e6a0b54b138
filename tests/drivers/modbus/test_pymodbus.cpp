// An independent client (pymodbus 3.0.0, Debian's python3-pymodbus) drives the real server.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <array>
#include <atomic>
#include <cstdio>
#include <string>
#include <thread>

#include "modbus/modbus_server.hpp"

namespace pickcell::drivers {
namespace {

// Debian's interpreter: python3-pymodbus installs for it, not for other pythons on PATH.
constexpr const char* kPython = "/usr/bin/python3";

int run(const std::string& command, std::string& output) {
  FILE* pipe = ::popen((command + " 2>&1").c_str(), "r");
  if (pipe == nullptr) return -1;
  std::array<char, 256> buf{};
  while (std::fgets(buf.data(), buf.size(), pipe) != nullptr) output += buf.data();
  const int status = ::pclose(pipe);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

TEST(Pymodbus, IndependentClientRunsTheHandshake) {
  std::string probe;
  if (run(std::string(kPython) + " -c 'import pymodbus.client'", probe) != 0) {
    GTEST_SKIP() << "python3-pymodbus missing (tests/setup-debian.sh installs it): " << probe;
  }
  cell::RegisterBank bank;
  ModbusServerConfig config;
  config.port = 0;
  ModbusServer server(config, bank);
  server.start();
  bank.publishState(cell::CellState::kReady);
  std::atomic<bool> stop{false};
  std::thread cycle([&] {
    std::uint64_t seen = 0;
    while (!stop) {
      const auto request = bank.waitForRequest(seen, std::chrono::milliseconds(20));
      if (!request) continue;
      seen = request->generation;
      if (!bank.beginRequest(*request)) continue;
      cell::CycleResult r;
      r.response_id = request->request_id;
      r.generation = request->generation;
      r.command = request->command;
      r.job = request->job;
      r.code =
          request->base_T_flange ? cell::ResultCode::kSuccess : cell::ResultCode::kInvalidRobotPose;
      if (request->base_T_flange) {
        r.base_T_flange = *request->base_T_flange;
        r.base_T_flange.translation().x() += 100.0;
      }
      bank.publishResult(r);
    }
  });
  std::string output;
  const int code = run(std::string(kPython) + " " + PICKCELL_PYMODBUS_SCRIPT + " --port " +
                           std::to_string(server.port()),
                       output);
  stop = true;
  cycle.join();
  EXPECT_EQ(code, 0) << output;
  EXPECT_NE(output.find("all checks passed"), std::string::npos) << output;
}

}  // namespace
}  // namespace pickcell::drivers
