#include "cli/replay_command.hpp"

#include <cstdio>
#include <filesystem>
#include <limits>
#include <string>
#include <vector>

#include "calibration/calibration_file.hpp"
#include "cell/state_store.hpp"
#include "cli/cli.hpp"
#include "io/count_text.hpp"
#include "io/errors.hpp"
#include "io/json_write.hpp"
#include "service/daemon_config.hpp"
#include "service/replay.hpp"

namespace pickcell::cli {
namespace {

namespace fs = std::filesystem;
using service::ReplayRow;

std::string replayedResult(const ReplayRow& row) {
  return row.replayed ? std::string(cell::resultCodeName(row.replayed->result.code)) : "-";
}

std::string number(std::optional<double> value, const char* format) {
  if (!value) return "-";
  char text[32];
  std::snprintf(text, sizeof text, format, *value);
  return text;
}

void printTable(const std::vector<ReplayRow>& rows, std::ostream& out) {
  char line[512];
  std::snprintf(line, sizeof line, "%8s  %7s  %5s  %-20s  %-20s  %9s  %9s  %s\n", "id", "request",
                "job", "recorded", "replayed", "moved_mm", "moved_deg", "rms_px (then -> now)");
  out << line;
  for (const ReplayRow& row : rows) {
    const std::optional<double> rms_now =
        row.replayed && row.replayed->result.reprojection_rms_px > 0
            ? std::optional(row.replayed->result.reprojection_rms_px)
            : std::nullopt;
    const std::optional<double> rms_then =
        row.recorded_rms_px > 0 ? std::optional(row.recorded_rms_px) : std::nullopt;
    std::snprintf(line, sizeof line, "%8llu  %7u  %5u  %-20s  %-20s  %9s  %9s  %s -> %s",
                  static_cast<unsigned long long>(row.id), unsigned{row.request_id},
                  unsigned{row.job}, row.recorded_result.c_str(), replayedResult(row).c_str(),
                  number(row.moved_mm, "%.3f").c_str(), number(row.moved_deg, "%.4f").c_str(),
                  number(rms_then, "%.3f").c_str(), number(rms_now, "%.3f").c_str());
    out << line << (row.skipped.empty() ? "" : "  (" + row.skipped + ")") << "\n";
  }
}

io::Document rowDocument(const ReplayRow& row) {
  io::Document d = io::Document::object();
  d["id"] = row.id;
  d["request_id"] = row.request_id;
  d["job"] = row.job;
  d["recorded"] = row.recorded_result;
  d["replayed"] = row.replayed ? io::Document(replayedResult(row)) : io::Document(nullptr);
  d["skipped"] = row.skipped.empty() ? io::Document(nullptr) : io::Document(row.skipped);
  d["detail"] = row.replayed ? io::Document(row.replayed->detail) : io::Document(nullptr);
  d["moved_mm"] = row.moved_mm ? io::Document(*row.moved_mm) : io::Document(nullptr);
  d["moved_deg"] = row.moved_deg ? io::Document(*row.moved_deg) : io::Document(nullptr);
  const bool fitted = row.replayed && row.replayed->result.reprojection_rms_px > 0;
  d["reprojection_rms_px"] =
      fitted ? io::Document(row.replayed->result.reprojection_rms_px) : io::Document(nullptr);
  return d;
}

// What exceeded the limits: a changed result, or a setpoint moved further than allowed.
std::vector<std::string> exceeded(const service::ReplaySummary& s, double max_mm, double max_deg) {
  std::vector<std::string> problems;
  if (s.changed_result > 0) {
    problems.push_back(std::to_string(s.changed_result) + " result(s) changed");
  }
  if (s.max_moved_mm > max_mm) {
    problems.push_back("a setpoint moved " + number(s.max_moved_mm, "%.3f") + " mm > " +
                       number(max_mm, "%.3f") + " mm");
  }
  if (s.max_moved_deg > max_deg) {
    problems.push_back("a setpoint turned " + number(s.max_moved_deg, "%.4f") + " deg > " +
                       number(max_deg, "%.4f") + " deg");
  }
  return problems;
}

// --calibration FILE in place of the one pickcelld would use; the same checks as at its start.
void useCalibration(service::DaemonConfig& config, const std::string& file) {
  const calibration::CalibrationRecord record = calibration::readCalibrationFile(file);
  cell::CellCalibration given = cell::cellCalibration(record, file);
  const auto [width, height] = service::configuredImageSize(config.camera);
  if (width > 0 && (width != given.camera.width || height != given.camera.height)) {
    throw InputError(file, 0, "camera",
                     "is for " + std::to_string(given.camera.width) + "x" +
                         std::to_string(given.camera.height) + " images, but the camera delivers " +
                         std::to_string(width) + "x" + std::to_string(height));
  }
  config.calibration = std::move(given);
  config.calibration_file = file;
}

// Which calibration the records run through, said first: an accepted one in the state directory
// takes precedence over the configuration's `calibration:` key, as in pickcelld.
std::string calibrationLine(const service::DaemonConfig& config, bool given) {
  if (!config.calibration) return "no calibration: every pick replays as calibration_missing";
  const cell::CellCalibration& c = *config.calibration;
  std::string why = given ? "given with --calibration"
                    : config.calibration_source == cell::CalibrationSource::kStateDirectory
                        ? "accepted through commissioning; pickcelld uses it instead of the "
                          "configuration's calibration key"
                        : "the configuration's calibration key";
  return "calibration " + c.file + " (" + why + ")" +
         (c.created.empty() ? "" : ", created " + c.created);
}

void printSummary(const service::ReplaySummary& s, std::ostream& out) {
  out << "replayed " << s.replayed << " of " << s.records << " records: " << s.same_result
      << " with the recorded result, " << s.changed_result << " changed; setpoints moved at most "
      << number(s.max_moved_mm, "%.3f") << " mm, " << number(s.max_moved_deg, "%.4f") << " deg\n";
}

}  // namespace

const io::CommandSpec& replaySpec() {
  static const io::CommandSpec spec{
      "pickcell replay",
      {"--config FILE [DIR] [--calibration CAL] [--failures] [--json] [--max-position-mm X] "
       "[--max-rotation-deg Y]"},
      "Runs the images of pickcelld's cycle records again, each once and in the order\n"
      "they were recorded, through the configuration FILE as it is now: its calibration\n"
      "(or the one accepted through commissioning), jobs, workspace and limits. Each pick\n"
      "record's job is used. Prints per record the result then and now, how far the\n"
      "setpoint moved, and the fit RMS then and now. Records without a kept image, and\n"
      "commissioning commands, are listed as skipped. DIR is the state directory (its\n"
      "records/ is read) or a records directory; default: FILE's state_directory.\n",
      {},
      {{"config", "FILE", "pickcelld's configuration (required)"},
       {"calibration", "CAL", "replay through this calibration file instead (a candidate)"},
       {"failures", "", "only the records whose recorded result is not success"},
       {"json", "", "one JSON object per record, in an array, instead of the table"},
       {"max-position-mm", "X", "exit 1 when a setpoint moved more than X mm (default: any)"},
       {"max-rotation-deg", "Y", "exit 1 when a setpoint turned more than Y deg (default: any)"}},
      "The calibration used is named on stderr first. With either limit, a result that\n"
      "changed, or no record replayed at all, also exits 1.\n",
      {{"0", "replayed (within the limits, when given)"},
       {"1", "a limit was given and a result changed, a setpoint moved beyond it, or nothing "
            "was replayed"},
       {"2", "usage error, the configuration is not valid, or DIR is no directory"}}};
  return spec;
}

int runReplay(const io::ParsedArgs& parsed, const Console& console) {
  const auto config_file = parsed.value("config");
  if (!config_file) throw UsageError(parsed.command, "--config FILE is required");
  if (parsed.positional.size() > 1) {
    throw UsageError(parsed.command, "unexpected argument '" + parsed.positional[1] + "'");
  }
  const auto max_mm = parsed.number("max-position-mm", 0, 1e6, "a distance in mm, >= 0");
  const auto max_deg = parsed.number("max-rotation-deg", 0, 180, "an angle in deg, 0..180");
  service::DaemonConfig config = service::loadDaemonConfig(*config_file);
  const auto calibration_file = parsed.value("calibration");
  if (calibration_file) useCalibration(config, *calibration_file);
  console.err << "pickcell replay: " << calibrationLine(config, calibration_file.has_value())
              << "\n";
  const fs::path dir = service::recordsDirectory(
      parsed.positional.empty() ? config.state_directory.string() : parsed.positional[0]);
  std::vector<std::string> skipped_files;
  std::vector<service::RecordFile> records = service::readRecordFiles(dir, skipped_files);
  for (const std::string& why : skipped_files)
    console.err << "pickcell replay: skipping " << why << "\n";
  if (parsed.flag("failures")) {
    std::erase_if(records, [](const service::RecordFile& r) {
      return service::recordText(r.doc, "result", "") == "success";
    });
  }
  const std::vector<ReplayRow> rows =
      service::replayRecords(records, dir, service::pickCycleConfig(config));
  const service::ReplaySummary summary = service::summarize(rows);
  if (parsed.flag("json")) {
    io::Document array = io::Document::array();
    for (const ReplayRow& row : rows) array.push_back(rowDocument(row));
    console.out << io::json_write::toJson(array);
  } else {
    printTable(rows, console.out);
    printSummary(summary, console.out);
  }
  if (!max_mm && !max_deg) return kExitOk;
  auto problems = exceeded(summary, max_mm.value_or(std::numeric_limits<double>::infinity()),
                           max_deg.value_or(std::numeric_limits<double>::infinity()));
  // A gate that checked nothing must not pass.
  if (summary.replayed == 0) {
    problems.push_back("nothing was replayed from " + dir.string() + ": " +
                       io::countText(summary.records, "record") +
                       " read, none with a kept image");
  }
  for (const std::string& problem : problems) console.err << "pickcell replay: " << problem << "\n";
  return problems.empty() ? kExitOk : kExitNoResult;
}

}  // namespace pickcell::cli
