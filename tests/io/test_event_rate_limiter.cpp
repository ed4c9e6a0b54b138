// The connection-log rate limiter with a test clock: budgets per key and per window, the burst
// shared by untrusted keys, trusted keys outside that burst, and summaries that count every
// held-back event.
#include "io/event_rate_limiter.hpp"

#include <gtest/gtest.h>

#include <string>

namespace pickcell::io {
namespace {

using std::chrono::milliseconds;
using TimePoint = EventRateLimiter::TimePoint;

const TimePoint kStart{std::chrono::hours(1)};

RateLimitSettings smallLimits() {
  RateLimitSettings s;
  s.per_key = 3;
  s.burst = 5;
  s.window = milliseconds(10000);
  s.quiet = milliseconds(1000);
  return s;
}

TEST(EventRateLimiter, LogsThePerKeyBudgetThenCountsTheRestIntoOneSummary) {
  EventRateLimiter limiter(smallLimits());
  int logged = 0;
  for (int i = 0; i < 100; ++i) {
    const TimePoint t = kStart + milliseconds(i);
    if (limiter.admit("10.0.0.5", i % 2 == 0 ? "connected" : "closed", t)) ++logged;
  }
  EXPECT_EQ(logged, 3);
  // Still storming (last event 0.5 s ago): no summary yet.
  EXPECT_FALSE(limiter.poll(kStart + milliseconds(600)));
  const auto summary = limiter.poll(kStart + milliseconds(99 + 1000));
  ASSERT_TRUE(summary);
  EXPECT_EQ(summary->events, 97u);
  ASSERT_EQ(summary->by_kind.size(), 2u);
  EXPECT_EQ(summary->by_kind[0], (std::pair<std::string, std::uint64_t>{"closed", 49}));
  EXPECT_EQ(summary->by_kind[1], (std::pair<std::string, std::uint64_t>{"connected", 48}));
  ASSERT_EQ(summary->by_key.size(), 1u);
  EXPECT_EQ(summary->by_key[0].second, 97u);
  EXPECT_EQ(summary->span, milliseconds(96));  // events 3..99
  EXPECT_EQ(summaryText(*summary, "client events"),
            "97 more client events not logged over 0.1 s (49 closed, 48 connected) from 1 "
            "address: 10.0.0.5 (97)");
  // Nothing left: no second summary, and the total keeps what was reported.
  EXPECT_FALSE(limiter.poll(kStart + milliseconds(5000)));
  EXPECT_FALSE(limiter.flush());
  EXPECT_EQ(limiter.suppressedTotal(), 97u);
}

TEST(EventRateLimiter, ANewWindowRestoresTheBudget) {
  EventRateLimiter limiter(smallLimits());
  for (int i = 0; i < 5; ++i) limiter.admit("a", "connected", kStart + milliseconds(i));
  EXPECT_FALSE(limiter.admit("a", "connected", kStart + milliseconds(9999)));
  EXPECT_TRUE(limiter.admit("a", "connected", kStart + milliseconds(10005)));
  const auto summary = limiter.poll(kStart + milliseconds(10005));
  ASSERT_TRUE(summary);  // the held-back events are older than a window
  EXPECT_EQ(summary->events, 3u);
}

TEST(EventRateLimiter, AContinuousStormIsSummarisedOnceAWindowAtLeast) {
  EventRateLimiter limiter(smallLimits());
  int logged = 0;
  std::uint64_t summarised = 0;
  int summaries = 0;
  // 1000 events a second for 30 s: never quiet.
  for (int i = 0; i < 30000; ++i) {
    const TimePoint t = kStart + milliseconds(i);
    if (limiter.admit("a", "connected", t)) ++logged;
    if (const auto s = limiter.poll(t)) {
      ++summaries;
      summarised += s->events;
      EXPECT_LE(s->span, milliseconds(10000));
    }
  }
  if (const auto s = limiter.flush()) summarised += s->events;
  EXPECT_EQ(logged, 9);  // 3 per 10 s window
  EXPECT_GE(summaries, 2);
  EXPECT_LE(summaries, 3);
  EXPECT_EQ(summarised + static_cast<std::uint64_t>(logged), 30000u);
}

TEST(EventRateLimiter, ManySourcesShareTheBurstAndTrustedKeysAreNeverCrowdedOut) {
  EventRateLimiter limiter(smallLimits());
  int logged = 0;
  for (int i = 0; i < 2000; ++i) {
    const std::string key = "10.0." + std::to_string(i / 250) + "." + std::to_string(i % 250);
    if (limiter.admit(key, "refused", kStart + milliseconds(i / 10))) ++logged;
  }
  EXPECT_EQ(logged, 5);  // the burst: the first five keys, one event each
  // The PLC (trusted) in the middle of the storm: logged, up to its own budget.
  const TimePoint t = kStart + milliseconds(300);
  EXPECT_TRUE(limiter.admit("192.168.0.10", "connected", t, true));
  EXPECT_TRUE(limiter.admit("192.168.0.10", "closed", t, true));
  EXPECT_TRUE(limiter.admit("192.168.0.10", "connected", t, true));
  EXPECT_FALSE(limiter.admit("192.168.0.10", "closed", t, true));
  // An untrusted newcomer is not.
  EXPECT_FALSE(limiter.admit("10.9.9.9", "connected", t));
  const auto summary = limiter.flush();
  ASSERT_TRUE(summary);
  EXPECT_EQ(summary->events, 1995u + 1u + 1u);
  // 1000 keys by name; the other 995 storm keys, the PLC's 4th event and the newcomer counted.
  EXPECT_EQ(summary->by_key.size(), EventRateLimiter::kMaxTrackedKeys);
  EXPECT_EQ(summary->untracked_events, 997u);
  EXPECT_NE(summaryText(*summary, "events").find("from more than 1000 addresses: "),
            std::string::npos)
      << summaryText(*summary, "events");
}

}  // namespace
}  // namespace pickcell::io
