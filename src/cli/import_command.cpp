// pickcell import-visp: ViSP's hand-eye example data -> a pickcell dataset directory.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <sstream>

#include <yaml-cpp/yaml.h>

#include "cli/cli.hpp"
#include "cli/commands.hpp"
#include "cli/visp_io.hpp"
#include "calibration/calibration_file.hpp"
#include "calibration/dataset.hpp"
#include "calibration/report.hpp"
#include "io/atomic_file.hpp"
#include "io/count_text.hpp"
#include "io/errors.hpp"
#include "io/output_directory.hpp"
#include "io/yaml_read.hpp"

namespace pickcell::cli {
namespace {

namespace fs = std::filesystem;
using calibration::report::numberText;

struct VispSample {
  int number = 0;
  fs::path pose_file;
  fs::path image;
  std::vector<double> values;  ///< tx ty tz (m), tux tuy tuz (rad)
};

std::string readText(const fs::path& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path.string(), 0, "", "cannot be opened for reading");
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// A length with its unit ("0.048 m", "23.6 mm") in mm.
double lengthMm(const std::smatch& m, const fs::path& file, const std::string& what) {
  double value = 0;
  try {
    value = std::stod(m[1].str());
  } catch (const std::exception&) {
    throw InputError(file.string(), 0, what, "is '" + m[1].str() + "', expected a number");
  }
  const std::string unit = m[2].str();
  if (unit.empty()) {
    throw InputError(file.string(), 0, what, "has no unit, expected 'm' or 'mm' after the number");
  }
  // Rounded to 1 nm so that 0.0236 m reads 23.6 mm, not 23.599999999999998.
  const double mm = std::round((unit == "m" ? value * 1000.0 : value) * 1e6) / 1e6;
  if (!(mm > 0)) throw InputError(file.string(), 0, what, "is not a length > 0");
  return mm;
}

// ViSP writes a vpPoseVector as {rows: 6, cols: 1, data: [[tx], [ty], ...]}.
std::vector<double> readPoseVector(const fs::path& path) {
  const std::string file = path.string();
  const YAML::Node root = io::yaml_read::loadFile(file, "a ViSP pose vector");
  const io::yaml_read::MapReader map(root, file, "");
  map.allowOnly({"rows", "cols", "data"});
  if (map.integer("rows") != 6) map.fail("rows", "expected 6 (tx, ty, tz, tux, tuy, tuz)");
  if (map.integer("cols") != 1) map.fail("cols", "expected 1");
  const YAML::Node data = map.get("data");
  if (!data.IsSequence() || data.size() != 6) map.fail("data", "expected a list of 6 values");
  std::vector<double> values;
  for (std::size_t i = 0; i < 6; ++i) {
    const std::string key = "data[" + std::to_string(i) + "]";
    const YAML::Node item = data[i];
    if (item.IsSequence()) {
      values.push_back(io::yaml_read::toNumbers(item, file, key, 1)[0]);
    } else {
      values.push_back(io::yaml_read::toNumber(item, file, key));
    }
  }
  return values;
}

// SRC_DIR's franka_pose_rPe_N.yaml and franka_image-N.png, by N.
struct VispFiles {
  std::map<std::string, fs::path> poses;
  std::map<std::string, fs::path> images;
};

VispFiles listVispFiles(const fs::path& src) {
  const std::regex pose_name(R"(franka_pose_rPe_(\d+)\.yaml)");
  const std::regex image_name(R"(franka_image-(\d+)\.png)");
  VispFiles files;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(src)) {
    std::smatch m;
    const std::string name = entry.path().filename().string();
    if (!entry.is_regular_file(ec)) continue;
    if (std::regex_match(name, m, pose_name)) files.poses[m[1].str()] = entry.path();
    if (std::regex_match(name, m, image_name)) files.images[m[1].str()] = entry.path();
  }
  return files;
}

// The samples: each pose file with its image. A file without its partner is left out, and a
// warning names it and the file that is missing.
std::vector<VispSample> findSamples(const fs::path& src, std::ostream& err, std::size_t& left_out) {
  const VispFiles files = listVispFiles(src);
  std::vector<VispSample> samples;
  for (const auto& [number, pose_file] : files.poses) {
    const auto image = files.images.find(number);
    if (image == files.images.end()) {
      err << "pickcell: warning: " << pose_file.string() << ": left out: no image franka_image-"
          << number << ".png beside it\n";
      ++left_out;
      continue;
    }
    samples.push_back({std::stoi(number), pose_file, image->second, readPoseVector(pose_file)});
  }
  for (const auto& [number, image] : files.images) {
    if (files.poses.count(number)) continue;
    err << "pickcell: warning: " << image.string() << ": left out: no pose file franka_pose_rPe_"
        << number << ".yaml beside it\n";
    ++left_out;
  }
  if (samples.empty()) {
    throw InputError(src.string(), 0, "",
                     files.poses.empty()
                         ? "has no franka_pose_rPe_N.yaml files (expected ViSP hand-eye data)"
                         : "has no franka_pose_rPe_N.yaml with its franka_image-N.png (expected "
                           "ViSP hand-eye data)");
  }
  std::sort(samples.begin(), samples.end(),
            [](const VispSample& a, const VispSample& b) { return a.number < b.number; });
  return samples;
}

vision::CameraIntrinsics readVispCamera(const fs::path& xml) {
  std::error_code ec;
  if (!fs::is_regular_file(xml, ec)) {
    throw InputError(xml.string(), 0, "", "not found (expected the camera's intrinsics)");
  }
  // ViSP's parser needs the camera's name: the first <name> in the file.
  std::smatch m;
  const std::string text = readText(xml);
  const std::string name =
      std::regex_search(text, m, std::regex(R"(<name>\s*([^<]*?)\s*</name>)")) ? m[1].str() : "";
  const auto c = readVispCameraXml(xml.string(), name);
  if (!c) {
    throw InputError(xml.string(), 0, "",
                     "cannot be parsed as ViSP camera parameters (vpXmlParserCamera format)");
  }
  if (c->width < 16 || c->height < 16 || c->fx <= 0 || c->fy <= 0) {
    throw InputError(xml.string(), 0, "",
                     "has no usable image_width/image_height/px/py (expected ViSP's "
                     "vpXmlParserCamera format)");
  }
  return *c;
}

// The tag's id as the images show it: the most frequent one.
std::optional<int> findTagId(const std::vector<VispSample>& samples, const std::string& family,
                             std::ostream& err) {
  std::vector<std::string> images;
  for (const auto& s : samples) images.push_back(s.image.string());
  std::string unreadable;
  const auto votes = countAprilTagIds(images, family, &unreadable);
  if (!unreadable.empty()) throw InputError("", 0, "", unreadable);  // names the file
  if (!votes || votes->empty()) return std::nullopt;
  if (votes->size() > 1) {
    err << "pickcell: warning: several tag ids in the images; using the most frequent\n";
  }
  return std::max_element(votes->begin(), votes->end(),
                          [](const auto& a, const auto& b) { return a.second < b.second; })
      ->first;
}

std::string targetYaml(const fs::path& src, const std::vector<VispSample>& samples,
                       std::string& summary, std::ostream& err) {
  const fs::path april = src / "apriltag-data.txt";
  const fs::path chess = src / "chessboard-data.txt";
  std::error_code ec;
  if (fs::is_regular_file(april, ec)) {
    const std::string text = readText(april);
    std::smatch m;
    std::string family = "36h11";
    if (std::regex_search(text, m, std::regex(R"((\d+h\d+))"))) family = m[1].str();
    if (!std::regex_search(text, m, std::regex(R"(size:\s*([0-9.eE+-]+)\s*(mm|m)?\b)"))) {
      throw InputError(april.string(), 0, "size", "is missing (expected e.g. 'size: 0.048 m')");
    }
    const double size_mm = lengthMm(m, april, "size");
    // ViSP's own tutorials use the tag they detect; 0 if none is seen.
    const std::optional<int> id = findTagId(samples, family, err);
    if (!id)
      err << "pickcell: warning: no " << family << " tag found in the images; assuming id 0\n";
    const int tag_id = id.value_or(0);
    summary =
        "apriltag " + family + " id " + std::to_string(tag_id) + ", " + numberText(size_mm) + " mm";
    return "type: apriltag\nfamily: " + family + "\nsize_mm: " + numberText(size_mm) +
           "\nid: " + std::to_string(tag_id) + "\n";
  }
  if (fs::is_regular_file(chess, ec)) {
    const std::string text = readText(chess);
    std::smatch m;
    if (!std::regex_search(text, m, std::regex(R"((\d+)\s*x\s*(\d+))"))) {
      throw InputError(chess.string(), 0, "",
                       "has no 'COLS x ROWS' inner-corner count (expected e.g. '9 x 6')");
    }
    const int cols = std::stoi(m[1].str());
    const int rows = std::stoi(m[2].str());
    if (!std::regex_search(text, m, std::regex(R"(size:\s*([0-9.eE+-]+)\s*(mm|m)?\b)"))) {
      throw InputError(chess.string(), 0, "square size",
                       "is missing (expected e.g. 'square size: 0.0236 m')");
    }
    const double spacing_mm = lengthMm(m, chess, "square size");
    summary = "chessboard " + std::to_string(cols) + "x" + std::to_string(rows) +
              " inner corners, " + numberText(spacing_mm) + " mm";
    return "type: chessboard\nrows: " + std::to_string(rows) + "\ncols: " + std::to_string(cols) +
           "\nspacing_mm: " + numberText(spacing_mm) + "\n";
  }
  throw InputError(src.string(), 0, "",
                   "has neither apriltag-data.txt nor chessboard-data.txt (expected ViSP hand-eye "
                   "data describing its target)");
}

std::string cameraYaml(const vision::CameraIntrinsics& c, const fs::path& xml) {
  std::string out = "# factory intrinsics from " + xml.string() + "\n";
  out += "width: " + std::to_string(c.width) + "\nheight: " + std::to_string(c.height) + "\n";
  out += "fx: " + numberText(c.fx) + "\nfy: " + numberText(c.fy) + "\n";
  out += "cx: " + numberText(c.cx) + "\ncy: " + numberText(c.cy) + "\n";
  out += "distortion: [";
  for (std::size_t i = 0; i < c.distortion.size(); ++i) {
    out += (i ? ", " : "") + numberText(c.distortion[i]);
  }
  out += "]\ncalibrated: true\n";
  return out;
}

// CSV quoting for paths with commas or quotes: "..." with "" for a quote.
std::string csvField(const std::string& text) {
  if (text.find_first_of(",\"#") == std::string::npos) return text;
  std::string out = "\"";
  for (char c : text) out += c == '"' ? std::string("\"\"") : std::string(1, c);
  return out + "\"";
}

calibration::Mount mountOf(const fs::path& src, const std::optional<std::string>& requested) {
  if (requested) {
    const auto m = calibration::parseMount(*requested);
    if (!m) {
      throw UsageError("pickcell import-visp",
                       "--mount is '" + *requested + "', expected eye_to_hand or eye_in_hand");
    }
    return *m;
  }
  std::error_code ec;
  const std::string name = fs::weakly_canonical(fs::absolute(src), ec).filename().string();
  const bool to = name.find("eye-to-hand") != std::string::npos ||
                  name.find("eye_to_hand") != std::string::npos;
  const bool in = name.find("eye-in-hand") != std::string::npos ||
                  name.find("eye_in_hand") != std::string::npos;
  if (to == in) {
    throw UsageError("pickcell import-visp",
                     "cannot tell the mount from the folder name '" + name +
                         "'; give --mount eye_to_hand or --mount eye_in_hand");
  }
  return to ? calibration::Mount::kEyeToHand : calibration::Mount::kEyeInHand;
}

}  // namespace

