#include "status_poller.hpp"

#include <chrono>
#include <set>

#include <nlohmann/json.hpp>

// Last: it brings <resolv.h>, whose `_res` macro breaks Eigen's headers included after it.
#include <httplib.h>

namespace pickcell::bench {

namespace {

using Clock = std::chrono::steady_clock;

httplib::Client makeClient(int port) {
  httplib::Client client("127.0.0.1", port);
  client.set_connection_timeout(std::chrono::seconds(2));
  client.set_read_timeout(std::chrono::seconds(5));
  return client;
}

}  // namespace

StatusPoller::StatusPoller(int port) : port_(port), thread_([this] { loop(); }) {}

StatusPoller::~StatusPoller() {
  stop_ = true;
  thread_.join();
}

StatusPoller::Summary StatusPoller::summary() const {
  std::lock_guard lock(mutex_);
  return summary_;
}

std::string StatusPoller::fetchStatus() const {
  httplib::Client client = makeClient(port_);
  const auto res = client.Get("/status.json");
  return res && res->status == 200 ? res->body : std::string();
}

void StatusPoller::loop() {
  httplib::Client client = makeClient(port_);
  std::string shown_overlay;
  std::set<std::string> thumbnails;  // a browser caches them
  auto next = Clock::now();
  while (!stop_) {
    const auto t0 = Clock::now();
    const auto res = client.Get("/status.json");
    const double took = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    const nlohmann::json status = res && res->status == 200
                                      ? nlohmann::json::parse(res->body, nullptr, false)
                                      : nlohmann::json(nlohmann::json::value_t::discarded);
    std::vector<std::string> wanted;
    if (status.is_object()) {
      const auto& overlay = status.value("last_overlay", nlohmann::json());
      if (overlay.is_string() && overlay.get<std::string>() != shown_overlay) {
        shown_overlay = overlay.get<std::string>();
        wanted.push_back(shown_overlay);
      }
      for (const auto& name : status.value("last_failures", nlohmann::json::array())) {
        if (name.is_string() && thumbnails.insert(name.get<std::string>()).second) {
          wanted.push_back(name.get<std::string>());
        }
      }
    }
    int images = 0;
    int image_errors = 0;
    for (const std::string& name : wanted) {
      const auto png = client.Get("/records/" + name + ".png");
      (png && png->status == 200 ? images : image_errors) += 1;
    }
    {
      std::lock_guard lock(mutex_);
      if (status.is_object()) {
        ++summary_.polls;
        summary_.status_ms.push_back(took);
        summary_.last_status = res->body;
      } else {
        ++summary_.errors;
      }
      summary_.images += images;
      summary_.image_errors += image_errors;
    }
    next += std::chrono::seconds(1);
    while (!stop_ && Clock::now() < next) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  }
}

}  // namespace pickcell::bench
