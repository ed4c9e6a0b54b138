#include "io/event_rate_limiter.hpp"

#include <algorithm>
#include <array>
#include <cstdio>

namespace pickcell::io {

EventRateLimiter::EventRateLimiter(RateLimitSettings settings) : settings_(settings) {}

void EventRateLimiter::rollWindow(TimePoint now) {
  if (window_open_ && now - window_start_ < settings_.window) return;
  window_open_ = true;
  window_start_ = now;
  logged_.clear();
  untrusted_logged_ = 0;
}

bool EventRateLimiter::admit(std::string_view key, std::string_view kind, TimePoint now,
                             bool trusted) {
  rollWindow(now);
  // Checked before the key is looked up: past the burst an untrusted key is not remembered, so
  // the budget map stays small whatever the number of sources in a storm.
  if (!trusted && untrusted_logged_ >= settings_.burst) {
    hold(key, kind, now);
    return false;
  }
  auto it = logged_.try_emplace(std::string(key), 0).first;
  if (it->second >= settings_.per_key) {
    hold(key, kind, now);
    return false;
  }
  ++it->second;
  if (!trusted) ++untrusted_logged_;
  return true;
}

void EventRateLimiter::hold(std::string_view key, std::string_view kind, TimePoint now) {
  if (pending_.events == 0) first_held_ = now;
  last_held_ = now;
  ++pending_.events;
  ++suppressed_total_;
  auto by_kind = std::find_if(pending_.by_kind.begin(), pending_.by_kind.end(),
                              [&](const auto& entry) { return entry.first == kind; });
  if (by_kind == pending_.by_kind.end()) {
    pending_.by_kind.emplace_back(std::string(kind), 1);
  } else {
    ++by_kind->second;
  }
  if (auto known = pending_keys_.find(key); known != pending_keys_.end()) {
    ++known->second;
  } else if (pending_keys_.size() < kMaxTrackedKeys) {
    pending_keys_.emplace(std::string(key), 1);
  } else {
    ++pending_.untracked_events;
  }
}

std::optional<SuppressedSummary> EventRateLimiter::poll(TimePoint now) {
  if (pending_.events == 0) return std::nullopt;
  if (now - last_held_ < settings_.quiet && now - first_held_ < settings_.window) {
    return std::nullopt;
  }
  return flush();
}

std::optional<SuppressedSummary> EventRateLimiter::flush() {
  if (pending_.events == 0) return std::nullopt;
  SuppressedSummary out = std::move(pending_);
  out.span = std::chrono::duration_cast<std::chrono::milliseconds>(last_held_ - first_held_);
  out.by_key.assign(pending_keys_.begin(), pending_keys_.end());
  std::stable_sort(out.by_key.begin(), out.by_key.end(),
                   [](const auto& a, const auto& b) { return a.second > b.second; });
  pending_ = SuppressedSummary{};
  pending_keys_.clear();
  return out;
}

std::string summaryText(const SuppressedSummary& summary, std::string_view what,
                        std::string_view key_one, std::string_view key_many) {
  std::array<char, 32> seconds{};
  std::snprintf(seconds.data(), seconds.size(), "%.1f",
                static_cast<double>(summary.span.count()) / 1000.0);
  std::string text = std::to_string(summary.events) + " more " + std::string(what) +
                     " not logged over " + seconds.data() + " s (";
  for (std::size_t i = 0; i < summary.by_kind.size(); ++i) {
    text += (i > 0 ? ", " : "") + std::to_string(summary.by_kind[i].second) + " " +
            summary.by_kind[i].first;
  }
  const std::size_t keys = summary.by_key.size();
  text += ") from " + std::string(summary.untracked_events > 0 ? "more than " : "") +
          std::to_string(keys) + " " + std::string(keys == 1 ? key_one : key_many) + ":";
  const std::size_t named = std::min<std::size_t>(keys, 3);
  for (std::size_t i = 0; i < named; ++i) {
    text += (i > 0 ? ", " : " ") + summary.by_key[i].first + " (" +
            std::to_string(summary.by_key[i].second) + ")";
  }
  if (keys > named) text += ", ...";
  return text;
}

}  // namespace pickcell::io
