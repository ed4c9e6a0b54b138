// pickcell calibrate and pickcell verify.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <limits>
#include <mutex>
#include <set>
#include <thread>

#include "calibration/calibration_file.hpp"
#include "calibration/dataset.hpp"
#include "calibration/pipeline.hpp"
#include "calibration/report.hpp"
#include "calibration/report_figures.hpp"
#include "calibration/report_html.hpp"
#include "calibration/verdict.hpp"
#include "calibration/verify.hpp"
#include "cli/cli.hpp"
#include "cli/commands.hpp"
#include "cli/detections.hpp"
#include "io/count_text.hpp"
#include "io/errors.hpp"
#include "vision/pnp.hpp"

namespace pickcell::cli {
namespace {

namespace fs = std::filesystem;
using calibration::cameraSize;
using calibration::Dataset;
using calibration::DetectionRun;
using calibration::failureText;
using calibration::IntrinsicsMode;
using calibration::makeRecord;
using calibration::samplesFrom;
using calibration::solverOptions;

// The solver needs at least this many detected views.
constexpr std::size_t kMinSamples = calibration::kMinSolveSamples;

std::string fixed(double value, int decimals) {
  char text[64];
  std::snprintf(text, sizeof text, "%.*f", decimals, value);
  return text;
}

IntrinsicsMode chooseIntrinsicsMode(const std::string& command, const Dataset& dataset,
                                    const std::optional<std::string>& requested) {
  if (!requested) return calibration::defaultIntrinsicsMode(dataset);
  const auto mode = calibration::parseIntrinsicsMode(*requested);
  if (!mode) {
    throw UsageError(command,
                     "--intrinsics is '" + *requested + "', expected fixed, refine or estimate");
  }
  if (*mode != IntrinsicsMode::kEstimate && !dataset.camera) {
    throw UsageError(command, "--intrinsics " + *requested + " needs " +
                                  (dataset.directory / "camera.yaml").string() +
                                  "; without it use --intrinsics estimate");
  }
  // Before the long part: nominal intrinsics cannot be held fixed.
  calibration::checkIntrinsicsMode(dataset, *mode);
  return *mode;
}

// Detection failures are not errors: the images are left out, and listed.
void listRejected(const Dataset& dataset, const DetectionRun& run, std::ostream& err) {
  for (std::size_t i = 0; i < run.detections.size(); ++i) {
    if (run.detections[i].found) continue;
    const auto& entry = dataset.entries[i];
    err << "pickcell: warning: " << dataset.poses_file << ":" << entry.line << ": "
        << entry.image_text << ": left out: " << failureText(run.detections[i]) << "\n";
  }
}

bool tooFew(std::size_t usable, std::size_t total, std::size_t needed, const std::string& what,
            std::ostream& err) {
  if (usable >= needed) return false;
  err << "pickcell: error: only " << usable << " of " << io::countText(total, "image")
      << (usable == 1 ? " shows" : " show") << " the target, but " << what << " needs at least "
      << needed << "; record more views (see the warnings above for the images left out)\n";
  return true;
}

void reportSolverFailure(const Dataset& dataset, const calibration::Result& result,
                         std::ostream& err) {
  err << "pickcell: error: calibration failed (" << calibration::statusName(result.status) << ")";
  if (!result.message.empty()) err << ": " << result.message;
  err << "\n";
  // The solver sees samples only; which file and key to look at is known here.
  if (const std::string hint = calibration::solverFailureHint(dataset, result.status);
      !hint.empty()) {
    err << "pickcell: hint: " << hint << "\n";
  }
}

// Fills one checked sample from a detection and a calibration.
void checkSample(const vision::CameraIntrinsics& camera,
                 const std::vector<Eigen::Vector3d>& object_points,
                 const vision::Detection& detection, calibration::Mount mount,
                 const geometry::Transform& robot_T_camera,
                 const geometry::Transform& robot_T_target, double circle_radius_mm,
                 calibration::VerifiedSample& out) {
  const vision::PnpResult pnp =
      vision::estimatePose(camera, object_points, detection, circle_radius_mm);
  if (!pnp.ok) {
    out.reason = "pose from the image failed: " + pnp.failure;
    return;
  }
  out.ok = true;
  out.pnp_rms_px = pnp.rms_px;
  out.predicted =
      calibration::predictBaseTFlange(mount, robot_T_camera, robot_T_target, pnp.camera_T_target);
  out.error = calibration::poseError(out.recorded, out.predicted);
}

// --max-position-mm / --max-rotation-deg: a limit on the max |error| row of the report.
struct Limits {
  std::optional<double> position_mm;
  std::optional<double> rotation_deg;
  bool any() const { return position_mm || rotation_deg; }
};

Limits limitsOf(const ParsedArgs& parsed) {
  const double huge = std::numeric_limits<double>::max();
  return {parsed.number("max-position-mm", 0, huge, "a distance in mm >= 0"),
          parsed.number("max-rotation-deg", 0, huge, "an angle in deg >= 0")};
}

// The limits exceeded by `stats`, one message each (empty: within them).
std::vector<std::string> exceededLimits(const calibration::ErrorStats& stats,
                                        const Limits& limits) {
  std::vector<std::string> failed;
  const auto check = [&](const std::optional<double>& limit, double value, const char* what,
                         const char* option, const char* unit) {
    if (!limit || value <= *limit) return;
    failed.push_back(std::string(what) + " " + fixed(value, 4) + " " + unit + " exceeds " + option +
                     " " + fixed(*limit, 4));
  };
  check(limits.position_mm, stats.max_abs.position_mm, "max |position error|", "--max-position-mm",
        "mm");
  check(limits.rotation_deg, stats.max_abs.rotation_deg, "max |rotation angle|",
        "--max-rotation-deg", "deg");
  return failed;
}

// What verify says about the calibration file it checks: when, by which pickcell, on which
// host, from which dataset (unknown for files written before these were recorded).
io::Document provenanceValue(const calibration::Provenance& p) {
  const auto text = [](const std::string& v) {
    return v.empty() ? io::Document() : io::Document(v);
  };
  return {{"created", text(p.created)},
          {"pickcell_version", text(p.pickcell_version)},
          {"host", text(p.host)},
          {"dataset_hash", text(p.dataset_hash)}};
}

int printVerifyReport(calibration::VerifyReport& report, bool json, const Limits& limits,
                      const Console& console,
                      const std::optional<calibration::Provenance>& provenance = std::nullopt) {
  calibration::finishReport(report);
  const bool checked = report.stats.count > 0;
  const std::vector<std::string> failed =
      checked ? exceededLimits(report.stats, limits) : std::vector<std::string>{};
  if (json) {
    io::Document doc = calibration::report::verifyDocument(report);
    if (limits.any()) {
      doc["limits"] = {
          {"max_position_mm", limits.position_mm ? io::Document(*limits.position_mm) : nullptr},
          {"max_rotation_deg", limits.rotation_deg ? io::Document(*limits.rotation_deg) : nullptr},
          {"passed", checked && failed.empty()}};
    }
    if (provenance) doc["calibration_provenance"] = provenanceValue(*provenance);
    console.out << calibration::report::toJson(doc);
  } else {
    if (provenance) {
      console.out << "Calibration " << report.calibration << ": "
                  << calibration::provenanceText(*provenance) << "\n\n";
    }
    console.out << calibration::report::verifyTable(report);
  }
  if (!checked) {
    console.err << "pickcell: error: no sample could be checked (see the reasons above)\n";
    return kExitNoResult;
  }
  for (const std::string& f : failed) {
    console.err << "pickcell: error: accuracy check failed: " << f << " (over "
                << io::countText(static_cast<std::size_t>(report.stats.count), "sample") << ")\n";
  }
  if (!failed.empty()) return kExitNoResult;
  if (limits.any() && !console.quiet) {
    console.err << "pickcell: note: within the limits over " << report.stats.count
                << " samples: max |position error| " << fixed(report.stats.max_abs.position_mm, 4)
                << " mm, max |rotation angle| " << fixed(report.stats.max_abs.rotation_deg, 4)
                << " deg\n";
  }
  return kExitOk;
}

std::vector<calibration::VerifiedSample> blankSamples(const Dataset& dataset,
                                                      const DetectionRun& run) {
  std::vector<calibration::VerifiedSample> samples(dataset.entries.size());
  for (std::size_t i = 0; i < samples.size(); ++i) {
    samples[i].image = dataset.entries[i].image_text;
    samples[i].recorded = dataset.entries[i].base_T_flange;
    if (!run.detections[i].found) samples[i].reason = failureText(run.detections[i]);
  }
  return samples;
}

int verifyHoldout(const Dataset& dataset, const std::string& calibration_path, bool json,
                  const Limits& limits, const Console& console) {
  const calibration::CalibrationRecord cal = calibration::readCalibrationFile(calibration_path);
  if (cal.mount != dataset.mount) {
    throw InputError((dataset.directory / "dataset.yaml").string(), 0, "mount",
                     "is " + std::string(calibration::mountName(dataset.mount)) +
                         " (eye_to_hand without dataset.yaml), but " + calibration_path +
                         " is an " + std::string(calibration::mountName(cal.mount)) +
                         " calibration");
  }
  const DetectionRun run = detectWithCache(
      dataset, cameraSize(cal.camera), "the camera in " + calibration_path,
      {calibration::detectionCachePath(calibration_path), datasetDetectionsFile(dataset)},
      datasetDetectionsFile(dataset), console);
  listRejected(dataset, run, console.err);

  // A check on the calibration's own samples says little: warn.
  std::error_code ec;
  const fs::path here = fs::weakly_canonical(fs::absolute(dataset.directory), ec);
  if (!ec && here.string() == cal.dataset) {
    std::set<std::string> used;
    for (const auto& s : cal.samples) {
      if (s.status == calibration::SampleStatus::kUsed) used.insert(s.image);
    }
    int overlap = 0;
    for (const auto& e : dataset.entries) overlap += used.count(e.image_text) ? 1 : 0;
    if (overlap > 0) {
      console.err << "pickcell: warning: " << overlap << " of these samples were used to compute "
                  << calibration_path
                  << "; the check is optimistic (use held-out samples or --leave-one-out)\n";
    }
  }

  calibration::VerifyReport report;
  report.mode = "holdout";
  report.calibration = calibration_path;
  report.mount = cal.mount;
  report.samples = blankSamples(dataset, run);
  const auto points = vision::objectPoints(dataset.target);
  for (std::size_t i = 0; i < report.samples.size(); ++i) {
    if (!run.detections[i].found) continue;
    checkSample(cal.camera, points, run.detections[i], cal.mount, cal.robot_T_camera,
                cal.robot_T_target, vision::featureRadiusMm(dataset.target), report.samples[i]);
  }
  return printVerifyReport(report, json, limits, console, cal.provenance);
}

// What the leave-one-out folds share (all read-only while they run).
struct Folds {
  const std::vector<Eigen::Vector3d>& points;
  const std::vector<calibration::Sample>& samples;
  const std::vector<int>& index;  ///< samples[k] is dataset row index[k]
  const calibration::DetectionRun& run;
  const Dataset& dataset;
  calibration::Options options;
};

// Fold k: calibrates without sample k and checks the result on it.
void runFold(const Folds& f, std::size_t k, calibration::VerifiedSample& out) {
  std::vector<calibration::Sample> others;
  for (std::size_t j = 0; j < f.samples.size(); ++j) {
    if (j != k) others.push_back(f.samples[j]);
  }
  const calibration::Result result = calibration::calibrate(f.points, others, f.options);
  if (result.status != calibration::Status::kSuccess) {
    out.reason = "calibration without this sample failed (" +
                 std::string(calibration::statusName(result.status)) + ")";
    return;
  }
  checkSample(result.camera, f.points, f.run.detections[static_cast<std::size_t>(f.index[k])],
              f.dataset.mount, result.robot_T_camera, result.robot_T_target,
              vision::featureRadiusMm(f.dataset.target), out);
}

// The folds side by side, one per core, each solve on one thread: a problem one sample short of
// the whole keeps one core busy, not two. Each fold writes only its own sample's entry. The
// first exception of a fold stops the others and is rethrown here.
void runFolds(Folds folds, calibration::VerifyReport& report, const Console& console) {
  folds.options.threads = 1;
  const std::size_t count = folds.samples.size();
  std::atomic<std::size_t> next{0};
  std::atomic<std::size_t> done{0};
  std::mutex mutex;  // the progress line and `failure`
  std::exception_ptr failure;
  const auto work = [&] {
    try {
      for (std::size_t k = next++; k < count; k = next++) {
        runFold(folds, k, report.samples[static_cast<std::size_t>(folds.index[k])]);
        const std::size_t finished = ++done;
        if (!console.err_is_terminal) continue;
        const std::lock_guard lock(mutex);
        console.err << "\rleave-one-out: calibration " << finished << "/" << count << std::flush;
      }
    } catch (...) {
      const std::lock_guard lock(mutex);
      if (!failure) failure = std::current_exception();
      next = count;
    }
  };
  const std::size_t workers =
      std::clamp<std::size_t>(std::thread::hardware_concurrency(), 1, count);
  std::vector<std::thread> pool;
  for (std::size_t w = 1; w < workers; ++w) pool.emplace_back(work);
  work();
  for (std::thread& t : pool) t.join();
  if (failure) std::rethrow_exception(failure);
}

int verifyLeaveOneOut(const Dataset& dataset, IntrinsicsMode mode, bool json, const Limits& limits,
                      const Console& console) {
  const DetectionRun run = detectWithCache(
      dataset, dataset.camera ? cameraSize(*dataset.camera) : std::nullopt, "camera.yaml",
      {datasetDetectionsFile(dataset)}, datasetDetectionsFile(dataset), console);
  listRejected(dataset, run, console.err);
  std::vector<int> index;
  const std::vector<calibration::Sample> samples = samplesFrom(dataset, run, &index);
  if (tooFew(samples.size(), dataset.entries.size(), kMinSamples + 1, "leave-one-out",
             console.err)) {
    return kExitNoResult;
  }
  const calibration::Options options = solverOptions(dataset, mode, run.size);
  const auto points = vision::objectPoints(dataset.target);

  calibration::VerifyReport report;
  report.mode = "leave_one_out";
  report.mount = dataset.mount;
  report.samples = blankSamples(dataset, run);
  runFolds({points, samples, index, run, dataset, options}, report, console);
  if (console.err_is_terminal) console.err << "\n";
  return printVerifyReport(report, json, limits, console);
}

std::string onePositional(const ParsedArgs& parsed, const std::string& what) {
  if (parsed.positional.empty()) throw UsageError(parsed.command, "missing " + what);
  if (parsed.positional.size() > 1) {
    throw UsageError(parsed.command, "unexpected argument '" + parsed.positional[1] + "'");
  }
  return parsed.positional[0];
}

// The output file's directory must exist: fail before the long part.
void checkWritable(const fs::path& out_path) {
  const fs::path dir = out_path.has_parent_path() ? out_path.parent_path() : fs::path(".");
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    throw InputError(out_path.string(), 0, "",
                     "cannot be written: directory '" + dir.string() + "' does not exist");
  }
  if (fs::is_directory(out_path, ec)) {
    throw InputError(out_path.string(), 0, "", "cannot be written: it is a directory");
  }
}

// calibrate --quiet: the result in one line.
std::string resultLine(const calibration::CalibrationRecord& r, const fs::path& out_path) {
  std::string line = "calibrated: " + std::to_string(r.used) + " of " +
                     io::countText(static_cast<std::size_t>(r.total), "image") + " used (" +
                     io::countText(static_cast<std::size_t>(r.outliers), "outlier") +
                     "), reprojection " + fixed(r.rms_px, 3) + " px RMS";
  if (r.camera_sigma_mm > 0 || r.camera_sigma_deg > 0) {
    line += ", " + std::string(calibration::cameraKey(r.mount)) + " 1-sigma " +
            fixed(r.camera_sigma_mm, 3) + " mm, " + fixed(r.camera_sigma_deg, 4) + " deg";
  }
  return line + "; written to " + out_path.string() + "\n";
}

// calibrate's output: --json, --quiet's one line, or the summary with the provenance.
void printCalibration(const calibration::CalibrationRecord& record, const fs::path& out_path,
                      bool json, const Console& console) {
  if (json) {
    console.out << calibration::report::toJson(calibration::calibrationFileDocument(record));
  } else if (console.quiet) {
    console.out << resultLine(record, out_path);
  } else {
    console.out << calibration::report::calibrationSummary(record);
    console.out << "\n  " << calibration::provenanceText(record.provenance) << "\n";
    console.out << "\nwritten to " << out_path.string() << "\n";
  }
}

std::uintmax_t directoryBytes(const fs::path& directory) {
  std::uintmax_t bytes = 0;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(directory, ec)) {
    if (entry.is_regular_file(ec)) bytes += entry.file_size(ec);
  }
  return bytes;
}

