// CycleStats (counts, percentiles over the last 1000 cycles, the histogram) and the two text
// forms of a snapshot: /status.json and the Prometheus text format 0.0.4, read back.
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <regex>
#include <sstream>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "service/status_snapshot.hpp"
#include "status_fixture.hpp"

namespace pickcell::service {
namespace {

using testing::sampleSnapshot;

// One sample line of the text format, read back: name, labels (unescaped), value.
struct Sample {
  std::string name;
  std::map<std::string, std::string> labels;
  double value = 0;
};

// Reads a label set {a="x",b="y"} with the \\ \" \n escapes, from `text` at `pos` (at '{').
std::map<std::string, std::string> readLabels(const std::string& text, std::size_t& pos) {
  std::map<std::string, std::string> labels;
  ++pos;  // '{'
  while (pos < text.size() && text[pos] != '}') {
    const std::size_t eq = text.find('=', pos);
    const std::string name = text.substr(pos, eq - pos);
    EXPECT_TRUE(std::regex_match(name, std::regex("[a-zA-Z_][a-zA-Z0-9_]*"))) << name;
    pos = eq + 1;
    EXPECT_EQ(text[pos], '"');
    std::string value;
    for (++pos; pos < text.size() && text[pos] != '"'; ++pos) {
      if (text[pos] == '\\') {
        const char e = text[++pos];
        EXPECT_TRUE(e == '\\' || e == '"' || e == 'n') << "bad escape \\" << e;
        value += e == 'n' ? '\n' : e;
      } else {
        EXPECT_NE(text[pos], '\n');
        value += text[pos];
      }
    }
    labels[name] = value;
    ++pos;  // closing quote
    if (text[pos] == ',') ++pos;
  }
  ++pos;  // '}'
  return labels;
}

double readValue(const std::string& token) {
  if (token == "+Inf") return INFINITY;
  if (token == "-Inf") return -INFINITY;
  if (token == "NaN") return NAN;
  std::size_t used = 0;
  const double v = std::stod(token, &used);
  EXPECT_EQ(used, token.size()) << token;
  return v;
}

// Parses a whole exposition, checking the format's rules on the way: every line ends with
// \n, comments are HELP or TYPE, one TYPE per family and before its samples, names valid.
std::vector<Sample> parseExposition(const std::string& text,
                                    std::map<std::string, std::string>* types) {
  EXPECT_FALSE(text.empty());
  EXPECT_EQ(text.back(), '\n');
  std::vector<Sample> samples;
  std::istringstream lines(text);
  std::string line;
  const std::regex name_re("[a-zA-Z_:][a-zA-Z0-9_:]*");
  while (std::getline(lines, line)) {
    if (line.rfind("# TYPE ", 0) == 0) {
      std::istringstream words(line.substr(7));
      std::string name, type;
      words >> name >> type;
      EXPECT_TRUE(std::regex_match(name, name_re)) << line;
      EXPECT_TRUE(type == "counter" || type == "gauge" || type == "histogram") << line;
      EXPECT_EQ(types->count(name), 0u) << "second TYPE line for " << name;
      (*types)[name] = type;
      continue;
    }
    if (line.rfind("# HELP ", 0) == 0) continue;
    if (line.front() == '#') {
      ADD_FAILURE() << "unexpected comment: " << line;
      continue;
    }
    Sample s;
    std::size_t pos = line.find_first_of("{ ");
    s.name = line.substr(0, pos);
    EXPECT_TRUE(std::regex_match(s.name, name_re)) << line;
    if (line[pos] == '{') s.labels = readLabels(line, pos);
    EXPECT_EQ(line[pos], ' ') << line;
    s.value = readValue(line.substr(pos + 1));
    std::string family = s.name;
    for (const char* suffix : {"_bucket", "_sum", "_count"}) {
      const std::string sx(suffix);
      if (!types->count(family) && family.size() > sx.size() &&
          family.compare(family.size() - sx.size(), sx.size(), sx) == 0) {
        family.resize(family.size() - sx.size());
      }
    }
    EXPECT_EQ(types->count(family), 1u) << "sample before its TYPE line: " << line;
    samples.push_back(s);
  }
  return samples;
}

const Sample* find(const std::vector<Sample>& samples, const std::string& name,
                   const std::map<std::string, std::string>& labels = {}) {
  for (const auto& s : samples) {
    if (s.name == name && s.labels == labels) return &s;
  }
  return nullptr;
}

TEST(CycleStats, CountsEveryResultAndTimesOnlyTimedCycles) {
  CycleStats stats;
  stats.record("success", 10.0);
  stats.record("success", 30.0);
  stats.record("busy", std::nullopt);
  stats.record("target_not_found", 20.0);
  StatusSnapshot s;
  stats.fill(s);
  EXPECT_EQ(s.counts, (std::map<std::string, std::uint64_t>{
                          {"busy", 1}, {"success", 2}, {"target_not_found", 1}}));
  EXPECT_EQ(s.window_cycles, 3u);
  EXPECT_EQ(s.p50_ms, 20.0);
  EXPECT_EQ(s.p99_ms, 30.0);
  EXPECT_EQ(s.cycle_seconds.count, 3u);
  EXPECT_NEAR(s.cycle_seconds.sum_seconds, 0.060, 1e-12);
}

TEST(CycleStats, PercentilesLookAtTheLastThousandCyclesOnly) {
  CycleStats stats;
  for (int i = 1; i <= 1500; ++i) stats.record("success", i);  // the window holds 501..1500
  StatusSnapshot s;
  stats.fill(s);
  EXPECT_EQ(s.window_cycles, kCycleWindow);
  EXPECT_EQ(s.p50_ms, 1000.0);  // nearest rank 500 of 1000
  EXPECT_EQ(s.p99_ms, 1490.0);  // rank 990
  EXPECT_EQ(s.counts.at("success"), 1500u);
  EXPECT_EQ(s.cycle_seconds.count, 1500u);  // the histogram is since start
}

TEST(CycleStats, NoCycleMeansNoPercentiles) {
  StatusSnapshot s;
  CycleStats().fill(s);
  EXPECT_FALSE(s.p50_ms);
  EXPECT_FALSE(s.p99_ms);
  const auto json = nlohmann::json::parse(statusJson(s));
  EXPECT_TRUE(json["cycle_ms"]["p50"].is_null());
  EXPECT_TRUE(json["cycle_ms"]["p99"].is_null());
}

TEST(CycleStats, BucketBoundsAreInclusiveAndBadTimesAreNotTimed) {
  CycleStats stats;
  stats.record("success", 10.0);     // exactly le="0.01"
  stats.record("success", 10.0001);  // the next bucket
  stats.record("success", 60000.0);  // beyond every bound: only +Inf
  stats.record("success", NAN);
  stats.record("success", -1.0);
  StatusSnapshot s;
  stats.fill(s);
  EXPECT_EQ(s.cycle_seconds.buckets[0], 1u);
  EXPECT_EQ(s.cycle_seconds.buckets[1], 1u);
  EXPECT_EQ(s.cycle_seconds.buckets.back(), 1u);
  EXPECT_EQ(s.cycle_seconds.count, 3u);
  EXPECT_EQ(s.counts.at("success"), 5u);
}

TEST(CycleStats, RecordingWhileSnapshottingLosesNothing) {
  CycleStats stats;
  std::atomic<bool> done{false};
  std::thread reader([&] {
    while (!done) {
      StatusSnapshot s;
      stats.fill(s);
      if (s.p99_ms) {
        EXPECT_GE(*s.p99_ms, *s.p50_ms);
      }
    }
  });
  for (int i = 0; i < 20000; ++i) stats.record(i % 10 ? "success" : "poor_detection", i % 97);
  done = true;
  reader.join();
  StatusSnapshot s;
  stats.fill(s);
  EXPECT_EQ(s.counts.at("success"), 18000u);
  EXPECT_EQ(s.counts.at("poor_detection"), 2000u);
  EXPECT_EQ(s.cycle_seconds.count, 20000u);
}

TEST(StatusJson, HasTheIssuesKeysWithTheSnapshotsValues) {
  const auto j = nlohmann::json::parse(statusJson(sampleSnapshot()));
  EXPECT_EQ(j["state"], "fault");
  EXPECT_EQ(j["fault"], "camera_fault");
  EXPECT_EQ(j["fault_reason"], "grab timed out after 2000 ms");
  EXPECT_EQ(j["counts"],
            (nlohmann::json{{"camera_fault", 1}, {"success", 7}, {"target_not_found", 1}}));
  EXPECT_EQ(j["cycles"], 9);
  EXPECT_EQ(j["cycle_ms"]["p50"], 35.0);  // 31..37, 95, 2000: rank 5 of 9
  EXPECT_EQ(j["cycle_ms"]["p99"], 2000.0);
  EXPECT_EQ(j["records_dropped"], 3);
  EXPECT_EQ(j["calibration"]["created"], "2024-05-17T08:30:00Z");
  EXPECT_EQ(j["calibration"]["verdict"], "ok");
  EXPECT_EQ(j["calibration"]["sigma_mm"], 0.085);
  EXPECT_EQ(j["calibration"]["sigma_deg"], 0.0017);
  EXPECT_EQ(j["modbus_clients"], 2);
  EXPECT_EQ(j["heartbeat"], 4242);
  EXPECT_EQ(j["last_image"], "00000009");
  EXPECT_EQ(j["last_failures"], (nlohmann::json{"00000009.overlay", "00000008.overlay"}));
}

TEST(StatusJson, UnknownValuesAreNullNotZero) {
  StatusSnapshot s;
  s.state = cell::CellState::kReady;
  const auto j = nlohmann::json::parse(statusJson(s));
  EXPECT_TRUE(j["fault"].is_null());
  EXPECT_TRUE(j["fault_reason"].is_null());
  EXPECT_FALSE(j["calibration"]["active"]);
  EXPECT_TRUE(j["calibration"]["created"].is_null());
  EXPECT_TRUE(j["calibration"]["sigma_mm"].is_null());
  EXPECT_TRUE(j["last_image"].is_null());
  EXPECT_EQ(j["counts"], nlohmann::json::object());
}

TEST(Prometheus, TheTextParsesBackToTheSnapshot) {
  std::map<std::string, std::string> types;
  const std::vector<Sample> samples = parseExposition(prometheusText(sampleSnapshot()), &types);
  EXPECT_EQ(types["pickcell_cycles_total"], "counter");
  EXPECT_EQ(types["pickcell_cycle_seconds"], "histogram");
  EXPECT_EQ(types["pickcell_state"], "gauge");
  EXPECT_EQ(types["pickcell_modbus_clients"], "gauge");
  EXPECT_EQ(types["pickcell_records_dropped_total"], "counter");
  EXPECT_EQ(types["pickcell_heartbeat"], "gauge");
  ASSERT_TRUE(find(samples, "pickcell_cycles_total", {{"result", "success"}}));
  EXPECT_EQ(find(samples, "pickcell_cycles_total", {{"result", "success"}})->value, 7);
  EXPECT_EQ(find(samples, "pickcell_cycles_total", {{"result", "camera_fault"}})->value, 1);
  // Codes not seen yet are there at 0, so rate() has a series from the start; pending never.
  ASSERT_TRUE(find(samples, "pickcell_cycles_total", {{"result", "tilt_limit"}}));
  EXPECT_EQ(find(samples, "pickcell_cycles_total", {{"result", "tilt_limit"}})->value, 0);
  EXPECT_FALSE(find(samples, "pickcell_cycles_total", {{"result", "pending"}}));
  EXPECT_EQ(find(samples, "pickcell_state")->value, 3);
  EXPECT_EQ(find(samples, "pickcell_fault_code")->value, 6);
  EXPECT_EQ(find(samples, "pickcell_modbus_clients")->value, 2);
  EXPECT_EQ(find(samples, "pickcell_records_dropped_total")->value, 3);
  EXPECT_EQ(find(samples, "pickcell_heartbeat")->value, 4242);
}

TEST(Prometheus, TheHistogramIsCumulativeAndEndsAtItsCount) {
  std::map<std::string, std::string> types;
  const std::vector<Sample> samples = parseExposition(prometheusText(sampleSnapshot()), &types);
  std::vector<std::pair<double, double>> buckets;  // le, count
  for (const auto& s : samples) {
    if (s.name == "pickcell_cycle_seconds_bucket")
      buckets.emplace_back(readValue(s.labels.at("le")), s.value);
  }
  ASSERT_EQ(buckets.size(), kCycleBucketsSeconds.size() + 1);
  for (std::size_t i = 1; i < buckets.size(); ++i) {
    EXPECT_GT(buckets[i].first, buckets[i - 1].first);
    EXPECT_GE(buckets[i].second, buckets[i - 1].second);
  }
  EXPECT_TRUE(std::isinf(buckets.back().first));
  EXPECT_EQ(buckets.back().second, 9);
  EXPECT_EQ(find(samples, "pickcell_cycle_seconds_count")->value, 9);
  // 7 picks of 31..37 ms are at or below 0.05 s, not below 0.025 s; 95 ms by 0.1; 2 s by 2.5.
  const auto count_at = [&](double le) {
    for (const auto& [bound, count] : buckets) {
      if (bound == le) return count;
    }
    return -1.0;
  };
  EXPECT_EQ(count_at(0.025), 0);
  EXPECT_EQ(count_at(0.05), 7);
  EXPECT_EQ(count_at(0.1), 8);
  EXPECT_EQ(count_at(1.0), 8);
  EXPECT_EQ(count_at(2.5), 9);
  EXPECT_NEAR(find(samples, "pickcell_cycle_seconds_sum")->value, (7 * 34 + 95 + 2000) / 1000.0,
              1e-9);
}

TEST(Prometheus, LabelValuesAreEscaped) {
  EXPECT_EQ(prometheusLabelValue("a\"b\\c\nd"), "\"a\\\"b\\\\c\\nd\"");
  StatusSnapshot s;
  s.counts["odd \"name\" \\ with\nbreak"] = 4;
  std::map<std::string, std::string> types;
  const std::vector<Sample> samples = parseExposition(prometheusText(s), &types);
  const Sample* odd =
      find(samples, "pickcell_cycles_total", {{"result", "odd \"name\" \\ with\nbreak"}});
  ASSERT_TRUE(odd);
  EXPECT_EQ(odd->value, 4);
}

TEST(Prometheus, NumbersUseTheFormatsSpellings) {
  EXPECT_EQ(prometheusNumber(3), "3");
  EXPECT_EQ(prometheusNumber(0.025), "0.025");
  EXPECT_EQ(prometheusNumber(INFINITY), "+Inf");
  EXPECT_EQ(prometheusNumber(-INFINITY), "-Inf");
  EXPECT_EQ(prometheusNumber(NAN), "NaN");
}

}  // namespace
}  // namespace pickcell::service
