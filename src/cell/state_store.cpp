#include "cell/state_store.hpp"

#include <fstream>
#include <sstream>
#include <string_view>

#include "calibration/report.hpp"
#include "io/atomic_file.hpp"
#include "io/errors.hpp"
#include "io/yaml_read.hpp"
#include "io/yaml_write.hpp"

namespace pickcell::cell {
namespace {

namespace fs = std::filesystem;

bool fileExists(const fs::path& path) {
  std::error_code ec;
  return fs::exists(path, ec);
}

std::string readBytes(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path.string(), 0, "", "cannot be read");
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

// The first line of a kept copy; the configuration file's path follows it on the same line.
constexpr std::string_view kKeptMarker =
    "# pickcelld: kept for rollback, a copy of the configuration's calibration ";

// The configuration's calibration file as a kept copy: the marker line, then its bytes. Throws
// pickcell::InputError when it cannot be read or is no eye-to-hand calibration.
std::string keptCopy(const fs::path& configuration_file) {
  const std::string path = configuration_file.string();
  if (path.find('\n') != std::string::npos) {
    throw InputError(path, 0, "", "has a newline in its name; it cannot be named in a kept copy");
  }
  const std::string bytes = readBytes(configuration_file);
  cellCalibration(calibration::readCalibrationFile(configuration_file), path);
  return std::string(kKeptMarker) + path + "\n" + bytes;
}

}  // namespace

CellCalibration cellCalibration(const calibration::CalibrationRecord& record,
                                const std::string& file) {
  if (record.mount != calibration::Mount::kEyeToHand) {
    throw InputError(file, 0, "mount",
                     "is eye_in_hand; the cell needs an eye_to_hand calibration (fixed camera, "
                     "base_T_camera)");
  }
  CellCalibration c;
  c.camera = record.camera;
  c.base_T_camera = record.robot_T_camera;
  c.flange_T_target = record.robot_T_target;
  // The largest per-axis 1 sigma, as calib_sigma_* give it: from the solve, or read from the
  // file (uncertainty.camera_axes_*). Not its sqrt(trace) (uncertainty.camera_mm), another
  // quantity: a file without the per-axis keys leaves the sigma not known (0).
  const auto& cov = record.camera_covariance;
  if (cov.available) {
    c.sigma_mm = cov.sigma.head<3>().maxCoeff();
    c.sigma_deg = cov.sigma.tail<3>().maxCoeff();
  } else if (record.camera_axis_sigma) {
    c.sigma_mm = record.camera_axis_sigma->head<3>().maxCoeff();
    c.sigma_deg = record.camera_axis_sigma->tail<3>().maxCoeff();
  }
  c.file = file;
  c.created = record.provenance.created;
  c.pickcell_version = record.provenance.pickcell_version;
  c.dataset_hash = record.provenance.dataset_hash;
  return c;
}

std::optional<calibration::CalibrationRecord> StateStore::readActive() const {
  if (!fileExists(activeFile()) || keptConfiguration(activeFile())) return std::nullopt;
  calibration::CalibrationRecord record = calibration::readCalibrationFile(activeFile());
  cellCalibration(record, activeFile().string());  // refuses eye-in-hand
  return record;
}

bool StateStore::hasPrevious() const {
  return fileExists(previousFile());
}

std::optional<fs::path> StateStore::keptConfiguration(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::string first;
  if (!in || !std::getline(in, first) || first.rfind(kKeptMarker, 0) != 0) return std::nullopt;
  return fs::path(first.substr(kKeptMarker.size()));
}

std::string StateStore::accept(const calibration::CalibrationRecord& record,
                               const std::optional<fs::path>& configuration_file) {
  io::createDirectoriesDurably(directory_);
  // Previous first: a crash after it leaves the old calibration active and also as previous.
  std::string problem;
  if (fileExists(activeFile())) {
    io::writeFileAtomically(previousFile(), readBytes(activeFile()));
  } else {
    std::string kept;
    try {
      if (configuration_file) kept = keptCopy(*configuration_file);
    } catch (const InputError& e) {
      problem = e.what();
    }
    // Nothing kept: a previous file left over was not in service before this accept.
    if (kept.empty()) {
      io::removeTree(previousFile());
    } else {
      io::writeFileAtomically(previousFile(), kept);
    }
  }
  calibration::writeCalibrationFile(activeFile(), record);
  return problem;
}

calibration::CalibrationRecord StateStore::rollback() {
  if (!hasPrevious()) {
    throw InputError(previousFile().string(), 0, "", "does not exist: nothing to roll back to");
  }
  const std::string previous = readBytes(previousFile());
  const calibration::CalibrationRecord record = calibration::readCalibrationFile(previousFile());
  cellCalibration(record, previousFile().string());
  const std::string active = fileExists(activeFile()) ? readBytes(activeFile()) : std::string();
  // Active first: a crash after it leaves the rolled-back one active (and also as previous).
  io::writeFileAtomically(activeFile(), previous);
  if (!active.empty()) io::writeFileAtomically(previousFile(), active);
  return record;
}

std::map<std::uint16_t, geometry::Transform> StateStore::readGrasps() const {
  std::map<std::uint16_t, geometry::Transform> grasps;
  if (!fileExists(graspsFile())) return grasps;
  const std::string file = graspsFile().string();
  const YAML::Node root = io::yaml_read::loadFile(file, "the taught grasps (YAML)");
  const io::yaml_read::MapReader map(root, file, "");
  map.allowOnly({"grasps"});
  const YAML::Node list = map.get("grasps");
  if (!list.IsSequence()) map.fail("grasps", "expected a list of {job, work_T_flange}");
  for (std::size_t i = 0; i < list.size(); ++i) {
    const io::yaml_read::MapReader entry(list[i], file, "grasps[" + std::to_string(i) + "]");
    entry.allowOnly({"job", "work_T_flange"});
    const int job = entry.integer("job");
    if (job < 0 || job > 65535) entry.fail("job", "expected 0..65535");
    grasps[static_cast<std::uint16_t>(job)] =
        io::yaml_read::readTransform(entry.map("work_T_flange"));
  }
  return grasps;
}

void StateStore::writeGrasps(const std::map<std::uint16_t, geometry::Transform>& grasps) const {
  io::createDirectoriesDurably(directory_);
  io::Document list = io::Document::array();
  for (const auto& [job, work_T_flange] : grasps) {
    const io::Document matrix = calibration::report::transformValue(work_T_flange)["matrix"];
    list.push_back({{"job", job}, {"work_T_flange", {{"matrix", matrix}}}});
  }
  const io::Document doc{{"grasps", std::move(list)}};
  io::writeFileAtomically(graspsFile(),
                          "# Grasps taught with teach_grasp (pickcelld); they override the\n"
                          "# configuration's jobs[].work_T_flange. Matrices row-major, mm.\n" +
                              io::yaml_write::toYaml(doc, 2));
}

}  // namespace pickcell::cell