// --report DIR: the figures for the solve just written to `out_path`. A failure is reported
// here (the calibration file is written already, and the message says so): false.
bool writeCalibrationReport(const fs::path& report_dir, const Dataset& dataset,
                            const calibration::DatasetSolve& solve, const fs::path& out_path,
                            const Console& console) {
  const auto start = std::chrono::steady_clock::now();
  const auto box = calibration::figures::boardBox(solve.result, solve.samples,
                                                  vision::objectPoints(dataset.target));
  const Eigen::Vector3d box_min = box ? box->min : Eigen::Vector3d::Zero();
  const Eigen::Vector3d box_max = box ? box->max : Eigen::Vector3d::Zero();
  const calibration::Judgement judgement =
      calibration::judge(solve.result, solve.samples, {}, box_min, box_max);
  try {
    calibration::report_html::writeReport(
        report_dir, calibration::figures::buildReportData(dataset, solve, judgement, box));
  } catch (const InputError& e) {
    console.err << "pickcell: error: " << e.what() << " (the calibration was written to "
                << out_path.string() << "; only the report is missing)\n";
    return false;
  }
  if (!console.quiet) {
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    console.err << "pickcell: note: report written to " << report_dir.string() << " ("
                << fixed(static_cast<double>(directoryBytes(report_dir)) / 1024.0, 0) << " kB in "
                << fixed(seconds, 2) << " s; open " << (report_dir / "index.html").string()
                << ")\n";
  }
  return true;
}

}  // namespace

