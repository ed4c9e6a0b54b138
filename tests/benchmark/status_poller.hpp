// A browser on pickcelld's status page, as far as the daemon sees it: GET /status.json once per
// second and, as the page's script does, the last overlay when it changes and each new failure
// thumbnail once. Its own thread; httplib.h stays in the .cpp (its resolv.h breaks Eigen).
#pragma once

#include <atomic>
#include <cstdint>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace pickcell::bench {

class StatusPoller {
 public:
  explicit StatusPoller(int port);
  ~StatusPoller();  ///< stops and joins
  StatusPoller(const StatusPoller&) = delete;
  StatusPoller& operator=(const StatusPoller&) = delete;

  struct Summary {
    int polls = 0;         ///< /status.json answered 200 with JSON
    int errors = 0;        ///< no answer, another status, or not JSON
    int images = 0;        ///< PNGs fetched (overlay and thumbnails)
    int image_errors = 0;  ///< PNGs not answered 200 (e.g. removed from the ring meanwhile)
    std::vector<double> status_ms;  ///< time of each /status.json request
    std::string last_status;        ///< the last /status.json body
  };
  Summary summary() const;
  /// One /status.json now (not counted); "" when it gets no 200.
  std::string fetchStatus() const;

 private:
  void loop();

  int port_;
  std::atomic<bool> stop_{false};
  mutable std::mutex mutex_;
  Summary summary_;
  std::thread thread_;
};

}  // namespace pickcell::bench