int runImportVisp(const ParsedArgs& parsed, const Console& console) {
  if (parsed.positional.size() != 2) {
    throw UsageError(parsed.command, parsed.positional.size() < 2
                                         ? "expected SRC_DIR and OUT_DIR"
                                         : "unexpected argument '" + parsed.positional[2] + "'");
  }
  const fs::path src = parsed.positional[0];
  const fs::path out = parsed.positional[1];
  std::error_code ec;
  if (!fs::is_directory(src, ec)) {
    throw InputError(src.string(), 0, "", "is not a directory (expected ViSP hand-eye data)");
  }
  const calibration::Mount mount = mountOf(src, parsed.value("mount"));
  io::checkOutputDirectory(out, parsed.flag("force"), "write into it");

  // Read and check everything before writing anything.
  std::size_t left_out = 0;
  const std::vector<VispSample> samples = findSamples(src, console.err, left_out);
  const fs::path xml = src / "franka_camera.xml";
  const vision::CameraIntrinsics camera = readVispCamera(xml);
  std::string target_summary;
  const std::string target = targetYaml(src, samples, target_summary, console.err);

  fs::create_directories(out, ec);
  if (ec) throw InputError(out.string(), 0, "", "cannot be created: " + ec.message());
  const fs::path out_abs = fs::absolute(out);
  std::string poses = "# imported by pickcell import-visp from " +
                      fs::absolute(src).lexically_normal().string() +
                      "\n# end-effector poses rMe as ViSP writes them: metres and theta-u (rad)\n"
                      "image,tx,ty,tz,tux,tuy,tuz\n";
  for (const auto& s : samples) {
    std::string image_text;
    if (parsed.flag("no-copy")) {
      image_text = fs::relative(fs::absolute(s.image), out_abs).string();
    } else {
      image_text = s.image.filename().string();
      fs::copy_file(s.image, out / image_text, fs::copy_options::overwrite_existing, ec);
      if (ec) {
        throw InputError((out / image_text).string(), 0, "", "cannot be written: " + ec.message());
      }
    }
    poses += csvField(image_text);
    for (double v : s.values) poses += "," + numberText(v);
    poses += "\n";
  }
  io::writeFileAtomically(out / "target.yaml", target);
  io::writeFileAtomically(out / "camera.yaml", cameraYaml(camera, xml));
  io::writeFileAtomically(
      out / "dataset.yaml",
      "mount: " + std::string(calibration::mountName(mount)) + "\npose_format: xyz_m_thetau\n");
  io::writeFileAtomically(out / "poses.csv", poses);
  console.out << "imported " << io::countText(samples.size(), "sample") << " into " << out.string()
              << " (" << calibration::mountName(mount) << ", " << target_summary << ", camera "
              << camera.width << "x" << camera.height << " fx " << numberText(camera.fx) << ")"
              << (left_out ? "; " + io::countText(left_out, "file") + " left out, see the warnings"
                           : "")
              << "\n";
  return kExitOk;
}

}  // namespace pickcell::cli
