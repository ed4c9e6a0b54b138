#include "cell/solve_worker.hpp"

#include <chrono>
#include <exception>

#include "calibration/dataset.hpp"
#include "calibration/report_figures.hpp"
#include "calibration/report_html.hpp"
#include "io/atomic_file.hpp"

namespace pickcell::cell {
namespace {

double secondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

// The report of a successful solve; a failure to write it is reported, never thrown: the
// calibration itself is good.
void writeReport(const SolveJob& job, const calibration::Dataset& dataset, SolveOutcome& out) {
  const auto start = std::chrono::steady_clock::now();
  try {
    const calibration::figures::WorkspaceBox box{job.box_min, job.box_max,
                                                 "the configured workspace"};
    calibration::report_html::writeReport(
        job.report_directory,
        calibration::figures::buildReportData(dataset, out.solve, out.judgement, box));
    out.report_written = true;
  } catch (const std::exception& e) {
    out.report_error = e.what();
  }
  out.report_seconds = secondsSince(start);
}

}  // namespace

ReportDirectories reportDirectories(const std::filesystem::path& state_directory) {
  return {state_directory / "calibration-report", state_directory / "calibration-report.pending",
          state_directory / "calibration-report.previous"};
}

SolveOutcome runSolve(const SolveJob& job) {
  const auto start = std::chrono::steady_clock::now();
  SolveOutcome out;
  try {
    if (!job.report_directory.empty()) io::removeTree(job.report_directory);
    const calibration::Dataset dataset = calibration::loadDataset(job.dataset);
    out.solve = calibration::solveDataset(dataset, calibration::defaultIntrinsicsMode(dataset),
                                          job.threads, job.cancel);
    out.judgement = calibration::judge(out.solve.result, out.solve.samples, job.limits,
                                       job.box_min, job.box_max);
    if (out.solve.result.status == calibration::Status::kSuccess) {
      out.solve.record.provenance = calibration::provenanceNow(dataset);
      if (!job.report_directory.empty()) writeReport(job, dataset, out);
    }
  } catch (const std::exception& e) {
    out.error = e.what();
    out.judgement = {};
    out.judgement.verdict = calibration::Verdict::kFailed;
    out.judgement.reason = out.error;
  }
  out.seconds = secondsSince(start);
  return out;
}

SolveWorker::~SolveWorker() {
  cancel_.store(true);  // a daemon shutting down does not wait for the solve to end
  if (thread_.joinable()) thread_.join();
}

void SolveWorker::start(SolveJob job) {
  // Waits for the previous job, if any, to return from on_done.
  if (thread_.joinable()) thread_.join();
  running_.store(true);
  {
    const std::lock_guard lock(mutex_);
    outcome_.reset();
  }
  job.cancel = &cancel_;
  thread_ = std::thread([this, job = std::move(job)] { runJob(job); });
}

void SolveWorker::runJob(const SolveJob& job) {
  SolveOutcome outcome = runSolve(job);
  {
    const std::lock_guard lock(mutex_);
    outcome_ = std::move(outcome);
  }
  if (on_done_) on_done_();
  running_.store(false);
}

std::optional<SolveOutcome> SolveWorker::take() {
  const std::lock_guard lock(mutex_);
  std::optional<SolveOutcome> out = std::move(outcome_);
  outcome_.reset();
  return out;
}

}  // namespace pickcell::cell
