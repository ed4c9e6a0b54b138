// The background solve of commissioning: calibrates a capture set on its own thread, the way
// `pickcell calibrate DIR` does (calibration/pipeline.hpp), and judges the result
// (calibration/verdict.hpp). The cycle thread keeps serving picks meanwhile. A successful solve
// also writes its calibration report (calibration/report_html.hpp) to the pending report
// directory; accept makes it the active one, which the status page serves.
#pragma once

#include <atomic>
#include <filesystem>
#include <functional>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include <Eigen/Core>

#include "calibration/pipeline.hpp"
#include "calibration/verdict.hpp"

namespace pickcell::cell {

/// The calibration report directories under the state directory: `active` (the accepted
/// calibration's, served as /calibration/report/), `pending` (the last solve's, until accepted)
/// and `previous` (the one before the active, for rollback). They move as the calibration files
/// do (state_store.hpp); an absent one means that calibration has no report.
struct ReportDirectories {
  std::filesystem::path active;
  std::filesystem::path pending;
  std::filesystem::path previous;
};
ReportDirectories reportDirectories(const std::filesystem::path& state_directory);

struct SolveJob {
  std::filesystem::path dataset;  ///< a dataset directory (the capture set)
  calibration::VerdictLimits limits;
  Eigen::Vector3d box_min{-1, -1, -1};  ///< the workspace, for the predicted pick error
  Eigen::Vector3d box_max{1, 1, 1};
  int threads = 1;
  const std::atomic<bool>* cancel = nullptr;  ///< stops the solve early (verdict failed)
  /// Where the report of a successful solve goes (replaced); the directory is removed first, so
  /// it never holds an older solve's report. Empty: no report.
  std::filesystem::path report_directory;
};

struct SolveOutcome {
  /// Empty when the dataset loaded and was solved (whatever the verdict); else why not (the
  /// verdict is then kFailed).
  std::string error;
  calibration::DatasetSolve solve;
  calibration::Judgement judgement;
  double seconds = 0;  ///< wall-clock time of the whole job
  bool report_written = false;
  std::string report_error;     ///< why the report could not be written; empty otherwise
  double report_seconds = 0;    ///< of the report alone
};

class SolveWorker {
 public:
  /// `on_done` is called on the worker thread once the outcome can be taken.
  explicit SolveWorker(std::function<void()> on_done) : on_done_(std::move(on_done)) {}
  SolveWorker(const SolveWorker&) = delete;
  SolveWorker& operator=(const SolveWorker&) = delete;
  ~SolveWorker();  ///< cancels a running job and waits for it

  /// Starts `job`, first waiting for a previous one to return from on_done (the caller knows from
  /// on_done that it has finished). Call from one thread at a time, never from on_done, and not
  /// while holding a lock that on_done takes.
  void start(SolveJob job);
  bool running() const { return running_.load(); }
  /// The finished job's outcome, once; nullopt while running or when already taken.
  std::optional<SolveOutcome> take();

 private:
  void runJob(const SolveJob& job);

  std::function<void()> on_done_;
  std::atomic<bool> running_{false};
  std::atomic<bool> cancel_{false};
  std::mutex mutex_;
  std::optional<SolveOutcome> outcome_;
  std::thread thread_;
};

/// The job itself, on the calling thread (what the worker runs; also for tests and benchmarks).
/// Never throws: a dataset that cannot be read gives `error` and verdict kFailed.
SolveOutcome runSolve(const SolveJob& job);

}  // namespace pickcell::cell
