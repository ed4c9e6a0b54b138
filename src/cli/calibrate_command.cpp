// pickcell calibrate and pickcell verify.
#include <filesystem>
#include <set>

#include "cli/cli.hpp"
#include "cli/commands.hpp"
#include "cli/detections.hpp"
#include "calibration/calibration_file.hpp"
#include "calibration/dataset.hpp"
#include "calibration/pipeline.hpp"
#include "calibration/report.hpp"
#include "calibration/verify.hpp"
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
  err << "pickcell: error: only " << usable << " of " << total << " images show the target, but "
      << what << " needs at least " << needed
      << "; record more views (see the warnings above for the images left out)\n";
  return true;
}

void reportSolverFailure(const calibration::Result& result, std::ostream& err) {
  err << "pickcell: error: calibration failed (" << calibration::statusName(result.status) << ")";
  if (!result.message.empty()) err << ": " << result.message;
  err << "\n";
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

int printVerifyReport(calibration::VerifyReport& report, bool json, const Console& console) {
  calibration::finishReport(report);
  if (json) {
    console.out << calibration::report::toJson(calibration::report::verifyDocument(report));
  } else {
    console.out << calibration::report::verifyTable(report);
  }
  if (report.stats.count == 0) {
    console.err << "pickcell: error: no sample could be checked (see the reasons above)\n";
    return kExitNoResult;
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
                  const Console& console) {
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
  return printVerifyReport(report, json, console);
}

int verifyLeaveOneOut(const Dataset& dataset, IntrinsicsMode mode, bool json,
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
  for (std::size_t k = 0; k < samples.size(); ++k) {
    if (console.err_is_terminal) {
      console.err << "\rleave-one-out: calibration " << k + 1 << "/" << samples.size()
                  << std::flush;
    }
    std::vector<calibration::Sample> others;
    for (std::size_t j = 0; j < samples.size(); ++j) {
      if (j != k) others.push_back(samples[j]);
    }
    const calibration::Result result = calibration::calibrate(points, others, options);
    auto& out = report.samples[static_cast<std::size_t>(index[k])];
    if (result.status != calibration::Status::kSuccess) {
      out.reason = "calibration without this sample failed (" +
                   std::string(calibration::statusName(result.status)) + ")";
      continue;
    }
    checkSample(result.camera, points, run.detections[static_cast<std::size_t>(index[k])],
                dataset.mount, result.robot_T_camera, result.robot_T_target,
                vision::featureRadiusMm(dataset.target), out);
  }
  if (console.err_is_terminal) console.err << "\n";
  return printVerifyReport(report, json, console);
}

std::string onePositional(const std::string& command, const ParsedArgs& parsed,
                          const std::string& what) {
  if (parsed.positional.empty()) throw UsageError(command, "missing " + what);
  if (parsed.positional.size() > 1) {
    throw UsageError(command, "unexpected argument '" + parsed.positional[1] + "'");
  }
  return parsed.positional[0];
}

}  // namespace

int runCalibrate(const std::vector<std::string>& args, const Console& console) {
  const ParsedArgs parsed = parseArgs("calibrate", args, {"out", "intrinsics"}, {"json"});
  if (parsed.help) {
    console.out << calibrateUsage();
    return kExitOk;
  }
  const fs::path directory = onePositional("calibrate", parsed, "DATASET (a dataset directory)");
  const Dataset dataset = calibration::loadDataset(directory);
  const IntrinsicsMode mode =
      chooseIntrinsicsMode("calibrate", dataset, parsed.value("intrinsics"));
  const fs::path out_path =
      parsed.value("out") ? fs::path(*parsed.value("out")) : directory / "calibration.yaml";
  // Fail before the long part if the output cannot be written there.
  {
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

  // The detections go beside the calibration file; the dataset's default ones are reused too.
  const fs::path detections_file = calibration::detectionCachePath(out_path);
  const DetectionRun run = detectWithCache(
      dataset, dataset.camera ? cameraSize(*dataset.camera) : std::nullopt, "camera.yaml",
      {detections_file, datasetDetectionsFile(dataset)}, detections_file, console);
  listRejected(dataset, run, console.err);
  std::vector<int> index;
  const std::vector<calibration::Sample> samples = samplesFrom(dataset, run, &index);
  if (tooFew(samples.size(), dataset.entries.size(), kMinSamples, "calibration", console.err)) {
    return kExitNoResult;
  }

  const calibration::Options options = solverOptions(dataset, mode, run.size);
  const calibration::Result result =
      calibration::calibrate(vision::objectPoints(dataset.target), samples, options);
  if (result.status != calibration::Status::kSuccess) {
    reportSolverFailure(result, console.err);
    return kExitNoResult;
  }
  if (!result.message.empty()) console.err << "pickcell: note: " << result.message << "\n";

  const calibration::CalibrationRecord record = makeRecord(dataset, run, index, result, mode);
  calibration::writeCalibrationFile(out_path, record);
  if (parsed.flag("json")) {
    console.out << calibration::report::toJson(calibration::report::calibrationDocument(record));
  } else {
    console.out << calibration::report::calibrationSummary(record);
    console.out << "\nwritten to " << out_path.string() << "\n";
  }
  return kExitOk;
}

int runVerify(const std::vector<std::string>& args, const Console& console) {
  const ParsedArgs parsed =
      parseArgs("verify", args, {"calibration", "intrinsics"}, {"json", "leave-one-out"});
  if (parsed.help) {
    console.out << verifyUsage();
    return kExitOk;
  }
  const fs::path directory = onePositional("verify", parsed, "DATASET (a dataset directory)");
  const bool loo = parsed.flag("leave-one-out");
  const auto calibration_file = parsed.value("calibration");
  if (loo == calibration_file.has_value()) {
    throw UsageError("verify", loo ? "give --calibration FILE or --leave-one-out, not both"
                                   : "give --calibration FILE (or --leave-one-out)");
  }
  if (!loo && parsed.value("intrinsics")) {
    throw UsageError("verify",
                     "--intrinsics only goes with --leave-one-out (the calibration "
                     "file holds the intrinsics)");
  }
  const Dataset dataset = calibration::loadDataset(directory);
  if (loo) {
    const IntrinsicsMode mode = chooseIntrinsicsMode("verify", dataset, parsed.value("intrinsics"));
    return verifyLeaveOneOut(dataset, mode, parsed.flag("json"), console);
  }
  return verifyHoldout(dataset, *calibration_file, parsed.flag("json"), console);
}

}  // namespace pickcell::cli
