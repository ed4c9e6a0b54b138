// Cycle records: what the cell saw and decided, kept on disk for whoever looks into a pick that
// went wrong (README "Cycle records"). One JSON record per answered request and, for every
// failure and the last keep_successes successes, the image and an overlay PNG, in the bounded
// ring of cycle_record_ring.hpp under <state_directory>/records/.
//
// The cycle thread only hands a record over (submit): one worker thread draws the overlay,
// encodes the PNGs and writes the files, so a slow disk never slows a pick. What waits between
// them is bounded twice: at most frame_capacity grabbed frames (the memory) and queue_capacity
// records. The frames go first when the worker falls behind: a success is queued without its
// frame once half the frames are taken or 2 records wait, a failure once all frames are or half
// the queue waits (the JSON says why it has no image and keeps the points and fit, and
// images_skipped() counts it); only when queue_capacity records wait is a record
// dropped (dropped()). A write error (a full disk) is logged once, not per record, and picking
// goes on; when a record is written again, that is logged too.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <filesystem>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "cell/pick_cycle.hpp"
#include "geometry/pose_convention.hpp"
#include "io/json_write.hpp"
#include "service/cycle_record_ring.hpp"
#include "service/logging.hpp"
#include "service/records_config.hpp"
#include "vision/overlay.hpp"

namespace pickcell::service {

/// A short id of a calibration's content (camera model and base_T_camera), the same for the same
/// numbers wherever the file lives: 12 hex digits.
std::string calibrationId(const cell::CellCalibration& calibration);

/// One record as the cycle thread hands it over: plain values and a shared image, cheap to copy.
struct RecordInput {
  cell::CycleOutcome outcome;
  /// What the camera saw and what was found in it; null when nothing was grabbed.
  std::shared_ptr<const vision::FrameView> view;
  std::chrono::system_clock::time_point time;  ///< when the request was answered
  std::string calibration_id;                  ///< calibrationId(); "" without a calibration
};

/// The record's JSON without the fields the ring fills in ("id", "image", "overlay", which are
/// present as null). The setpoint is in `convention`, as on the registers. The worker may add
/// "image_note": why a record that would keep its images has none (the writer was behind, or
/// they could not be made).
io::Document recordDocument(const RecordInput& input, geometry::PoseConvention convention);


struct RecordsOptions {
  std::filesystem::path directory;  ///< <state_directory>/records
  geometry::PoseConvention pose_convention = geometry::PoseConvention::kXyzMmRpyDeg;
  std::size_t queue_capacity = 64;  ///< records waiting (a record without a frame is ~1 kB)
  std::size_t frame_capacity = 8;   ///< grabbed frames waiting (2.3 MB each at 1920 x 1200)
  /// How files are written; empty: io::writeFileAtomically. Tests put a slow or full disk here.
  RecordRing::WriteFile write;
};

class CycleRecords {
 public:
  /// Starts the worker, which first takes over the ring already in the directory (ids go on).
  /// Does no I/O itself: a directory that cannot be created is a logged write error.
  CycleRecords(RecordsConfig config, RecordsOptions options, Logger& log);
  ~CycleRecords();  ///< writes what is queued, then stops the worker
  CycleRecords(const CycleRecords&) = delete;
  CycleRecords& operator=(const CycleRecords&) = delete;

  /// Queues a record and returns at once, never waiting for the disk; may leave its frame
  /// behind (see above). False when queue_capacity records wait: the record is dropped and
  /// counted. Thread-safe.
  bool submit(RecordInput input);
  /// Waits until everything submitted so far is written (or failed). For tests and shutdown.
  void flush();

  std::uint64_t dropped() const { return dropped_.load(); }  ///< queue full
  /// Records queued without the image they would have kept, the worker being behind.
  std::uint64_t imagesSkipped() const { return images_skipped_.load(); }
  std::uint64_t written() const { return written_.load(); }
  std::uint64_t failed() const { return failed_.load(); }  ///< lost to write errors
  const std::filesystem::path& directory() const { return options_.directory; }
  /// The newest records with images (the last kRecentFailures failures), as of the last write;
  /// any thread.
  static constexpr std::size_t kRecentFailures = 8;
  RecordRing::Recent recent() const;

 private:
  void workerLoop();
  struct Queued {
    RecordInput input;
    std::string image_note;    ///< why its frame was left behind, or ""
    bool holds_frame = false;  ///< input.view has its image, counted in frames_
  };
  /// Whether a record would keep its images (failures, and successes while keep_successes > 0).
  bool wantsImages(const RecordInput& input) const;
  void writeRecord(const Queued& queued);
  void reportFailure(const std::string& what);
  void reportProblems();

  RecordsConfig config_;
  RecordsOptions options_;
  Logger& log_;
  RecordRing ring_;       // the worker's only
  bool failing_ = false;  // the worker's: a write error was logged and none succeeded since
  std::uint64_t failed_since_ = 0;

  mutable std::mutex recent_mutex_;
  RecordRing::Recent recent_;  // the worker's copy of ring_.recent(), for other threads

  std::atomic<std::uint64_t> dropped_{0};
  std::atomic<std::uint64_t> images_skipped_{0};
  std::atomic<std::uint64_t> written_{0};
  std::atomic<std::uint64_t> failed_{0};
  std::mutex mutex_;
  std::condition_variable wake_;  // the worker: work or stop
  std::condition_variable idle_;  // flush(): queue empty and nothing in hand
  std::deque<Queued> queue_;
  std::size_t frames_ = 0;  // frames held by queue_ and the record in hand
  bool busy_ = false;
  bool stop_ = false;
  std::thread worker_;
};

}  // namespace pickcell::service
