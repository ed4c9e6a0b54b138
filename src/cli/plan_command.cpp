// pickcell plan: which robot poses to record for an eye-to-hand calibration.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <sstream>

#include "calibration/pose_plan.hpp"
#include "cli/cli.hpp"
#include "cli/commands.hpp"
#include "geometry/pose_convention.hpp"
#include "io/atomic_file.hpp"
#include "io/count_text.hpp"
#include "io/errors.hpp"
#include "vision/camera_model.hpp"
#include "vision/target.hpp"

namespace pickcell::cli {
namespace {

namespace fs = std::filesystem;
using geometry::PoseConvention;

const std::string kCommand = "pickcell plan";

// `count` comma-separated numbers, or a UsageError naming the option and what it expects.
std::vector<double> numberList(const std::string& option, const std::string& text,
                               std::size_t count, const std::string& expected) {
  std::vector<double> values;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = text.find(',', start);
    const std::string field = text.substr(start, comma - start);
    const auto value = io::parseNumber(field);
    if (!value) {
      throw UsageError(kCommand, "--" + option + " is '" + text + "': '" + field +
                                     "' is not a number; expected " + expected);
    }
    values.push_back(*value);
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  if (values.size() != count) {
    throw UsageError(kCommand, "--" + option + " is '" + text +
                                   "': " + std::to_string(values.size()) + " numbers, expected " +
                                   expected);
  }
  return values;
}

std::string required(const ParsedArgs& parsed, const std::string& option, const std::string& what) {
  const auto value = parsed.value(option);
  if (!value) throw UsageError(kCommand, "missing --" + option + " " + what);
  return *value;
}

geometry::Transform poseOption(const ParsedArgs& parsed, const std::string& option) {
  const std::string what = "X,Y,Z,ROLL,PITCH,YAW";
  const auto v = numberList(option, required(parsed, option, what), 6,
                            "6 numbers " + what + " (xyz_mm_rpy_deg: mm, deg)");
  return geometry::fromXyzMmRpyDeg({v[0], v[1], v[2], v[3], v[4], v[5]});
}

double numberOption(const ParsedArgs& parsed, const std::string& option, double fallback,
                    double min, double max, const std::string& expected) {
  return parsed.number(option, min, max, expected).value_or(fallback);
}

// Any convention of poses.csv: the plan's poses are recorded and go back into a dataset.
PoseConvention formatOption(const ParsedArgs& parsed) {
  const std::string name = parsed.value("format").value_or("xyz_mm_rpy_deg");
  if (const auto convention = geometry::parsePoseConvention(name)) return *convention;
  std::string names;
  for (PoseConvention c : geometry::allPoseConventions()) {
    names += (names.empty() ? "" : ", ") + std::string(geometry::conventionName(c));
  }
  throw UsageError(kCommand, "--format is '" + name + "', expected a pose convention: " + names);
}

long long integerOption(const ParsedArgs& parsed, const std::string& option, long long fallback,
                        long long min, long long max) {
  return parsed.integer(option, min, max).value_or(fallback);
}

calibration::PlanRequest planRequest(const ParsedArgs& parsed) {
  calibration::PlanRequest r;
  r.base_T_camera = poseOption(parsed, "base-T-camera");
  r.flange_T_target = poseOption(parsed, "flange-T-target");
  const std::string box = "XMIN,YMIN,ZMIN,XMAX,YMAX,ZMAX";
  const auto reach = numberList("reach", required(parsed, "reach", box), 6,
                                "6 numbers " + box + " (mm, base frame)");
  r.reach_min = Eigen::Vector3d(reach[0], reach[1], reach[2]);
  r.reach_max = Eigen::Vector3d(reach[3], reach[4], reach[5]);
  for (int k = 0; k < 3; ++k) {
    if (r.reach_min[k] > r.reach_max[k]) {
      throw UsageError(kCommand, "--reach: " + std::string(1, static_cast<char>('X' + k)) +
                                     "MIN is above " + static_cast<char>('X' + k) +
                                     "MAX, expected " + box + " with each min <= max");
    }
  }
  r.count = static_cast<int>(integerOption(parsed, "count", 30, 1, 10000));
  r.max_tilt_deg = numberOption(parsed, "max-tilt-deg", 35, 1, 80, "a tilt in degrees, 1..80");
  r.margin_px = numberOption(parsed, "margin-px", 0, 0, 10000, "pixels >= 0");
  r.seed = static_cast<unsigned>(
      integerOption(parsed, "seed", 1, 0, std::numeric_limits<unsigned>::max()));
  return r;
}

bool isMillimetrePosition(PoseConvention c, std::size_t column) {
  switch (c) {
    case PoseConvention::kXyzMmRpyDeg:
    case PoseConvention::kXyzMmQuatWxyz:
      return column < 3;
    case PoseConvention::kMatrix:
      return column == 3 || column == 7 || column == 11;  // m03, m13, m23
    default:
      return false;
  }
}

// Millimetres and degrees to 0.001; metres, radians, quaternions and rotation matrix entries to
// 1e-6 (1 um, 0.00006 deg).
std::string valueText(PoseConvention c, std::size_t column, double value) {
  const int decimals = isMillimetrePosition(c, column) || c == PoseConvention::kXyzMmRpyDeg ? 3 : 6;
  char text[64];
  std::snprintf(text, sizeof text, "%.*f", decimals, value);
  std::string s = text;
  if (s.find_first_not_of("-0.") == std::string::npos && s[0] == '-') s.erase(0, 1);  // no -0
  return s;
}

std::string csvText(const calibration::Plan& plan, PoseConvention c) {
  std::ostringstream s;
  s << "index";
  for (const auto& name : geometry::columnNames(c)) s << "," << name;
  s << "\n";
  for (std::size_t i = 0; i < plan.poses.size(); ++i) {
    s << i + 1;
    const auto values = geometry::toValues(c, plan.poses[i].base_T_flange);
    for (std::size_t k = 0; k < values.size(); ++k) s << "," << valueText(c, k, values[k]);
    s << "\n";
  }
  return s.str();
}

std::string listText(const calibration::Plan& plan, PoseConvention c) {
  const auto names = geometry::columnNames(c);
  std::ostringstream s;
  for (std::size_t i = 0; i < plan.poses.size(); ++i) {
    const auto& pose = plan.poses[i];
    s << "P[" << i + 1 << "]";
    const auto values = geometry::toValues(c, pose.base_T_flange);
    for (std::size_t k = 0; k < values.size(); ++k) {
      s << " " << names[k] << "=" << valueText(c, k, values[k]);
    }
    s << " (depth " << std::lround(pose.depth_mm) << " mm, tilt " << std::lround(pose.tilt_deg)
      << " deg, turn " << std::lround(pose.turn_deg) << " deg)\n";
  }
  return s.str();
}

}  // namespace

int runPlan(const ParsedArgs& parsed, const Console& console) {
  if (!parsed.positional.empty()) {
    throw UsageError(kCommand, "unexpected argument '" + parsed.positional[0] + "'");
  }
  // Every option is checked before any file is read.
  calibration::PlanRequest request = planRequest(parsed);
  const PoseConvention convention = formatOption(parsed);
  const std::string camera_file = required(parsed, "camera", "FILE (camera.yaml: the lens)");
  const std::string target_file = required(parsed, "target", "FILE (target.yaml: the board)");
  const auto out = parsed.value("out");
  request.camera = vision::loadCameraFile(camera_file);
  request.target = vision::loadTargetFile(target_file);

  const calibration::Plan plan = calibration::planPoses(request);
  if (!plan.ok) {
    console.err << "pickcell: error: no plan: " << plan.message << "\n";
    return kExitNoResult;
  }
  if (out) io::writeFileAtomically(fs::path(*out), csvText(plan, convention));
  console.out << listText(plan, convention) << plan.message << "\n";
  if (out) {
    console.err << "pickcell: wrote " << io::countText(plan.poses.size(), "pose")
                << " (base_T_flange, "
                << geometry::conventionName(convention) << ") to " << *out << "\n";
  }
  return kExitOk;
}

}  // namespace pickcell::cli
