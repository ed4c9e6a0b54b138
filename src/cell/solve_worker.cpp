#include "cell/solve_worker.hpp"

#include <chrono>
#include <exception>

#include "calibration/dataset.hpp"

namespace pickcell::cell {

SolveOutcome runSolve(const SolveJob& job) {
  const auto start = std::chrono::steady_clock::now();
  SolveOutcome out;
  try {
    const calibration::Dataset dataset = calibration::loadDataset(job.dataset);
    out.solve = calibration::solveDataset(dataset, calibration::defaultIntrinsicsMode(dataset),
                                          job.threads, job.cancel);
    out.judgement = calibration::judge(out.solve.result, out.solve.samples, job.limits,
                                       job.box_min, job.box_max);
  } catch (const std::exception& e) {
    out.error = e.what();
    out.judgement = {};
    out.judgement.verdict = calibration::Verdict::kFailed;
    out.judgement.reason = out.error;
  }
  out.seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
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
