#include "service/cycle_records.hpp"

#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <exception>
#include <vector>

#include "io/count_text.hpp"
#include "io/errors.hpp"
#include "vision/image_io.hpp"

namespace pickcell::service {
namespace {

std::string commandText(std::uint16_t code) {
  for (const cell::Command command : cell::allCommands()) {
    if (static_cast<std::uint16_t>(command) == code) return std::string(cell::commandName(command));
  }
  return "command " + std::to_string(code);
}

// Fast PNG: the worker encodes two full frames per kept record and must keep up. The grey camera
// image in Huffman coding alone; the overlay's flat marks and band do gain from string matching.
std::string pngBytes(const cv::Mat& image, vision::PngEffort effort) {
  std::string png = vision::encodePng(image, effort);
  if (png.empty()) throw std::runtime_error("PNG encoding failed");
  return png;
}

// The overlay band's first line after the result name.
std::string overlayFacts(const cell::CycleOutcome& o) {
  char text[160];
  std::snprintf(text, sizeof text, "job %u, request %u, %u ms", unsigned{o.result.job},
                unsigned{o.result.response_id}, static_cast<unsigned>(o.result.cycle_time_ms));
  std::string facts = text;
  if (o.result.reprojection_rms_px > 0) {
    std::snprintf(text, sizeof text, ", RMS %.3f px", o.result.reprojection_rms_px);
    facts += text;
  }
  return facts;
}

// The cycle threads come first on a small machine: the worker yields to them (best effort).
void lowerThisThreadsPriority() {
  static_cast<void>(::setpriority(PRIO_PROCESS, static_cast<id_t>(::gettid()), 10));
}

std::uint64_t fnv1a(std::uint64_t hash, double value) {
  unsigned char bytes[sizeof value];
  std::memcpy(bytes, &value, sizeof value);
  for (const unsigned char b : bytes) hash = (hash ^ b) * 1099511628211ull;
  return hash;
}

io::Document optionalNumber(double value, bool present) {
  return present && std::isfinite(value) ? io::Document(value) : io::Document(nullptr);
}

}  // namespace

std::string calibrationId(const cell::CellCalibration& calibration) {
  std::uint64_t hash = 14695981039346656037ull;
  for (const double p : calibration.camera.parameters()) hash = fnv1a(hash, p);
  hash = fnv1a(hash, calibration.camera.width);
  hash = fnv1a(hash, calibration.camera.height);
  const geometry::Matrix4& m = calibration.base_T_camera.matrix();
  for (int i = 0; i < 16; ++i) hash = fnv1a(hash, m(i / 4, i % 4));
  char text[16];
  std::snprintf(text, sizeof text, "%012llx",
                static_cast<unsigned long long>(hash & 0xffffffffffffull));
  return text;
}

io::Document recordDocument(const RecordInput& input, geometry::PoseConvention convention) {
  const cell::CycleOutcome& o = input.outcome;
  const cell::CycleResult& r = o.result;
  io::Document doc;
  doc["format"] = "pickcell-record-1";
  doc["id"] = nullptr;
  doc["time"] = utcTimestamp(input.time);
  doc["request_id"] = r.response_id;
  doc["command"] = commandText(r.command);
  doc["command_code"] = r.command;
  doc["job"] = r.job;
  doc["result"] = std::string(cell::resultCodeName(r.code));
  doc["result_code"] = static_cast<int>(r.code);
  doc["detail"] = o.detail;
  doc["published"] = o.published;
  doc["pose_convention"] = std::string(geometry::conventionName(convention));
  io::Document setpoint(nullptr);
  if (r.code == cell::ResultCode::kSuccess && r.carries_setpoint) {
    const std::vector<double> values = geometry::toValues(convention, r.base_T_flange);
    const std::vector<std::string> names = geometry::columnNames(convention);
    setpoint = io::Document::object();
    for (std::size_t i = 0; i < values.size(); ++i) setpoint[names[i]] = values[i];
  }
  doc["setpoint"] = std::move(setpoint);
  const bool fitted =
      input.view ? input.view->camera_T_target.has_value() : r.reprojection_rms_px > 0;
  doc["reprojection_rms_px"] = optionalNumber(r.reprojection_rms_px, fitted);
  doc["grab_ms"] = o.grab_ms;
  doc["detect_ms"] = o.detect_ms;
  doc["pnp_ms"] = o.pnp_ms;
  doc["total_ms"] = r.cycle_time_ms;
  doc["detected_points"] = input.view ? input.view->detected_points.size() : 0;
  doc["calibration_id"] =
      input.calibration_id.empty() ? io::Document(nullptr) : io::Document(input.calibration_id);
  doc["image"] = nullptr;
  doc["overlay"] = nullptr;
  return doc;
}

CycleRecords::CycleRecords(RecordsConfig config, RecordsOptions options, Logger& log)
    : config_(config),
      options_(std::move(options)),
      log_(log),
      ring_(options_.directory,
            RingLimits{static_cast<std::size_t>(config.max_count),
                       static_cast<std::uint64_t>(config.max_mb * 1024.0 * 1024.0),
                       static_cast<std::size_t>(config.keep_successes)},
            options_.write) {
  options_.queue_capacity = std::max<std::size_t>(options_.queue_capacity, 1);
  worker_ = std::thread([this] { workerLoop(); });
}

CycleRecords::~CycleRecords() {
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  worker_.join();
}

bool CycleRecords::wantsImages(const RecordInput& input) const {
  const bool success = input.outcome.result.code == cell::ResultCode::kSuccess;
  return input.view && !input.view->image.empty() && (!success || config_.keep_successes > 0);
}

namespace {

// A view without its image: what the record's JSON says (points, pose), without the pixels.
void dropPixels(RecordInput& input) {
  if (!input.view || input.view->image.empty()) return;
  auto facts = std::make_shared<vision::FrameView>(*input.view);
  facts->image = cv::Mat();
  input.view = std::move(facts);
}

}  // namespace

bool CycleRecords::submit(RecordInput input) {
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    if (queue_.size() >= options_.queue_capacity) {
      dropped_.fetch_add(1);
      return false;
    }
    Queued queued{std::move(input), {}, false};
    // The frame is input.view's alone: the outcome's copy of the pointer would keep every queued
    // record's pixels alive past frame_capacity.
    queued.input.outcome.view.reset();
    if (wantsImages(queued.input)) {
      const bool success = queued.input.outcome.result.code == cell::ResultCode::kSuccess;
      // Behind: a success's pictures are missed least, so they go first. A frame costs the worker
      // as much as some 40 records without one (two PNG encodes), so images also give way to
      // waiting records: a success's once one waits, a failure's once half the queue does.
      const std::size_t frame_limit =
          success ? options_.frame_capacity / 2 : options_.frame_capacity;
      const std::size_t queue_limit =
          success ? 2 : std::max<std::size_t>(options_.queue_capacity / 2, 2);
      if (frames_ >= frame_limit || queue_.size() >= queue_limit) {
        queued.image_note = "not kept: the records writer was behind (" +
                            io::countText(frames_, "image") + " and " +
                            io::countText(queue_.size(), "record") + " waiting)";
        images_skipped_.fetch_add(1);
      } else {
        queued.holds_frame = true;
        ++frames_;
      }
    }
    if (!queued.holds_frame) dropPixels(queued.input);  // the points and pose stay for the JSON
    queue_.push_back(std::move(queued));
  }
  wake_.notify_one();
  return true;
}

