// The commissioning integration tests' PLC: pymodbus_commission.py spoken to line by line, and
// the checks the tests share (capture sets, calibration files, the simulated truth).
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <random>
#include <set>

#include <opencv2/imgcodecs.hpp>

#include "calibration/calibration_file.hpp"
#include "calibration/dataset.hpp"
#include "daemon_harness.hpp"
#include "service/daemon_config.hpp"

namespace pickcell::integration {


using Fields = std::map<std::string, std::string>;
using Files = std::map<std::string, std::string>;

inline constexpr auto kStart = milliseconds(60000);
inline constexpr auto kAnswer = milliseconds(30000);

inline constexpr std::uint16_t kLocate = 1;
inline constexpr std::uint16_t kCapture = 2;
inline constexpr std::uint16_t kSolve = 3;
inline constexpr std::uint16_t kAccept = 4;
inline constexpr std::uint16_t kRollback = 5;
inline constexpr std::uint16_t kCheckPose = 6;
inline constexpr std::uint16_t kTeachGrasp = 7;
inline constexpr std::uint16_t kClear = 8;
inline constexpr std::uint16_t kAcceptOverride = 9;

inline const fs::path kScript = fs::path(PICKCELL_SOURCE_DIR) / "tests/integration/pymodbus_commission.py";

inline bool havePymodbus() {
  return std::system("/usr/bin/python3 -c 'import pymodbus.client' 2>/dev/null") == 0;
}

#define REQUIRE_PYMODBUS()                                                             \
  if (!havePymodbus()) {                                                               \
    GTEST_SKIP() << "python3-pymodbus missing (tests/setup-debian.sh installs it)"; \
  }

inline double num(const Fields& f, const std::string& key) {
  const auto it = f.find(key);
  if (it == f.end()) return std::nan("");
  try {
    return std::stod(it->second);
  } catch (...) {
    return std::nan("");
  }
}

inline int code(const Fields& f) {
  const double c = num(f, "code");
  return std::isnan(c) ? -1 : static_cast<int>(c);
}

inline std::vector<double> values(const Fields& f, const std::string& key) {
  std::vector<double> out;
  const auto it = f.find(key);
  if (it == f.end()) return out;
  std::stringstream text(it->second);
  std::string item;
  while (std::getline(text, item, ',')) out.push_back(std::stod(item));
  return out;
}

inline std::string poseText(const std::vector<double>& pose) {
  std::ostringstream text;
  text.precision(17);
  for (double v : pose) text << " " << v;
  return text.str();
}

inline std::string describe(const Fields& f) {
  std::string text;
  for (const auto& [k, v] : f) text += k + "=" + v + " ";
  return text;
}

inline int rc(cell::ResultCode c) { return static_cast<int>(c); }

/// The pymodbus PLC (pymodbus_commission.py) on `port`.
class PyPlc {
 public:
  PyPlc(int port, const fs::path& dir, const std::string& name = "pyplc")
      : process_({"/usr/bin/python3", kScript.string(), "--port", std::to_string(port)},
                 dir / (name + ".err")) {
    const auto hello = process_.readLine(kStart);
    connected_ = hello && hello->find("connected=1") != std::string::npos;
  }
  ~PyPlc() { process_.writeLine("quit"); }
  PyPlc(const PyPlc&) = delete;
  PyPlc& operator=(const PyPlc&) = delete;

  bool connected() const { return connected_; }
  std::string stderrText() const { return process_.stderrText(); }

  /// One command, its answer; {"error": ...} when the script did not answer.
  Fields call(const std::string& command, milliseconds timeout = kAnswer) {
    if (!process_.writeLine(command)) return {{"error", "script_gone"}};
    const auto line = process_.readLine(timeout);
    if (!line) return {{"error", "no_answer_from_script"}};
    return parseFields(*line);
  }
  Fields request(std::uint16_t command, std::uint16_t job, const std::vector<double>& pose = {}) {
    std::string text = "request " + std::to_string(command) + " " + std::to_string(job);
    if (!pose.empty()) text += poseText(pose);
    return call(text);
  }
  Fields status() { return call("status"); }
  Fields comm() { return call("comm"); }

  /// Waits until `state` is no longer booting (0); returns the last status.
  Fields waitStarted(milliseconds timeout = kStart) {
    const auto deadline = Clock::now() + timeout;
    for (;;) {
      Fields s = status();
      if (!s.count("error") && num(s, "state") != 0) return s;
      if (Clock::now() > deadline) return s;
      std::this_thread::sleep_for(milliseconds(50));
    }
  }
  bool waitForState(int state, milliseconds timeout) {
    const auto deadline = Clock::now() + timeout;
    while (num(status(), "state") != state) {
      if (Clock::now() > deadline) return false;
      std::this_thread::sleep_for(milliseconds(20));
    }
    return true;
  }

