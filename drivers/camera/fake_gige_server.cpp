#include "fake_gige_server.hpp"

#include <arv.h>

#include <algorithm>
#include <cstring>
#include <mutex>

#include "camera.hpp"

namespace pickcell::camera {

struct FakeGigeServer::Impl {
  std::string address;
  ArvGvFakeCamera* server = nullptr;
  ArvFakeCamera* camera = nullptr;  // owned by server
  std::mutex mutex;                 // the fill callback runs on the simulator's thread
  cv::Mat image;

  // Aravis' ArvFakeCameraFillPattern: writes the frame into `buffer`.
  static void fill(ArvBuffer* buffer, void* data, guint32 /*exposure_us*/, guint32 /*gain*/,
                   ArvPixelFormat format) {
    auto* self = static_cast<Impl*>(data);
    // The simulator hands over its own buffer to fill; Aravis' API only exposes it as const.
    // While filling, the buffer reports no received size yet: its capacity is the payload.
    auto* out =
        static_cast<unsigned char*>(const_cast<void*>(arv_buffer_get_data(buffer, nullptr)));
    const size_t capacity = arv_fake_camera_get_payload(self->camera);
    const int width = arv_buffer_get_image_width(buffer);
    const int height = arv_buffer_get_image_height(buffer);
    if (out == nullptr || width <= 0 || height <= 0 || format != ARV_PIXEL_FORMAT_MONO_8 ||
        capacity < static_cast<size_t>(width) * static_cast<size_t>(height)) {
      return;
    }
    std::memset(out, 0, static_cast<size_t>(width) * static_cast<size_t>(height));
    const std::lock_guard lock(self->mutex);
    const int rows = std::min(height, self->image.rows);
    const int cols = std::min(width, self->image.cols);
    for (int r = 0; r < rows; ++r) {
      std::memcpy(out + static_cast<size_t>(r) * static_cast<size_t>(width), self->image.ptr(r),
                  static_cast<size_t>(cols));
    }
  }
};

FakeGigeServer::FakeGigeServer(const std::string& serial, const std::string& interface_address)
    : impl_(std::make_unique<Impl>()) {
  impl_->address = interface_address;
  impl_->server = arv_gv_fake_camera_new(interface_address.c_str(), serial.c_str());
  if (impl_->server == nullptr || !arv_gv_fake_camera_is_running(impl_->server)) {
    if (impl_->server != nullptr) g_object_unref(impl_->server);
    throw CameraError("gige", interface_address,
                      "Aravis GigE Vision simulator did not start (GVCP port 3956 in use?)");
  }
  impl_->camera = arv_gv_fake_camera_get_fake_camera(impl_->server);
  // In trigger mode the simulator looks for a software trigger at this rate (Aravis default
  // 25 Hz, i.e. up to 40 ms latency); 500 Hz makes it answer like a real camera.
  arv_fake_camera_set_trigger_frequency(impl_->camera, 500.0);
}

FakeGigeServer::~FakeGigeServer() {
  if (impl_->server != nullptr) g_object_unref(impl_->server);
}

void FakeGigeServer::setImage(const cv::Mat& grey) {
  ArvFakeCamera* camera = impl_->camera;
  {
    const std::lock_guard lock(impl_->mutex);
    impl_->image = grey.empty() ? cv::Mat() : grey.clone();
  }
  if (grey.empty()) {
    arv_fake_camera_set_fill_pattern(camera, nullptr, nullptr);  // back to the built-in pattern
  } else {
    arv_fake_camera_set_fill_pattern(camera, &Impl::fill, impl_.get());
  }
}

cv::Size FakeGigeServer::frameSize() const {
  ArvFakeCamera* camera = impl_->camera;
  guint32 width = 0, height = 0;
  arv_fake_camera_read_register(camera, ARV_FAKE_CAMERA_REGISTER_WIDTH, &width);
  arv_fake_camera_read_register(camera, ARV_FAKE_CAMERA_REGISTER_HEIGHT, &height);
  return {static_cast<int>(width), static_cast<int>(height)};
}

const std::string& FakeGigeServer::address() const {
  return impl_->address;
}

}  // namespace pickcell::camera