int runCalibrate(const ParsedArgs& parsed, const Console& loud_console) {
  const Console console{loud_console.out, loud_console.err,
                        loud_console.err_is_terminal && !parsed.flag("quiet"),
                        loud_console.quiet || parsed.flag("quiet")};
  const fs::path directory = onePositional(parsed, "DATASET (a dataset directory)");
  const Dataset dataset = calibration::loadDataset(directory);
  calibration::DatasetSolve solve;
  solve.mode = chooseIntrinsicsMode(parsed.command, dataset, parsed.value("intrinsics"));
  const fs::path out_path =
      parsed.value("out") ? fs::path(*parsed.value("out")) : directory / "calibration.yaml";
  checkWritable(out_path);
  const std::optional<fs::path> report_dir = parsed.value("report");
  if (report_dir) calibration::report_html::checkReportTarget(*report_dir);

  // The detections go beside the calibration file; the dataset's default ones are reused too.
  const fs::path detections_file = calibration::detectionCachePath(out_path);
  solve.run = detectWithCache(dataset, dataset.camera ? cameraSize(*dataset.camera) : std::nullopt,
                              "camera.yaml", {detections_file, datasetDetectionsFile(dataset)},
                              detections_file, console);
  listRejected(dataset, solve.run, console.err);
  solve.samples = samplesFrom(dataset, solve.run, &solve.index);
  if (tooFew(solve.samples.size(), dataset.entries.size(), kMinSamples, "calibration",
             console.err)) {
    return kExitNoResult;
  }

  solve.options = solverOptions(dataset, solve.mode, solve.run.size);
  solve.result =
      calibration::calibrate(vision::objectPoints(dataset.target), solve.samples, solve.options);
  if (solve.result.status != calibration::Status::kSuccess) {
    reportSolverFailure(dataset, solve.result, console.err);
    return kExitNoResult;
  }
  if (!solve.result.message.empty() && !console.quiet) {
    console.err << "pickcell: note: " << solve.result.message << "\n";
  }

  solve.record = makeRecord(dataset, solve.run, solve.index, solve.result, solve.mode);
  solve.record.provenance = calibration::provenanceNow(dataset);
  // Warnings are not chatter: --quiet prints them too.
  for (const std::string& warning : calibration::solveWarnings(dataset, solve.record)) {
    console.err << "pickcell: warning: " << warning << "\n";
  }
  calibration::writeCalibrationFile(out_path, solve.record);
  if (report_dir && !writeCalibrationReport(*report_dir, dataset, solve, out_path, console)) {
    return kExitBadInput;
  }
  printCalibration(solve.record, out_path, parsed.flag("json"), console);
  return kExitOk;
}

int runVerify(const ParsedArgs& parsed, const Console& console) {
  const fs::path directory = onePositional(parsed, "DATASET (a dataset directory)");
  const bool loo = parsed.flag("leave-one-out");
  const auto calibration_file = parsed.value("calibration");
  if (loo == calibration_file.has_value()) {
    throw UsageError(parsed.command, loo ? "give --calibration FILE or --leave-one-out, not both"
                                         : "give --calibration FILE (or --leave-one-out)");
  }
  if (!loo && parsed.value("intrinsics")) {
    throw UsageError(parsed.command,
                     "--intrinsics only goes with --leave-one-out (the calibration "
                     "file holds the intrinsics)");
  }
  const Limits limits = limitsOf(parsed);
  const Dataset dataset = calibration::loadDataset(directory);
  if (loo) {
    const IntrinsicsMode mode =
        chooseIntrinsicsMode(parsed.command, dataset, parsed.value("intrinsics"));
    return verifyLeaveOneOut(dataset, mode, parsed.flag("json"), limits, console);
  }
  return verifyHoldout(dataset, *calibration_file, parsed.flag("json"), limits, console);
}

}  // namespace pickcell::cli