void CycleRecords::flush() {
  std::unique_lock<std::mutex> lock(mutex_);
  idle_.wait(lock, [this] { return queue_.empty() && !busy_; });
}

void CycleRecords::workerLoop() {
  lowerThisThreadsPriority();
  try {
    ring_.load();
    {
      const std::lock_guard<std::mutex> lock(recent_mutex_);
      recent_ = ring_.recent(kRecentFailures);
    }
    log_.info("records: " + std::to_string(ring_.count()) + " in " + ring_.directory().string() +
              ", next id " + std::to_string(ring_.nextId()));
  } catch (const std::exception& e) {
    reportFailure(e.what());  // add() tries again with the first record
  }
  reportProblems();
  std::unique_lock<std::mutex> lock(mutex_);
  for (;;) {
    wake_.wait(lock, [this] { return stop_ || !queue_.empty(); });
    if (queue_.empty()) break;  // stop_, and everything queued is written
    const Queued queued = std::move(queue_.front());
    queue_.pop_front();
    busy_ = true;
    lock.unlock();
    try {
      writeRecord(queued);
    } catch (const std::exception& e) {  // not expected: a record must never end the worker
      failed_.fetch_add(1);
      reportFailure(std::string("cannot make a record: ") + e.what());
    }
    lock.lock();
    busy_ = false;
    if (queued.holds_frame) --frames_;
    if (queue_.empty()) idle_.notify_all();
  }
  idle_.notify_all();
}

void CycleRecords::writeRecord(const Queued& queued) {
  const RecordInput& input = queued.input;
  io::Document doc = recordDocument(input, options_.pose_convention);
  const bool success = input.outcome.result.code == cell::ResultCode::kSuccess;
  if (!queued.image_note.empty()) doc["image_note"] = queued.image_note;
  std::string image_png;
  std::string overlay_png;
  if (queued.holds_frame) {  // submit() kept it: the record keeps its images
    try {
      image_png = pngBytes(input.view->image, vision::PngEffort::kFastHuffman);
      const vision::OverlayText text{doc["result"].get<std::string>(), overlayFacts(input.outcome),
                                     input.outcome.detail, success};
      overlay_png = pngBytes(vision::drawOverlay(*input.view, text), vision::PngEffort::kFast);
    } catch (const std::exception& e) {
      doc["image_note"] = std::string("not kept: ") + e.what();  // the record without them
    }
  }
  try {
    ring_.add(std::move(doc), success, image_png, overlay_png);
    written_.fetch_add(1);
    {
      const std::lock_guard<std::mutex> lock(recent_mutex_);
      recent_ = ring_.recent(kRecentFailures);
    }
    if (failing_) {
      log_.notice("records: writing again" + (failed_since_ > 0
                                                  ? " after " + std::to_string(failed_since_) +
                                                        " records that could not be written"
                                                  : std::string()));
      failing_ = false;
      failed_since_ = 0;
    }
  } catch (const std::exception& e) {
    failed_.fetch_add(1);
    ++failed_since_;
    reportFailure(e.what());
  }
  reportProblems();
}

RecordRing::Recent CycleRecords::recent() const {
  const std::lock_guard<std::mutex> lock(recent_mutex_);
  return recent_;
}

void CycleRecords::reportFailure(const std::string& what) {
  if (failing_) return;
  failing_ = true;
  log_.warning("records: " + what +
               "; cycle records are not being written (picking goes on); the next errors are "
               "not logged until a record is written again");
}

void CycleRecords::reportProblems() {
  for (const std::string& problem : ring_.takeProblems()) {
    if (!failing_) log_.warning("records: " + problem);
  }
}

}  // namespace pickcell::service
