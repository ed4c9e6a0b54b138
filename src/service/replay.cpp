#include "service/replay.hpp"

#include <algorithm>
#include <chrono>
#include <exception>
#include <utility>

#include "geometry/pose_convention.hpp"
#include "vision/image_io.hpp"

namespace pickcell::service {
namespace {

namespace fs = std::filesystem;

// Serves the one image of the record being replayed: every grab of its cycle sees that frame.
class RecordedFrame : public cell::FrameSource {
 public:
  void set(cv::Mat image) { image_ = std::move(image); }
  cell::Frame grab(std::chrono::milliseconds) override {
    cell::Frame frame;
    frame.status = cell::Frame::Status::kOk;
    frame.image = image_;
    frame.timestamp = std::chrono::steady_clock::now();
    return frame;
  }
  int width() const override { return 0; }  // each record's image is checked by the cycle
  int height() const override { return 0; }
  std::string name() const override { return "recorded images"; }

 private:
  cv::Mat image_;
};

std::optional<std::uint64_t> unsignedField(const io::Document& doc, const char* key) {
  const auto it = doc.find(key);
  if (it == doc.end() || !it->is_number_unsigned()) return std::nullopt;
  return it->get<std::uint64_t>();
}

// The record's setpoint in its own convention's columns, or nullopt when it has none.
std::optional<geometry::Transform> recordedSetpoint(const io::Document& doc) {
  if (!doc.contains("setpoint") || !doc.at("setpoint").is_object()) return std::nullopt;
  const io::Document& setpoint = doc.at("setpoint");
  const auto convention = geometry::parsePoseConvention(recordText(doc, "pose_convention", ""));
  if (!convention) return std::nullopt;
  std::vector<double> values;
  for (const std::string& column : geometry::columnNames(*convention)) {
    if (!setpoint.contains(column) || !setpoint.at(column).is_number()) return std::nullopt;
    values.push_back(setpoint.at(column).get<double>());
  }
  try {
    return geometry::fromValues(*convention, values);
  } catch (const std::exception&) {
    return std::nullopt;  // not a pose: compared as "no setpoint"
  }
}

ReplayRow rowOf(const RecordFile& record) {
  ReplayRow row;
  row.id = record.id;
  row.request_id = static_cast<std::uint16_t>(unsignedField(record.doc, "request_id").value_or(0));
  row.job = static_cast<std::uint16_t>(unsignedField(record.doc, "job").value_or(0));
  row.recorded_result = recordText(record.doc, "result", "?");
  const auto rms = record.doc.find("reprojection_rms_px");
  if (rms != record.doc.end() && rms->is_number()) row.recorded_rms_px = rms->get<double>();
  if (row.recorded_result == "success") row.recorded_base_T_flange = recordedSetpoint(record.doc);
  return row;
}

void compare(ReplayRow& row) {
  const cell::CycleOutcome& outcome = *row.replayed;
  if (!row.recorded_base_T_flange || outcome.result.code != cell::ResultCode::kSuccess) return;
  row.moved_mm =
      geometry::translationDistance(*row.recorded_base_T_flange, outcome.result.base_T_flange);
  row.moved_deg =
      geometry::rotationAngleDeg(*row.recorded_base_T_flange, outcome.result.base_T_flange);
}

}  // namespace

std::vector<ReplayRow> replayRecords(const std::vector<RecordFile>& records, const fs::path& dir,
                                     cell::PickCycleConfig config) {
  RecordedFrame frame;
  cell::PickCycle cycle(std::move(config), frame);
  std::vector<ReplayRow> rows;
  for (const RecordFile& record : records) {
    ReplayRow row = rowOf(record);
    const auto command = unsignedField(record.doc, "command_code");
    const fs::path image = recordImage(dir, record.doc);
    if (command != static_cast<std::uint64_t>(cell::Command::kLocateAndPick)) {
      row.skipped = "not a pick (" + recordText(record.doc, "command", "?") + ")";
    } else if (image.empty()) {
      row.skipped = "no image kept";
    } else {
      try {
        frame.set(vision::loadGrayImage(image));
        cell::PlcRequest request;
        request.generation = record.id;
        request.request_id = row.request_id;
        request.command = static_cast<std::uint16_t>(cell::Command::kLocateAndPick);
        request.job = row.job;
        row.replayed = cycle.run(request);
        compare(row);
      } catch (const std::exception& e) {
        row.skipped = std::string("image not readable: ") + e.what();
      }
    }
    rows.push_back(std::move(row));
  }
  return rows;
}

ReplaySummary summarize(const std::vector<ReplayRow>& rows) {
  ReplaySummary s;
  s.records = rows.size();
  for (const ReplayRow& row : rows) {
    if (!row.replayed) continue;
    ++s.replayed;
    const bool same = cell::resultCodeName(row.replayed->result.code) == row.recorded_result;
    ++(same ? s.same_result : s.changed_result);
    s.max_moved_mm = std::max(s.max_moved_mm, row.moved_mm.value_or(0.0));
    s.max_moved_deg = std::max(s.max_moved_deg, row.moved_deg.value_or(0.0));
  }
  return s;
}

}  // namespace pickcell::service
