#include "gige_camera.hpp"

#include <arv.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <optional>
#include <string>

#include <opencv2/imgproc.hpp>

#include "io/errors.hpp"

namespace pickcell::camera {
namespace {

// Takes ownership of a GError, returning its message ("" when none).
std::string takeError(GError*& error) {
  if (error == nullptr) return {};
  std::string message = error->message != nullptr ? error->message : "unknown Aravis error";
  g_clear_error(&error);
  return message;
}

bool isLossError(const GError* error) {
  return error != nullptr && error->domain == ARV_DEVICE_ERROR &&
         (error->code == ARV_DEVICE_ERROR_TIMEOUT ||
          error->code == ARV_DEVICE_ERROR_NOT_CONNECTED ||
          error->code == ARV_DEVICE_ERROR_TRANSFER_ERROR);
}

std::string_view bufferStatusName(ArvBufferStatus status) {
  switch (status) {
    case ARV_BUFFER_STATUS_SUCCESS:
      return "success";
    case ARV_BUFFER_STATUS_CLEARED:
      return "cleared";
    case ARV_BUFFER_STATUS_TIMEOUT:
      return "timeout (packets missing at the deadline)";
    case ARV_BUFFER_STATUS_MISSING_PACKETS:
      return "missing packets";
    case ARV_BUFFER_STATUS_WRONG_PACKET_ID:
      return "wrong packet id";
    case ARV_BUFFER_STATUS_SIZE_MISMATCH:
      return "size mismatch";
    case ARV_BUFFER_STATUS_FILLING:
      return "filling";
    case ARV_BUFFER_STATUS_ABORTED:
      return "aborted";
    default:
      return "unknown";
  }
}

// GenICam names the Bayer phase by the first row, OpenCV by the second: the names swap.
std::optional<int> bayerToGrey(ArvPixelFormat format) {
  switch (format) {
    case ARV_PIXEL_FORMAT_BAYER_RG_8:
      return cv::COLOR_BayerBG2GRAY;
    case ARV_PIXEL_FORMAT_BAYER_GR_8:
      return cv::COLOR_BayerGB2GRAY;
    case ARV_PIXEL_FORMAT_BAYER_GB_8:
      return cv::COLOR_BayerGR2GRAY;
    case ARV_PIXEL_FORMAT_BAYER_BG_8:
      return cv::COLOR_BayerRG2GRAY;
    default:
      return std::nullopt;
  }
}

bool isSupportedFormat(const std::string& name) {
  return name == "Mono8" || name == "Mono16" || name == "BayerRG8" || name == "BayerGR8" ||
         name == "BayerGB8" || name == "BayerBG8";
}

// The host's real-time clock in ns, the clock Aravis stamps buffers with on arrival.
guint64 realTimeNs() {
  return static_cast<guint64>(g_get_real_time()) * 1000u;
}

// Maps an Aravis arrival stamp (host real-time clock, ns) onto the monotonic clock.
std::chrono::steady_clock::time_point monotonicFromRealTime(guint64 real_ns) {
  using Clock = std::chrono::steady_clock;
  const auto now_mono = Clock::now();
  const auto now_real_ns = static_cast<std::int64_t>(g_get_real_time()) * 1000;
  const auto age = std::chrono::nanoseconds(now_real_ns - static_cast<std::int64_t>(real_ns));
  return now_mono - std::chrono::duration_cast<Clock::duration>(age);
}

constexpr const char* kControlLost = "control of the device lost (no heartbeat answer)";

void onControlLost(ArvDevice* /*device*/, gpointer user_data) {
  // Called from Aravis' heartbeat thread: only set the flag.
  static_cast<std::atomic<bool>*>(user_data)->store(true);
}

}  // namespace

struct GigeCamera::Impl {
  using Clock = std::chrono::steady_clock;

  GigeCameraConfig config;
  std::string device_id;
  ArvCamera* camera = nullptr;
  ArvStream* stream = nullptr;
  ArvDevice* device = nullptr;  // borrowed from camera
  gulong lost_handler = 0;
  std::atomic<bool> control_lost{false};
  bool disconnected = false;
  CameraInfo info;
  GigeStatistics stats;
  std::uint64_t counter = 0;
  bool have_last_id = false;
  std::uint64_t last_id = 0;
  bool trigger_unanswered = false;  // the last grab timed out after a trigger

