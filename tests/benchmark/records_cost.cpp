#include "records_cost.hpp"

#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include "cell_bench_daemon.hpp"
#include "io/atomic_file.hpp"
#include "service/cycle_record_ring.hpp"
#include "vision/detector.hpp"
#include "vision/image_io.hpp"
#include "vision/overlay.hpp"
#include "vision/pnp.hpp"

namespace pickcell::bench {

namespace fs = std::filesystem;

namespace {

// The daemon's encoding (service/cycle_records.cpp): the grey image Huffman-only.
std::string png(const cv::Mat& image, bool huffman_only) {
  return vision::encodePng(
      image, huffman_only ? vision::PngEffort::kFastHuffman : vision::PngEffort::kFast);
}

// A record of the size the daemon writes (about 1 kB).
io::Document sampleRecord() {
  io::Document doc;
  doc["format"] = "pickcell-record-1";
  doc["id"] = nullptr;
  doc["time"] = "2024-05-01T12:34:56.789Z";
  for (const char* key : {"request_id", "command_code", "job", "result_code", "detected_points"}) {
    doc[key] = 42;
  }
  doc["command"] = "locate_and_pick";
  doc["result"] = "success";
  doc["detail"] = "";
  doc["published"] = true;
  doc["pose_convention"] = "xyz_mm_rpy_deg";
  for (const char* key : {"x", "y", "z", "roll", "pitch", "yaw"}) doc["setpoint"][key] = 123.456789;
  for (const char* key : {"reprojection_rms_px", "grab_ms", "detect_ms", "pnp_ms", "total_ms"}) {
    doc[key] = 12.3456789;
  }
  doc["calibration_id"] = "0123456789ab";
  doc["image"] = nullptr;
  doc["overlay"] = nullptr;
  return doc;
}

template <typename F>
std::vector<double> timeRuns(int runs, F&& f) {
  std::vector<double> t;
  for (int i = 0; i < runs; ++i) {
    const auto t0 = Clock::now();
    f();
    t.push_back(ms(Clock::now() - t0));
  }
  return t;
}

void printTimes(const char* what, const std::vector<double>& t) {
  std::printf("   %-58s p50 %7.1f ms  p99 %7.1f ms (%zu)\n", what, percentile(t, 50),
              percentile(t, 99), t.size());
}

}  // namespace

void printRecordCosts(const service::DaemonConfig& sim, const cv::Mat& image,
                      const fs::path& scratch) {
  std::printf("\n4. one record's work for the writer, in this process at normal priority\n");
  const auto& job = sim.jobs[0];
  auto view = std::make_shared<vision::FrameView>();
  view->image = image;
  view->object_points = vision::objectPoints(job.target);
  const auto detection = vision::detectTarget(image, job.target);
  view->detected_points = detection.image_points;
  view->camera = sim.calibration->camera;
  view->camera_T_target =
      vision::estimatePose(view->camera, view->object_points, detection).camera_T_target;
  view->axis_length_mm = vision::overlayAxisLengthMm(job.target);
  const vision::OverlayText text{"success", "job 1, request 42, 20 ms", "", true};
  std::string image_png, overlay_png;
  printTimes("encode the image PNG", timeRuns(10, [&] { image_png = png(image, true); }));
  cv::Mat overlay;
  printTimes("draw the overlay", timeRuns(10, [&] { overlay = vision::drawOverlay(*view, text); }));
  printTimes("encode the overlay PNG (as the daemon: level 1, default)",
             timeRuns(10, [&] { overlay_png = png(overlay, false); }));
  std::string huffman_png;
  printTimes("encode the overlay PNG Huffman-only (an alternative)",
             timeRuns(10, [&] { huffman_png = png(overlay, true); }));

  // A full ring, filled without fsync, then timed with the daemon's atomic writes.
  const fs::path dir = scratch / "records";
  const service::RingLimits limits{1000, 500ull << 20, 20};
  {
    service::RecordRing quick(dir, limits, [](const fs::path& path, std::string_view content) {
      std::ofstream(path, std::ios::binary) << content;
    });
    for (int i = 0; i < 1000; ++i) quick.add(sampleRecord(), true, "", "");
  }
  service::RecordRing ring(dir, limits, io::writeFileAtomically);
  ring.load();
  printTimes("add a record without images to a ring of 1000",
             timeRuns(30, [&] { ring.add(sampleRecord(), true, "", ""); }));
  printTimes("add a success with its PNGs (and strip the 21st success's)",
             timeRuns(30, [&] { ring.add(sampleRecord(), true, image_png, overlay_png); }));
  fs::create_directories(scratch / "empty");
  const std::string json = io::json_write::toJson(sampleRecord());
  int n = 0;
  printTimes("writeFileAtomically of 1 kB into an empty directory", timeRuns(30, [&] {
               io::writeFileAtomically(scratch / "empty" / (std::to_string(n++) + ".json"), json);
             }));
  std::printf("   PNG sizes: image %.2f MB, overlay %.2f MB (Huffman-only %.2f MB)\n",
              static_cast<double>(image_png.size()) / 1e6,
              static_cast<double>(overlay_png.size()) / 1e6,
              static_cast<double>(huffman_png.size()) / 1e6);
}

}  // namespace pickcell::bench
