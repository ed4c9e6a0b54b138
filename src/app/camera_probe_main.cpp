// pickcell-camera-probe: opens the camera of a configuration file, grabs frames and prints the
// status and timing of each; for commissioning and for measuring grab latency.
//
//   pickcell-camera-probe CONFIG.yaml [COUNT] [--save DIR] [--serve-fake-gige]
//
// --serve-fake-gige starts Aravis' GigE Vision simulator on 127.0.0.1 in this process (use with
// `driver: gige`, `gige: {id: 127.0.0.1, packet_size: 1400}`), to check a setup without a camera.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "camera/camera.hpp"
#include "camera/camera_config.hpp"
#include "camera/fake_gige_server.hpp"

namespace {

int run(int argc, char** argv) {
  using namespace pickcell::camera;
  std::string config_path;
  int count = 10;
  std::filesystem::path save_dir;
  bool serve_fake = false;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--save" && i + 1 < argc) {
      save_dir = argv[++i];
    } else if (arg == "--serve-fake-gige") {
      serve_fake = true;
    } else if (config_path.empty()) {
      config_path = arg;
    } else {
      count = std::max(1, std::atoi(arg.c_str()));
    }
  }
  if (config_path.empty()) {
    std::fprintf(stderr,
                 "usage: pickcell-camera-probe CONFIG.yaml [COUNT] [--save DIR] "
                 "[--serve-fake-gige]\n");
    return 2;
  }
  std::unique_ptr<FakeGigeServer> server;
  if (serve_fake) server = std::make_unique<FakeGigeServer>();

  const CameraConfig config = loadCameraConfigFile(config_path);
  const auto open_start = std::chrono::steady_clock::now();
  const std::unique_ptr<Camera> camera = makeCamera(config);
  const double open_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - open_start)
          .count();
  const CameraInfo info = camera->info();
  std::printf("driver %s, device '%s', model '%s', %dx%d %s, exposure %.0f us, opened in %.1f ms\n",
              info.driver.c_str(), info.device.c_str(), info.model.c_str(), info.width, info.height,
              info.pixel_format.c_str(), info.exposure_us, open_ms);
  if (!save_dir.empty()) std::filesystem::create_directories(save_dir);

  std::vector<double> times;
  int ok = 0;
  for (int i = 0; i < count; ++i) {
    const auto start = std::chrono::steady_clock::now();
    const GrabResult r = camera->grab(std::chrono::milliseconds(2000));
    const auto end = std::chrono::steady_clock::now();
    const double ms = std::chrono::duration<double, std::milli>(end - start).count();
    const double age_ms =
        r.ok() ? std::chrono::duration<double, std::milli>(end - r.timestamp).count() : 0;
    std::printf("grab %3d: %-12s %7.2f ms  frame %llu  device id %llu  age %.2f ms %s\n", i,
                std::string(grabStatusName(r.status)).c_str(), ms,
                static_cast<unsigned long long>(r.frame_counter),
                static_cast<unsigned long long>(r.device_frame_id), age_ms, r.message.c_str());
    if (r.ok()) {
      ++ok;
      times.push_back(ms);
      if (!save_dir.empty()) {
        char name[32];
        std::snprintf(name, sizeof name, "frame_%04d.png", i);
        cv::imwrite((save_dir / name).string(), r.image);
      }
    }
  }
  if (!times.empty()) {
    std::sort(times.begin(), times.end());
    std::printf("%d/%d ok; grab time min %.2f ms, median %.2f ms, max %.2f ms\n", ok, count,
                times.front(), times[times.size() / 2], times.back());
  }
  return ok == count ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "pickcell-camera-probe: %s\n", e.what());
    return 2;
  }
}