 private:
  PipedProcess process_;
  bool connected_ = false;
};

struct CaptureRun {
  int recorded = 0;
  int not_found = 0;
  bool exhausted = false;  ///< no suggestion left
  Fields stopped;          ///< the answer that ended the run early (error or unexpected code)
  std::vector<double> ms;  ///< request-to-answer time of each recorded capture
  std::vector<double> last_pose;
};

/// Captures at the suggested poses (next_pose_*) until `count` are recorded, skipping poses
/// where the board is not found.
inline CaptureRun captureFollowingPlan(PyPlc& plc, int count) {
  CaptureRun run;
  while (run.recorded < count) {
    const Fields r = plc.call("capture_next");
    if (r.count("code") && r.at("code") == "none") {
      run.exhausted = true;
      return run;
    }
    if (code(r) == rc(cell::ResultCode::kSuccess)) {
      ++run.recorded;
      run.ms.push_back(num(r, "wait_ms"));
      run.last_pose = values(r, "pose");
    } else if (code(r) == rc(cell::ResultCode::kTargetNotFound)) {
      ++run.not_found;
    } else {
      run.stopped = r;
      return run;
    }
  }
  return run;
}

inline fs::path startConfig(const fs::path& dir, int port, const std::string& from = "",
                     const std::string& to = "") {
  return copyShippedSimCell(dir, port, from, to);
}

inline geometry::Transform truthCamera(const fs::path& config_file) {
  const service::DaemonConfig config = service::loadDaemonConfig(config_file);
  return *config.sim_base_T_camera;
}

inline void expectPickMatchesTruth(PyPlc& plc, const fs::path& config_file, std::uint16_t job,
                            double max_mm, double max_deg) {
  const service::DaemonConfig config = service::loadDaemonConfig(config_file);
  const auto truth = service::simulatedSetpoints(config, job);
  ASSERT_FALSE(truth.empty());
  const Fields r = plc.request(kLocate, job);
  ASSERT_EQ(code(r), rc(cell::ResultCode::kSuccess)) << describe(r);
  const Match m = nearestTruth(values(r, "setpoint"), truth);
  EXPECT_LT(m.mm, max_mm) << describe(r);
  EXPECT_LT(m.deg, max_deg) << describe(r);
}

inline std::optional<std::string> fileBytes(const fs::path& p) {
  std::error_code ec;
  if (!fs::exists(p, ec)) return std::nullopt;
  return readText(p);
}

/// Data rows of poses.csv (the lines after the header).
inline int posesRows(const fs::path& capture) {
  std::istringstream text(readText(capture / "poses.csv"));
  std::string line;
  int rows = -1;
  while (std::getline(text, line)) {
    if (!line.empty()) ++rows;
  }
  return std::max(rows, 0);
}

/// The capture set is a complete dataset: `pickcell calibrate`'s loader reads it, every row's
/// image exists and is a whole 8-bit image of the camera's size. Returns the number of rows.
inline int expectValidDataset(const fs::path& capture) {
  for (const char* name : {"target.yaml", "camera.yaml", "dataset.yaml", "poses.csv"}) {
    EXPECT_TRUE(fs::exists(capture / name)) << name;
  }
  const int rows = posesRows(capture);
  if (rows == 0) {  // the loader refuses a set without samples; the header is all there is
    EXPECT_EQ(readText(capture / "poses.csv").rfind("image,", 0), 0u);
    return 0;
  }
  calibration::Dataset dataset;
  try {
    dataset = calibration::loadDataset(capture);
  } catch (const std::exception& e) {
    ADD_FAILURE() << "loadDataset(" << capture << "): " << e.what();
    return -1;
  }
  EXPECT_EQ(static_cast<int>(dataset.entries.size()), rows);
  EXPECT_EQ(dataset.mount, calibration::Mount::kEyeToHand);
  for (const auto& entry : dataset.entries) {
    const fs::path image = entry.image.is_absolute() ? entry.image : capture / entry.image;
    EXPECT_TRUE(fs::exists(entry.image) || fs::exists(image)) << entry.image;
    const cv::Mat m = cv::imread(entry.image.string(), cv::IMREAD_UNCHANGED);
    EXPECT_FALSE(m.empty()) << entry.image << " does not load";
    if (m.empty()) continue;
    EXPECT_EQ(m.cols, 1920) << entry.image;
    EXPECT_EQ(m.rows, 1200) << entry.image;
    EXPECT_EQ(m.type(), CV_8UC1) << entry.image;
  }
  return rows;
}

/// Kills `daemon` with SIGKILL after `delay`, from its own thread.
class KillTimer {
 public:
  KillTimer(Process& daemon, milliseconds delay)
      : thread_([&daemon, delay, this] {
          std::this_thread::sleep_for(delay);
          daemon.signal(SIGKILL);
        }) {}
  ~KillTimer() { thread_.join(); }
  KillTimer(const KillTimer&) = delete;
  KillTimer& operator=(const KillTimer&) = delete;

 private:
  std::thread thread_;
};

inline double mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return v.empty() ? 0 : s / static_cast<double>(v.size());
}

// ---------------------------------------------------------------------------------------------

}  // namespace pickcell::integration
