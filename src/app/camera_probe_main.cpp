// pickcell-camera-probe: opens the camera of a configuration file (a pickcelld.yaml, or a file
// holding only its camera: section), grabs frames and prints the status and timing of each; for
// commissioning and for measuring grab latency. See its --help.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "camera/camera.hpp"
#include "camera/camera_config.hpp"
#include "camera/fake_gige_server.hpp"
#include "io/command_line.hpp"

namespace {

using namespace pickcell::camera;
using Clock = std::chrono::steady_clock;

struct Options {
  std::string config_path;
  int count = 10;
  std::filesystem::path save_dir;
  bool serve_fake = false;
};

double msSince(Clock::time_point start, Clock::time_point end = Clock::now()) {
  return std::chrono::duration<double, std::milli>(end - start).count();
}

const pickcell::io::CommandSpec& spec() {
  static const pickcell::io::CommandSpec spec{
      "pickcell-camera-probe",
      {"[OPTION]... CONFIG.yaml [COUNT]"},
      "Opens the camera of CONFIG.yaml (a pickcelld configuration: its camera: section;\n"
      "or a file holding only that section), grabs COUNT frames (default 10) and prints\n"
      "the status, grab time and frame id of each, then the minimum, median and maximum\n"
      "grab time. For commissioning a camera and measuring its grab latency.\n",
      {},
      {{"save", "DIR", "also write every good frame to DIR/frame_NNNN.png"},
       {"serve-fake-gige", "",
        "start Aravis' GigE Vision simulator on 127.0.0.1 in this process, to check a setup "
        "without a camera (with driver: gige, gige: {id: 127.0.0.1, packet_size: 1400})"}},
      {},
      {{"0", "every grab delivered a frame"},
       {"1", "a grab failed (timeout, disconnected, ...)"},
       {"2", "usage or configuration error, or the camera cannot be opened"}}};
  return spec;
}

Options optionsOf(const pickcell::io::ParsedArgs& parsed) {
  using pickcell::io::UsageError;
  Options o;
  if (parsed.positional.empty()) throw UsageError(parsed.command, "missing CONFIG.yaml");
  if (parsed.positional.size() > 2) {
    throw UsageError(parsed.command, "unexpected argument '" + parsed.positional[2] + "'");
  }
  o.config_path = parsed.positional[0];
  if (parsed.positional.size() == 2) {
    o.count = static_cast<int>(
        pickcell::io::parseInteger(parsed.command, "COUNT", parsed.positional[1], 1, 1000000));
  }
  o.save_dir = parsed.value("save").value_or("");
  o.serve_fake = parsed.flag("serve-fake-gige");
  return o;
}

// Opens the configured camera and prints what it is and how long opening took.
std::unique_ptr<Camera> openCamera(const std::string& config_path) {
  const CameraConfig config = loadCameraConfigFile(config_path);
  const auto open_start = Clock::now();
  std::unique_ptr<Camera> camera = makeCamera(config);
  const double open_ms = msSince(open_start);
  const CameraInfo info = camera->info();
  std::printf("driver %s, device '%s', model '%s', %dx%d %s, exposure %.0f us, opened in %.1f ms\n",
              info.driver.c_str(), info.device.c_str(), info.model.c_str(), info.width, info.height,
              info.pixel_format.c_str(), info.exposure_us, open_ms);
  return camera;
}

// Grab `index`: prints its status and timing, saves the frame with --save. Returns the grab time
// (ms) of a good frame.
std::optional<double> probeOnce(Camera& camera, int index, const std::filesystem::path& save_dir) {
  const auto start = Clock::now();
  const GrabResult r = camera.grab(std::chrono::milliseconds(2000));
  const auto end = Clock::now();
  const double ms = msSince(start, end);
  const double age_ms = r.ok() ? msSince(r.timestamp, end) : 0;
  std::printf("grab %3d: %-12s %7.2f ms  frame %llu  device id %llu  age %.2f ms %s\n", index,
              std::string(grabStatusName(r.status)).c_str(), ms,
              static_cast<unsigned long long>(r.frame_counter),
              static_cast<unsigned long long>(r.device_frame_id), age_ms, r.message.c_str());
  if (!r.ok()) return std::nullopt;
  if (!save_dir.empty()) {
    char name[32];
    std::snprintf(name, sizeof name, "frame_%04d.png", index);
    cv::imwrite((save_dir / name).string(), r.image);
  }
  return ms;
}

int run(const Options& opt) {
  std::unique_ptr<FakeGigeServer> server;
  if (opt.serve_fake) server = std::make_unique<FakeGigeServer>();
  const std::unique_ptr<Camera> camera = openCamera(opt.config_path);
  if (!opt.save_dir.empty()) std::filesystem::create_directories(opt.save_dir);

  std::vector<double> times;
  for (int i = 0; i < opt.count; ++i) {
    if (const std::optional<double> ms = probeOnce(*camera, i, opt.save_dir)) times.push_back(*ms);
  }
  const int ok = static_cast<int>(times.size());
  if (!times.empty()) {
    std::sort(times.begin(), times.end());
    std::printf("%d/%d ok; grab time min %.2f ms, median %.2f ms, max %.2f ms\n", ok, opt.count,
                times.front(), times[times.size() / 2], times.back());
  }
  return ok == opt.count ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  Options options;
  try {
    const pickcell::io::ParsedArgs parsed =
        pickcell::io::parseArgs(spec(), std::vector<std::string>(argv + 1, argv + argc));
    if (pickcell::io::answerHelpOrVersion(spec(), parsed, PICKCELL_VERSION, std::cout)) return 0;
    options = optionsOf(parsed);
  } catch (const pickcell::io::UsageError& e) {
    std::cerr << pickcell::io::usageErrorText(e);
    return pickcell::io::kExitUsage;
  }
  try {
    return run(options);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "pickcell-camera-probe: error: %s\n", e.what());
    return 2;
  }
}