  [[noreturn]] void fail(const std::string& what, GError*& error) const {
    throw CameraError("gige", device_id, what + ": " + takeError(error));
  }
  // Throws CameraError naming `what` if the Aravis call before it set `error`.
  void check(const std::string& what, GError*& error) const {
    if (error != nullptr) fail(what, error);
  }

  // Setup, in this order (open() calls them; each throws on failure).
  void open();
  void connect();
  void setPixelFormat();
  std::string availablePixelFormats() const;
  void configureExposureAndRate();
  void configureTrigger();
  void configureTransport();
  void startStream();
  void readInfo();
  void close();

  // One grab and its steps.
  GrabResult grab(std::chrono::milliseconds timeout);
  void dropLateFrame();
  void dropQueuedBuffers();
  std::optional<GrabResult> trigger();
  GrabResult awaitFrame(Clock::time_point deadline, std::chrono::milliseconds timeout,
                        guint64 start_real_ns, bool triggered);
  ArvBuffer* popBefore(Clock::time_point deadline) const;
  bool isStale(ArvBuffer* buffer, guint64 start_real_ns) const;
  GrabResult deliver(ArvBuffer* buffer);
  GrabResult timedOut(std::chrono::milliseconds timeout, const std::string& incomplete,
                      bool triggered);
  GrabResult failure(GrabStatus status, const std::string& why) const;
  GrabResult lost(const std::string& why);
  bool convert(ArvBuffer* buffer, cv::Mat* image, std::string* why) const;
};

void GigeCamera::Impl::open() {
  connect();
  setPixelFormat();
  configureExposureAndRate();
  configureTrigger();
  configureTransport();
  startStream();
  readInfo();
}

// Finds the device (the first one when no id is configured), opens it and watches for its loss.
void GigeCamera::Impl::connect() {
  if (config.enable_fake_interface) arv_enable_interface("Fake");
  device_id = config.id;
  if (device_id.empty()) {
    arv_update_device_list();
    if (arv_get_n_devices() == 0) {
      throw CameraError("gige", "(first)", "no GigE Vision / USB3 Vision camera found");
    }
    device_id = arv_get_device_id(0);
  }
  GError* error = nullptr;
  camera = arv_camera_new(device_id.c_str(), &error);
  if (camera == nullptr) fail("cannot open", error);
  device = arv_camera_get_device(camera);
  lost_handler = g_signal_connect(device, "control-lost", G_CALLBACK(onControlLost), &control_lost);
}

void GigeCamera::Impl::setPixelFormat() {
  if (!isSupportedFormat(config.pixel_format)) {
    throw InputError("", 0, "gige.pixel_format",
                     "is '" + config.pixel_format +
                         "', expected Mono8, Mono16, BayerRG8, BayerGR8, BayerGB8 or BayerBG8");
  }
  GError* error = nullptr;
  arv_camera_set_pixel_format_from_string(camera, config.pixel_format.c_str(), &error);
  if (error != nullptr) {
    const std::string reason = takeError(error);
    throw CameraError("gige", device_id,
                      "pixel format " + config.pixel_format + " refused (" + reason +
                          "); the camera offers: " + availablePixelFormats());
  }
}

// "Mono8, Mono16, ..." as the camera lists them; "" if it cannot say.
std::string GigeCamera::Impl::availablePixelFormats() const {
  std::string available;
  guint n = 0;
  GError* error = nullptr;
  const char** names = arv_camera_dup_available_pixel_formats_as_strings(camera, &n, &error);
  for (guint i = 0; i < n; ++i) available += std::string(i ? ", " : "") + names[i];
  g_free(names);
  takeError(error);
  return available;
}

void GigeCamera::Impl::configureExposureAndRate() {
  GError* error = nullptr;
  arv_camera_set_acquisition_mode(camera, ARV_ACQUISITION_MODE_CONTINUOUS, &error);
  check("setting AcquisitionMode=Continuous", error);
  if (config.exposure_us > 0) {
    if (arv_camera_is_exposure_auto_available(camera, nullptr)) {
      arv_camera_set_exposure_time_auto(camera, ARV_AUTO_OFF, &error);
      check("setting ExposureAuto=Off", error);
    }
    arv_camera_set_exposure_time(camera, config.exposure_us, &error);
    check("setting the exposure time", error);
  }
  // Before the trigger set-up: Aravis' set_frame_rate switches the FrameStart trigger off.
  if (config.frame_rate_hz > 0 && arv_camera_is_frame_rate_available(camera, nullptr)) {
    arv_camera_set_frame_rate(camera, config.frame_rate_hz, &error);
    check("setting AcquisitionFrameRate", error);
  }
}

void GigeCamera::Impl::configureTrigger() {
  GError* error = nullptr;
  if (arv_camera_is_feature_available(camera, "TriggerSelector", nullptr)) {
    arv_camera_set_string(camera, "TriggerSelector", "FrameStart", &error);
    check("setting TriggerSelector=FrameStart", error);
  }
  if (config.trigger == TriggerMode::kSoftware) {
    arv_camera_set_string(camera, "TriggerMode", "On", &error);
    check("setting TriggerMode=On", error);
    arv_camera_set_string(camera, "TriggerSource", "Software", &error);
    check("setting TriggerSource=Software", error);
  } else if (arv_camera_is_feature_available(camera, "TriggerMode", nullptr)) {
    arv_camera_set_string(camera, "TriggerMode", "Off", &error);
    check("setting TriggerMode=Off", error);
  }
}

// The packet size (GigE only) and the extra GenICam features of the configuration.
void GigeCamera::Impl::configureTransport() {
  GError* error = nullptr;
  if (arv_camera_is_gv_device(camera) && config.packet_size > 0) {
    // A fixed size: the negotiation would probe larger packets that loopback or VPNs drop.
    arv_camera_gv_set_packet_size_adjustment(camera, ARV_GV_PACKET_SIZE_ADJUSTMENT_NEVER);
    arv_camera_gv_set_packet_size(camera, config.packet_size, &error);
    check("setting the packet size", error);
  }
  if (!config.features.empty()) {
    if (!arv_device_set_features_from_string(device, config.features.c_str(), &error)) {
      fail("setting features '" + config.features + "'", error);
    }
  }
}

void GigeCamera::Impl::startStream() {
  GError* error = nullptr;
  stream = arv_camera_create_stream(camera, nullptr, nullptr, &error);
  if (stream == nullptr) fail("cannot create the stream", error);
  const guint payload = arv_camera_get_payload(camera, &error);
  check("reading PayloadSize", error);
  for (int i = 0; i < config.buffer_count; ++i) {
    arv_stream_push_buffer(stream, arv_buffer_new_allocate(payload));
  }
  arv_camera_start_acquisition(camera, &error);
  check("starting acquisition", error);
}

// What the device reports about itself once configured; unreadable values stay empty or 0.
void GigeCamera::Impl::readInfo() {
  GError* error = nullptr;
  info.driver = "gige";
  info.device = device_id;
  const char* vendor = arv_camera_get_vendor_name(camera, nullptr);
  const char* model = arv_camera_get_model_name(camera, nullptr);
  info.model = std::string(vendor ? vendor : "") + " " + (model ? model : "");
  gint x = 0, y = 0, w = 0, h = 0;
  arv_camera_get_region(camera, &x, &y, &w, &h, &error);
  takeError(error);
  info.width = w;
  info.height = h;
  const char* format = arv_camera_get_pixel_format_as_string(camera, &error);
  takeError(error);
  info.pixel_format = format ? format : config.pixel_format;
  if (arv_camera_is_exposure_time_available(camera, nullptr)) {
    info.exposure_us = arv_camera_get_exposure_time(camera, &error);
    takeError(error);
  }
}

void GigeCamera::Impl::close() {
  if (camera != nullptr && stream != nullptr && !disconnected && !control_lost) {
    GError* error = nullptr;
    arv_camera_stop_acquisition(camera, &error);
    takeError(error);  // closing anyway
  }
  if (stream != nullptr) g_object_unref(stream);
  stream = nullptr;
  if (device != nullptr && lost_handler != 0) g_signal_handler_disconnect(device, lost_handler);
  lost_handler = 0;
  if (camera != nullptr) g_object_unref(camera);
  camera = nullptr;
}

bool GigeCamera::Impl::convert(ArvBuffer* buffer, cv::Mat* image, std::string* why) const {
  const int width = arv_buffer_get_image_width(buffer);
  const int height = arv_buffer_get_image_height(buffer);
  const ArvPixelFormat format = arv_buffer_get_image_pixel_format(buffer);
  size_t size = 0;
  const void* data = arv_buffer_get_image_data(buffer, &size);
  if (data == nullptr || width <= 0 || height <= 0) {
    *why = "frame without image data";
    return false;
  }
  const auto needed = [&](size_t bytes_per_pixel) {
    return static_cast<size_t>(width) * static_cast<size_t>(height) * bytes_per_pixel;
  };
  // cv::Mat wants a non-const pointer; the wrapper is only read before the copy.
  void* pixels = const_cast<void*>(data);
  if (format == ARV_PIXEL_FORMAT_MONO_8 || bayerToGrey(format)) {
    if (size < needed(1)) {
      *why = "frame smaller than " + std::to_string(width) + "x" + std::to_string(height);
      return false;
    }
    const cv::Mat raw(height, width, CV_8UC1, pixels);
    if (format == ARV_PIXEL_FORMAT_MONO_8) {
      *image = raw.clone();
    } else {
      cv::cvtColor(raw, *image, *bayerToGrey(format));
    }
    return true;
  }
  if (format == ARV_PIXEL_FORMAT_MONO_16) {
    if (size < needed(2)) {
      *why = "frame smaller than " + std::to_string(width) + "x" + std::to_string(height) + "x2";
      return false;
    }
    const cv::Mat raw(height, width, CV_16UC1, pixels);
    raw.convertTo(*image, CV_8U, 1.0 / 256.0);
    return true;
  }
  *why = "unsupported pixel format 0x" + [&] {
    char text[16];
    std::snprintf(text, sizeof text, "%08x", static_cast<unsigned>(format));
    return std::string(text);
  }();
  return false;
}

GrabResult GigeCamera::Impl::grab(std::chrono::milliseconds timeout) {
  if (disconnected) return lost("disconnected earlier; reopen the camera");
  if (control_lost) return lost(kControlLost);
  const auto deadline = Clock::now() + timeout;
  dropLateFrame();
  dropQueuedBuffers();
  // Aravis stamps buffers with the host's real-time clock when their first packet arrives; a
  // frame caused by the trigger below cannot arrive before this instant.
  const guint64 start_real_ns = realTimeNs();
  const bool triggered = config.trigger == TriggerMode::kSoftware;
  if (triggered) {
    if (std::optional<GrabResult> failed = trigger()) return std::move(*failed);
  }
  return awaitFrame(deadline, timeout, start_real_ns, triggered);
}

// The frame of a timed-out trigger may still be on its way; it must not pass for the answer to
// the next trigger, so wait for it (bounded) and drop it.
void GigeCamera::Impl::dropLateFrame() {
  if (!trigger_unanswered || config.late_frame_wait_ms <= 0) return;
  trigger_unanswered = false;
  if (ArvBuffer* late = arv_stream_timeout_pop_buffer(
          stream, static_cast<guint64>(config.late_frame_wait_ms) * 1000u)) {
    ++stats.stale_discarded;
    arv_stream_push_buffer(stream, late);
  }
}

// Buffers already queued were exposed before this call: hand them back unread.
void GigeCamera::Impl::dropQueuedBuffers() {
  while (ArvBuffer* old = arv_stream_try_pop_buffer(stream)) {
    ++stats.stale_discarded;
    arv_stream_push_buffer(stream, old);
  }
}

// Sends the software trigger; the grab's result if that failed, nullopt if it went out.
std::optional<GrabResult> GigeCamera::Impl::trigger() {
  GError* error = nullptr;
  arv_camera_software_trigger(camera, &error);
  if (error == nullptr) {
    ++stats.triggers;
    return std::nullopt;
  }
  const bool loss = isLossError(error) || control_lost;
  const std::string why = "software trigger failed: " + takeError(error);
  return loss ? lost(why) : failure(GrabStatus::kError, why);
}

// Pops buffers until the first complete one that arrived after `start_real_ns`, handing back
// incomplete and stale ones, or until the deadline.
GrabResult GigeCamera::Impl::awaitFrame(Clock::time_point deadline,
                                        std::chrono::milliseconds timeout, guint64 start_real_ns,
                                        bool triggered) {
  std::string incomplete;
  for (;;) {
    ArvBuffer* buffer = popBefore(deadline);
    if (buffer == nullptr) return timedOut(timeout, incomplete, triggered);
    const ArvBufferStatus status = arv_buffer_get_status(buffer);
    if (status != ARV_BUFFER_STATUS_SUCCESS) {
      ++stats.incomplete_discarded;
      incomplete = bufferStatusName(status);
      arv_stream_push_buffer(stream, buffer);
      continue;
    }
    if (isStale(buffer, start_real_ns)) {
      ++stats.stale_discarded;
      arv_stream_push_buffer(stream, buffer);
      continue;
    }
    return deliver(buffer);
  }
}

// The next buffer of the stream, waiting at most until `deadline` (not at all once it passed).
ArvBuffer* GigeCamera::Impl::popBefore(Clock::time_point deadline) const {
  const auto remaining =
      std::chrono::duration_cast<std::chrono::microseconds>(deadline - Clock::now());
  return remaining.count() > 0
             ? arv_stream_timeout_pop_buffer(stream, static_cast<guint64>(remaining.count()))
             : arv_stream_try_pop_buffer(stream);
}

// Arrived before the grab started, or the frame already delivered by the previous grab.
bool GigeCamera::Impl::isStale(ArvBuffer* buffer, guint64 start_real_ns) const {
  const bool before_start = arv_buffer_get_system_timestamp(buffer) < start_real_ns;
  return before_start || (have_last_id && arv_buffer_get_frame_id(buffer) == last_id);
}

// Converts a complete, fresh buffer into the grab's result and hands the buffer back.
GrabResult GigeCamera::Impl::deliver(ArvBuffer* buffer) {
  const std::uint64_t id = arv_buffer_get_frame_id(buffer);
  std::string why;
  cv::Mat image;
  const bool converted = convert(buffer, &image, &why);
  const guint64 arrival_real_ns = arv_buffer_get_system_timestamp(buffer);
  arv_stream_push_buffer(stream, buffer);
  if (!converted) return failure(GrabStatus::kError, why);
  GrabResult result;
  result.status = GrabStatus::kOk;
  result.image = std::move(image);
  result.timestamp = monotonicFromRealTime(arrival_real_ns);
  result.frame_counter = ++counter;
  result.device_frame_id = id;
  have_last_id = true;
  last_id = id;
  info.width = result.image.cols;
  info.height = result.image.rows;
  return result;
}

GrabResult GigeCamera::Impl::timedOut(std::chrono::milliseconds timeout,
                                      const std::string& incomplete, bool triggered) {
  if (control_lost) return lost(kControlLost);
  trigger_unanswered = triggered;
  return failure(GrabStatus::kTimeout,
                 "no frame within " + std::to_string(timeout.count()) + " ms" +
                     (incomplete.empty() ? "" : " (dropped incomplete frame: " + incomplete + ")"));
}

GrabResult GigeCamera::Impl::failure(GrabStatus status, const std::string& why) const {
  GrabResult result;
  result.status = status;
  result.message = "gige camera '" + device_id + "': " + why;
  return result;
}

// The camera is gone: this and every later grab report kDisconnected (ReconnectingCamera reopens).
GrabResult GigeCamera::Impl::lost(const std::string& why) {
  disconnected = true;
  return failure(GrabStatus::kDisconnected, why);
}

GigeCamera::GigeCamera(const GigeCameraConfig& config) : impl_(std::make_unique<Impl>()) {
  impl_->config = config;
  try {
    impl_->open();
  } catch (...) {
    impl_->close();
    throw;
  }
}

GigeCamera::~GigeCamera() {
  impl_->close();
}

GrabResult GigeCamera::grab(std::chrono::milliseconds timeout) {
  return impl_->grab(timeout);
}

CameraInfo GigeCamera::info() const {
  return impl_->info;
}

GigeStatistics GigeCamera::statistics() const {
  return impl_->stats;
}

}  // namespace pickcell::camera
