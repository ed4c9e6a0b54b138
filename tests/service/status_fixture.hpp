// A status server on a loopback port fed with a fixed snapshot, a records directory holding a
// real PNG, and a raw HTTP/1.1 client for requests that a normal client would rewrite.
#pragma once

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <csignal>
#include <filesystem>
#include <memory>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "service/http_status.hpp"
#include "service/status_snapshot.hpp"
#include "support/temp_dir.hpp"

namespace pickcell::service::testing {

/// A cell in camera fault after 9 requests, with a calibration, two clients and records.
inline StatusSnapshot sampleSnapshot() {
  StatusSnapshot s;
  s.state = cell::CellState::kFault;
  s.fault = cell::ResultCode::kCameraFault;
  s.fault_reason = "grab timed out after 2000 ms";
  s.calibration.active = true;
  s.calibration.created = "2024-05-17T08:30:00Z";
  s.calibration.verdict = "ok";
  s.calibration.sigma_mm = 0.085;
  s.calibration.sigma_deg = 0.0017;
  s.calibration.file = "/var/lib/pickcell/calibration.yaml";
  CycleStats stats;
  for (int i = 1; i <= 7; ++i) stats.record("success", 30.0 + i);
  stats.record("target_not_found", 95.0);
  stats.record("camera_fault", 2000.0);
  stats.fill(s);
  s.modbus_clients = 2;
  s.heartbeat = 4242;
  s.records_dropped = 3;
  s.last_image = "00000009";
  s.last_overlay = "00000009.overlay";
  s.last_failures = {"00000009.overlay", "00000008.overlay"};
  s.version = "0.1.0";
  return s;
}

/// A 8-bit grey gradient PNG of width x height.
inline void writePng(const std::filesystem::path& path, int width, int height) {
  cv::Mat image(height, width, CV_8UC1);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x)
      image.at<unsigned char>(y, x) = static_cast<unsigned char>((x * 4 + y) & 0xFF);
  }
  std::filesystem::create_directories(path.parent_path());
  cv::imwrite(path.string(), image);
}

struct RawResponse {
  int status = 0;  ///< 0: no status line (connection closed or timed out)
  std::string head;
  std::string body;
  std::string all;
};

/// Sends `bytes` as they are to 127.0.0.1:`port` and reads until the server closes (or
/// `timeout`).
inline RawResponse rawExchange(std::uint16_t port, const std::string& bytes,
                               std::chrono::milliseconds timeout = std::chrono::seconds(5)) {
  RawResponse r;
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(port);
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&address), sizeof(address)) != 0) {
    ::close(fd);
    return r;
  }
  static_cast<void>(::send(fd, bytes.data(), bytes.size(), MSG_NOSIGNAL));
  const auto end = std::chrono::steady_clock::now() + timeout;
  char buffer[65536];
  while (std::chrono::steady_clock::now() < end) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 50) <= 0) continue;
    const ssize_t n = ::recv(fd, buffer, sizeof(buffer), 0);
    if (n <= 0) break;
    r.all.append(buffer, static_cast<std::size_t>(n));
  }
  ::close(fd);
  if (r.all.rfind("HTTP/1.1 ", 0) == 0 && r.all.size() >= 12)
    r.status = std::stoi(r.all.substr(9, 3));
  const auto split = r.all.find("\r\n\r\n");
  r.head = r.all.substr(0, split);
  if (split != std::string::npos) r.body = r.all.substr(split + 4);
  return r;
}

inline RawResponse rawGet(std::uint16_t port, const std::string& target) {
  return rawExchange(port, "GET " + target + " HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n");
}

/// A temporary directory with records/ (00000009.png 64 x 48, its overlay, one failure's
/// overlay), report/ (index.html, fig.svg) and a secret.png beside them that no URL may reach.
class StatusFixture {
 public:
  StatusFixture() {
    std::signal(SIGPIPE, SIG_IGN);  // cpp-httplib's client sends without MSG_NOSIGNAL
    writePng(records() / "00000009.png", 64, 48);
    writePng(records() / "00000009.overlay.png", 64, 48);
    writePng(records() / "00000008.overlay.png", 32, 24);
    writePng(dir_.path() / "secret.png", 8, 8);
    dir_.write("report/index.html", "<!DOCTYPE html><title>report</title><img src=\"fig.svg\">");
    dir_.write("report/fig.svg", "<svg xmlns=\"http://www.w3.org/2000/svg\"/>");
  }

  std::filesystem::path records() const { return dir_.path() / "records"; }
  std::filesystem::path report() const { return dir_.path() / "report"; }
  const std::filesystem::path& root() const { return dir_.path(); }

  HttpStatusOptions options() const {
    HttpStatusOptions o;
    o.port = 0;
    o.records_directory = records();
    o.report_directory = report();
    return o;
  }

  /// Starts a server serving `snapshot` on a free port.
  HttpStatusServer& start(HttpStatusOptions o, StatusSnapshot snapshot = sampleSnapshot()) {
    server_ = std::make_unique<HttpStatusServer>(std::move(o), [snapshot] { return snapshot; });
    server_->start();
    return *server_;
  }
  HttpStatusServer& start() { return start(options()); }
  HttpStatusServer& server() { return *server_; }

 private:
  pickcell::testing::TempDir dir_{"pickcell-http"};
  std::unique_ptr<HttpStatusServer> server_;
};

}  // namespace pickcell::service::testing
