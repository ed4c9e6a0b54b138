// A log rate limiter for repetitive events (connects, disconnects) keyed by their source. Within
// one window each key may log `per_key` events and all untrusted keys together `burst` events;
// what is held back is counted and handed out as one summary when the suppression has been quiet
// for `quiet` or has lasted a whole window. "Trusted" keys (a PLC named in an allow-list) are
// never crowded out by other keys: only their own per-key budget applies to them.
//
// Pure logic with the time passed in, so a test drives it with its own clock. Not thread-safe:
// one owner thread (the Modbus server's loop) calls it.
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace pickcell::io {

struct RateLimitSettings {
  std::size_t per_key = 10;  ///< events one key logs individually per window
  std::size_t burst = 20;    ///< events all untrusted keys together log per window
  std::chrono::milliseconds window{10000};
  /// A summary comes this long after the last held-back event (the storm is over), or at the
  /// latest one window after the first.
  std::chrono::milliseconds quiet{1000};
};

/// What was held back since the previous summary.
struct SuppressedSummary {
  std::uint64_t events = 0;
  /// Per kind ("connected", "closed"), in the order first seen.
  std::vector<std::pair<std::string, std::uint64_t>> by_kind;
  /// Per key, most events first. At most kMaxTrackedKeys entries; `untracked_events` holds the
  /// rest, from keys beyond that many.
  std::vector<std::pair<std::string, std::uint64_t>> by_key;
  std::uint64_t untracked_events = 0;
  /// From the first to the last held-back event.
  std::chrono::milliseconds span{0};
};

class EventRateLimiter {
 public:
  using TimePoint = std::chrono::steady_clock::time_point;
  /// Distinct keys counted by name in one summary; a storm from more sources only adds counts.
  static constexpr std::size_t kMaxTrackedKeys = 1000;

  explicit EventRateLimiter(RateLimitSettings settings = {});

  /// True: log this event now. False: it is counted for the next summary.
  bool admit(std::string_view key, std::string_view kind, TimePoint now, bool trusted = false);
  /// The summary when one is due at `now` (see RateLimitSettings::quiet), else nullopt.
  std::optional<SuppressedSummary> poll(TimePoint now);
  /// Whatever is held back, due or not (at shutdown); nullopt if nothing is.
  std::optional<SuppressedSummary> flush();
  /// Events held back since construction (all summaries, and the one pending).
  std::uint64_t suppressedTotal() const { return suppressed_total_; }

 private:
  void rollWindow(TimePoint now);
  void hold(std::string_view key, std::string_view kind, TimePoint now);

  RateLimitSettings settings_;
  bool window_open_ = false;
  TimePoint window_start_{};
  std::map<std::string, std::size_t, std::less<>> logged_;  ///< this window, per key
  std::size_t untrusted_logged_ = 0;                        ///< this window, all untrusted keys

  SuppressedSummary pending_;
  std::map<std::string, std::uint64_t, std::less<>> pending_keys_;
  TimePoint first_held_{};
  TimePoint last_held_{};
  std::uint64_t suppressed_total_ = 0;
};

/// "1990 more <what> not logged over 0.8 s (995 connected, 995 closed) from 3 addresses:
/// 127.0.0.2 (700), 127.0.0.3 (650), 127.0.0.4 (640)"; the three busiest keys are named.
std::string summaryText(const SuppressedSummary& summary, std::string_view what,
                        std::string_view key_one = "address",
                        std::string_view key_many = "addresses");

}  // namespace pickcell::io
