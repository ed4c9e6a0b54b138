#include "service/sim_commissioning.hpp"

#include <yaml-cpp/yaml.h>

#include <array>
#include <filesystem>
#include <map>
#include <thread>

#include "calibration/calibration_file.hpp"
#include "calibration/verdict.hpp"
#include "cell/state_store.hpp"
#include "io/errors.hpp"
#include "io/yaml_read.hpp"
#include "service/daemon_config.hpp"

namespace pickcell::service {
namespace {

namespace fs = std::filesystem;
namespace reg = cell::reg;
using Clock = std::chrono::steady_clock;
using cell::Command;
using cell::ResultCode;

constexpr std::uint16_t kNoPose = 0xFFFF;  // next_pose_index: no suggestion
constexpr std::uint16_t kNoVerdict = 0xFFFF;
constexpr std::ptrdiff_t kPoseWords = std::ptrdiff_t{2} * reg::kPoseValues;  // robot_*, next_pose_*
constexpr auto kSolvePoll = std::chrono::milliseconds(100);

// What the tool knows of the simulated cell from its configuration.
struct SimCell {
  DaemonConfig config;  ///< as the daemon reads it (the state directory applied)
  /// camera.sim.base_T_camera: where the camera really is.
  geometry::Transform base_T_camera = geometry::Transform::Identity();
  /// camera.sim.flange_target: where the board really is.
  geometry::Transform flange_T_target = geometry::Transform::Identity();
  std::uint16_t job = 1;
  /// The job's true grasp: as configured.
  geometry::Transform work_T_flange = geometry::Transform::Identity();
  std::vector<geometry::Transform> truth;  ///< the job's true setpoint per work pose
  int captures = 0;
};

// A robot pose as written to robot_*: the cell's words, and its values for printing.
struct RobotPose {
  std::vector<std::uint16_t> words;
  std::vector<double> values;
};

struct Program {
  PlcLink& link;
  const SimPlcOptions& options;
  const SimCell& cell;
  std::ostream& out;
  std::vector<RobotPose> captured;  ///< the recorded samples' poses, in order
};

// The cell as configured, without what its state directory overrides: in the simulated cell the
// configured grasps are the true ones, while a grasp an earlier run taught is an estimate.
DaemonConfig configuredCell(const fs::path& file) {
  YAML::Node root = io::yaml_read::loadFile(file.string(), "the pickcelld configuration (YAML)");
  // No directory can exist below the configuration *file*, so no state is read from it.
  root["state_directory"] = (file / "no-state").string();
  return parseDaemonConfig(root, file.string(), file.parent_path());
}

// Throws pickcell::InputError when the configuration is not a simulated cell that can be
// commissioned from the PLC.
SimCell loadSimCell(const SimPlcOptions& options) {
  const fs::path file = fs::absolute(options.config).lexically_normal();
  SimCell sim;
  sim.config = loadDaemonConfig(file);
  const DaemonConfig& c = sim.config;
  if (!c.sim_base_T_camera || !c.camera.sim.flange_target) {
    throw InputError(file.string(), 0, "camera.sim",
                     "--commission needs the simulated robot: camera.sim.base_T_camera and "
                     "camera.sim.flange_target (the board on the flange)");
  }
  if (!c.commissioning || !c.commissioning->plan) {
    throw InputError(file.string(), 0, "commissioning.plan",
                     "--commission follows the daemon's suggested poses: configure a plan");
  }
  sim.base_T_camera = *c.sim_base_T_camera;
  sim.flange_T_target = c.camera.sim.flange_target->flange_T_target;
  sim.job = static_cast<std::uint16_t>(options.job.value_or(c.jobs.front().id));
  const DaemonConfig configured = configuredCell(file);
  sim.truth = simulatedSetpoints(configured, sim.job);
  if (sim.truth.empty()) {
    throw InputError(file.string(), 0, "jobs",
                     "job " + std::to_string(sim.job) + " is not configured");
  }
  for (const cell::Job& job : configured.jobs) {
    if (job.id == sim.job) sim.work_T_flange = job.work_T_flange;
  }
  sim.captures = options.captures.value_or(c.commissioning->plan->count);
  return sim;
}

// The commissioning block (300..332) in one FC03: one consistent snapshot.
std::vector<std::uint16_t> readBlock(PlcLink& link) {
  return link.read(reg::kCommissionBase, reg::kCommissionEnd - reg::kCommissionBase,
                   "commissioning block");
}
std::uint16_t word(const std::vector<std::uint16_t>& block, std::uint16_t address) {
  return block.at(static_cast<std::size_t>(address - reg::kCommissionBase));
}
double real(PlcLink& link, const std::vector<std::uint16_t>& block, std::uint16_t address,
            const std::string& unit) {
  return link.real(block, static_cast<std::size_t>(address - reg::kCommissionBase), unit);
}

std::string answerText(const PlcAnswer& answer) {
  return std::string(cell::resultCodeName(answer.code)) + " (" +
         std::to_string(static_cast<int>(answer.code)) + "), " + fixed(answer.latency_ms, 0) +
         " ms";
}

std::string transformText(const geometry::Transform& a_T_b) {
  const geometry::XyzRpy p = geometry::toXyzMmRpyDeg(a_T_b);
  return "x " + fixed(p.x_mm, 3) + " y " + fixed(p.y_mm, 3) + " z " + fixed(p.z_mm, 3) + " roll " +
         fixed(p.roll_deg, 4) + " pitch " + fixed(p.pitch_deg, 4) + " yaw " + fixed(p.yaw_deg, 4);
}

std::string differenceText(const geometry::Transform& a, const geometry::Transform& b) {
  return fixed(geometry::translationDistance(a, b), 4) + " mm, " +
         fixed(geometry::rotationAngleDeg(a, b), 4) + " deg";
}

// Requests that need no robot pose still write one (the whole request in one FC16).
PlcAnswer command(Program& p, Command command, std::uint16_t job = 0) {
  return p.link.request(command, job, homePose());
}

bool clearSamples(Program& p) {
  const PlcAnswer answer = command(p, Command::kClearSamples);
  const std::vector<std::uint16_t> block = readBlock(p.link);
  p.out << "clear_samples: " << answerText(answer) << ", calib_sample_count "
        << word(block, reg::kSampleCount) << "\n";
  return answer.code == ResultCode::kSuccess;
}

// One capture at the suggested pose. 1 recorded, 0 skipped (the board was not found whole or
// not well there: the daemon suggests another pose from now on), -1 failed.
int captureAt(Program& p, std::uint16_t index, RobotPose pose) {
  const PlcAnswer answer = p.link.request(Command::kCaptureSample, 0, pose.words);
  const std::string head = "capture " + std::to_string(p.captured.size() + 1) + "/" +
                           std::to_string(p.cell.captures) + " plan pose " + std::to_string(index) +
                           " (" + poseText(pose.values, p.link.format()) +
                           "): " + answerText(answer);
  if (answer.code == ResultCode::kSuccess) {
    p.captured.push_back(std::move(pose));
    p.out << head << ", sample " << p.captured.size() << ", view rms " << fixed(answer.rms_px, 3)
          << " px\n";
    return 1;
  }
  const bool skip =
      answer.code == ResultCode::kTargetNotFound || answer.code == ResultCode::kPoorDetection;
  p.out << head << (skip ? ", skipped: the daemon suggests another pose" : "") << "\n";
  return skip ? 0 : -1;
}

// Follows next_pose_* until `captures` samples are recorded or no pose is suggested.
bool captureSamples(Program& p) {
  int skipped = 0;
  std::optional<std::uint16_t> failed_index;
  while (static_cast<int>(p.captured.size()) < p.cell.captures) {
    const std::vector<std::uint16_t> block = readBlock(p.link);
    const std::uint16_t index = word(block, reg::kNextPoseIndex);
    if (index == kNoPose) {
      p.out << "capture: no further pose suggested (next_pose_index 65535)\n";
      break;
    }
    if (failed_index == index) {  // a daemon that does not move on would loop for ever
      p.out << "capture: plan pose " << index << " is suggested again after it failed\n";
      return false;
    }
    const std::size_t at = static_cast<std::size_t>(reg::kNextPose - reg::kCommissionBase);
    const auto first = block.begin() + static_cast<std::ptrdiff_t>(at);
    RobotPose pose{{first, first + kPoseWords}, p.link.poseValues(block, at)};
    const int outcome = captureAt(p, index, std::move(pose));
    if (outcome < 0) return false;
    failed_index = outcome == 0 ? std::optional(index) : std::nullopt;
    skipped += outcome == 0 ? 1 : 0;
  }
  const std::vector<std::uint16_t> block = readBlock(p.link);
  p.out << "captures: " << p.captured.size() << " recorded, " << skipped
        << " skipped; calib_sample_count " << word(block, reg::kSampleCount) << "\n";
  return !p.captured.empty();
}

std::string verdictText(std::uint16_t code) {
  if (code == kNoVerdict) return "none";
  return std::string(calibration::verdictName(static_cast<calibration::Verdict>(code)));
}

// solve, then solve_state until done. A done left by an earlier solve must not count: the
// result is this solve's once solve_count has moved on. The verdict code, nullopt on failure.
std::optional<std::uint16_t> solve(Program& p) {
  const std::uint16_t count_before = word(readBlock(p.link), reg::kSolveCount);
  const auto start = Clock::now();
  const PlcAnswer answer = command(p, Command::kSolve);
  p.out << "solve: " << answerText(answer) << ", on " << p.captured.size() << " samples\n";
  if (answer.code != ResultCode::kSuccess) return std::nullopt;
  std::vector<std::uint16_t> block;
  for (;;) {
    block = readBlock(p.link);
    if (word(block, reg::kSolveState) == static_cast<std::uint16_t>(cell::SolveState::kDone) &&
        word(block, reg::kSolveCount) != count_before) {
      break;
    }
    if (Clock::now() - start > std::chrono::seconds(p.options.solve_timeout_s)) {
      p.out << "solve: not done in " << p.options.solve_timeout_s << " s\n";
      return std::nullopt;
    }
    std::this_thread::sleep_for(kSolvePoll);
  }
  const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
  const std::uint16_t verdict = word(block, reg::kCalibVerdict);
  p.out << "solve done in " << fixed(seconds, 1) << " s: verdict " << verdictText(verdict)
        << ", calib_rms_px " << fixed(real(p.link, block, reg::kCalibRms, "px"), 3)
        << ", calib_sigma_mm " << fixed(real(p.link, block, reg::kCalibSigmaMm, "mm"), 4)
        << ", calib_sigma_deg " << fixed(real(p.link, block, reg::kCalibSigmaDeg, "deg"), 5)
        << ", calib_predicted_error_mm "
        << fixed(real(p.link, block, reg::kCalibPredictedError, "mm"), 4) << ", "
        << word(block, reg::kCalibSamplesUsed) << " used, " << word(block, reg::kCalibOutliers)
        << " outliers\n";
  return verdict;
}

// Only an ok verdict is accepted: overriding is for a person who has looked, not for a program.
bool accept(Program& p, std::uint16_t verdict) {
  const auto advice = [&] {
    return std::string(calibration::verdictAdvice(static_cast<calibration::Verdict>(verdict)));
  };
  if (verdict != static_cast<std::uint16_t>(calibration::Verdict::kOk)) {
    p.out << "accept: not sent, the verdict is " << verdictText(verdict) << ": " << advice()
          << "\n";
    return false;
  }
  const PlcAnswer answer = command(p, Command::kAccept);
  const std::vector<std::uint16_t> block = readBlock(p.link);
  p.out << "accept: " << answerText(answer) << ", calibration_source "
        << word(block, reg::kCalibrationSource) << "\n";
  if (answer.code == ResultCode::kVerdictNotOk) p.out << "  " << advice() << "\n";
  return answer.code == ResultCode::kSuccess;
}

// check_pose at the first, a middle and the last captured pose (fewer with fewer samples).
bool checkPoses(Program& p) {
  const std::size_t n = p.captured.size();
  bool good = true;
  std::optional<std::size_t> last;
  for (const std::size_t i : std::array<std::size_t, 3>{0, n / 2, n - 1}) {
    if (last == i) continue;  // fewer than 3 samples
    last = i;
    const PlcAnswer answer = p.link.request(Command::kCheckPose, 0, p.captured[i].words);
    const std::vector<std::uint16_t> block = readBlock(p.link);
    p.out << "check_pose at sample " << i + 1 << ": " << answerText(answer);
    if (answer.code != ResultCode::kSuccess) {
      p.out << "\n";
      good = false;
      continue;
    }
    const bool drift = word(block, reg::kDriftWarning) != 0;
    p.out << ", check_error_mm " << fixed(real(p.link, block, reg::kCheckErrorMm, "mm"), 4)
          << ", check_error_deg " << fixed(real(p.link, block, reg::kCheckErrorDeg, "deg"), 4)
          << ", drift_warning " << (drift ? 1 : 0) << (drift ? "  <-- drift" : "") << "\n";
    good = good && !drift;
  }
  return good;
}

std::size_t nearestTruth(const std::vector<geometry::Transform>& truth,
                         const geometry::Transform& base_T_flange) {
  std::size_t best = 0;
  for (std::size_t i = 1; i < truth.size(); ++i) {
    if (geometry::translationDistance(truth[i], base_T_flange) <
        geometry::translationDistance(truth[best], base_T_flange)) {
      best = i;
    }
  }
  return best;
}

// Which work pose the next work frame shows. The sim camera shows camera.sim.base_T_targets in
// turn, one per work frame; capture_sample and check_pose render flange frames, which leave the
// turn alone, but the daemon's start probe, a camera-fault probe, every pick and teach_grasp
// take one. Instead of counting those, one pick tells: its setpoint is nearest the truth of the
// pose it saw, and the next work frame shows the pose after it.
std::optional<std::size_t> nextWorkPose(Program& p) {
  const PlcAnswer answer = command(p, Command::kLocateAndPick, p.cell.job);
  p.out << "locate_and_pick job " << p.cell.job
        << " (which work pose is next?): " << answerText(answer);
  const std::optional<geometry::Transform> base_T_flange =
      answer.code == ResultCode::kSuccess
          ? poseOf(p.link.poseValues(answer.result, reg::kSetpoint - reg::kResultBase),
                   p.link.format())
          : std::nullopt;
  if (!base_T_flange) {
    p.out << "\n";
    return std::nullopt;
  }
  const std::size_t seen = nearestTruth(p.cell.truth, *base_T_flange);
  const std::size_t next = (seen + 1) % p.cell.truth.size();
  p.out << ", saw sim pose " << seen << " (" << differenceText(p.cell.truth[seen], *base_T_flange)
        << " from its truth); next is sim pose " << next << "\n";
  return next;
}

// teach_grasp with the robot at the job's true grasp for the next work frame; the grasp the
// daemon saved must then be the configured (true) work_T_flange, up to the calibration's error.
bool teachGrasp(Program& p) {
  const std::optional<std::size_t> next = nextWorkPose(p);
  if (!next) return false;
  const geometry::Transform& base_T_flange = p.cell.truth[*next];
  const PlcAnswer answer = p.link.request(Command::kTeachGrasp, p.cell.job, base_T_flange);
  p.out << "teach_grasp job " << p.cell.job << " at sim pose " << *next << " ("
        << transformText(base_T_flange) << "): " << answerText(answer) << "\n";
  if (answer.code != ResultCode::kSuccess) return false;
  const std::map<std::uint16_t, geometry::Transform> grasps =
      cell::StateStore(p.cell.config.state_directory).readGrasps();
  const auto taught = grasps.find(p.cell.job);
  if (taught == grasps.end()) {
    p.out << "  grasps.yaml holds no grasp of job " << p.cell.job << "\n";
    return false;
  }
  const geometry::Transform& work_T_flange = taught->second;
  const double mm = geometry::translationDistance(work_T_flange, p.cell.work_T_flange);
  const double deg = geometry::rotationAngleDeg(work_T_flange, p.cell.work_T_flange);
  const bool good = mm <= p.options.max_error_mm && deg <= p.options.max_error_deg;
  p.out << "  taught work_T_flange " << transformText(work_T_flange) << ", "
        << differenceText(work_T_flange, p.cell.work_T_flange) << " from the true grasp"
        << (good ? "" : "  <-- beyond the limit") << "\n";
  return good;
}

// The accepted calibration as the daemon saved it, beside the simulated truth.
bool compareCalibration(Program& p) {
  const fs::path file = p.cell.config.state_directory / "calibration.yaml";
  calibration::CalibrationRecord record;
  try {
    record = calibration::readCalibrationFile(file);
  } catch (const InputError& e) {
    p.out << "calibration: cannot read the accepted calibration: " << e.what() << "\n";
    return false;
  }
  const geometry::Transform& base_T_camera = record.robot_T_camera;
  const double mm = geometry::translationDistance(base_T_camera, p.cell.base_T_camera);
  const double deg = geometry::rotationAngleDeg(base_T_camera, p.cell.base_T_camera);
  const bool good =
      mm <= p.options.max_calibration_error_mm && deg <= p.options.max_calibration_error_deg;
  p.out << "accepted base_T_camera   " << transformText(base_T_camera) << "  (" << file.string()
        << ")\n"
        << "simulated base_T_camera  " << transformText(p.cell.base_T_camera)
        << "  (camera.sim.base_T_camera)\n"
        << "base_T_camera error      " << fixed(mm, 4) << " mm, " << fixed(deg, 4) << " deg"
        << (good ? "" : "  <-- beyond the limit") << " (limits "
        << fixed(p.options.max_calibration_error_mm, 3) << " mm, "
        << fixed(p.options.max_calibration_error_deg, 3) << " deg)\n"
        << "flange_T_target error    "
        << differenceText(record.robot_T_target, p.cell.flange_T_target) << "\n";
  return good;
}

// The steps up to an active calibration; the rest needs one. Empty when they all succeeded,
// else the step that failed.
std::string calibrate(Program& p) {
  if (!clearSamples(p)) return "clear_samples";
  if (!captureSamples(p)) return "capture_sample";
  const std::optional<std::uint16_t> verdict = solve(p);
  if (!verdict) return "solve";
  if (!accept(p, *verdict)) return "accept";
  return "";
}

// The steps in order; a failure before accept ends the program, later ones are all run.
bool commission(Program& p) {
  if (const std::string failed = calibrate(p); !failed.empty()) {
    p.out << "commissioning FAILED at " << failed << "\n";
    return false;
  }
  const bool checked = checkPoses(p);
  const bool taught = teachGrasp(p);
  const int failures = runPickCycles(p.link, p.options, p.cell.job, p.cell.truth, p.out);
  p.out << (p.options.cycles - failures) << " of " << p.options.cycles << " cycles good\n";
  const bool calibrated = compareCalibration(p);
  const bool good = checked && taught && failures == 0 && calibrated;
  p.out << "commissioning " << (good ? "good" : "FAILED") << ": " << p.captured.size()
        << " samples, checks " << (checked ? "good" : "failed") << ", grasp "
        << (taught ? "taught" : "not taught") << ", " << (p.options.cycles - failures) << " of "
        << p.options.cycles << " picks good, calibration " << (calibrated ? "within" : "beyond")
        << " the limits\n";
  return good;
}

}  // namespace

int runSimCommissioning(const SimPlcOptions& options, std::ostream& out, std::ostream& err) {
  if (options.config.empty()) {
    err << "pickcell-sim-plc: error: --commission needs --config (the daemon's configuration of "
           "the simulated cell)\n";
    return kSimPlcExitUsage;
  }
  std::optional<SimCell> cell;
  SimPlcOptions resolved = options;
  try {
    cell = loadSimCell(options);
    useConfiguredEndpoint(resolved, cell->config.modbus, cell->config.file.string());
  } catch (const InputError& e) {
    err << "pickcell-sim-plc: error: " << e.what() << "\n";
    return kSimPlcExitUsage;
  }
  try {
    const std::unique_ptr<PlcLink> link = connectToCell(resolved, out);
    Program program{*link, resolved, *cell, out, {}};
    return commission(program) ? kSimPlcExitOk : kSimPlcExitFailed;
  } catch (const PlcLinkLost& e) {
    err << "pickcell-sim-plc: error: " << e.what() << "\n";
    return kSimPlcExitLinkLost;
  } catch (const InputError& e) {  // a state file the daemon wrote cannot be read
    err << "pickcell-sim-plc: error: " << e.what() << "\n";
    return kSimPlcExitFailed;
  }
}

}  // namespace pickcell::service
