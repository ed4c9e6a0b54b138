// pickcell detect: the detections of a dataset and each view's camera_T_target, for comparing
// other tools on the same points.
#include <cstdio>
#include <filesystem>
#include <optional>

#include "calibration/dataset.hpp"
#include "calibration/pipeline.hpp"
#include "calibration/report.hpp"
#include "cli/cli.hpp"
#include "cli/commands.hpp"
#include "cli/detections.hpp"
#include "io/count_text.hpp"
#include "io/json_write.hpp"
#include "vision/pnp.hpp"

namespace pickcell::cli {
namespace {

namespace fs = std::filesystem;
using calibration::Dataset;
using io::Document;

struct View {
  const calibration::DatasetEntry* entry = nullptr;
  const vision::Detection* detection = nullptr;
  std::optional<vision::PnpResult> pnp;  ///< with camera.yaml only
};

Document matrixRows(const geometry::Transform& a_T_b) {
  Document rows = Document::array();
  for (int r = 0; r < 4; ++r) {
    Document row = Document::array();
    for (int c = 0; c < 4; ++c) row.push_back(a_T_b.matrix()(r, c));
    rows.push_back(std::move(row));
  }
  return rows;
}

Document viewValue(const View& v, const std::vector<Eigen::Vector3d>& object_points) {
  const vision::Detection& d = *v.detection;
  Document image_points = Document::array();
  Document indices = Document::array();
  Document object = Document::array();
  for (std::size_t i = 0; i < d.image_points.size(); ++i) {
    image_points.push_back({d.image_points[i].x(), d.image_points[i].y()});
    const int k = d.object_indices[i];
    indices.push_back(k);
    const Eigen::Vector3d& p = object_points[static_cast<std::size_t>(k)];
    object.push_back({p.x(), p.y(), p.z()});
  }
  Document value = {{"image", v.entry->image_text},
                    {"found", d.found},
                    {"failure", d.found ? Document() : Document(calibration::failureText(d))},
                    {"image_points", std::move(image_points)},
                    {"object_indices", std::move(indices)},
                    {"object_points_mm", std::move(object)}};
  const bool posed = v.pnp && v.pnp->ok;
  value["camera_T_target"] = posed ? matrixRows(v.pnp->camera_T_target) : Document();
  value["rms_px"] = posed ? Document(v.pnp->rms_px) : Document();
  if (v.pnp && !v.pnp->ok) value["pnp_failure"] = v.pnp->failure;
  return value;
}

std::string viewLine(const View& v, std::size_t name_width) {
  const vision::Detection& d = *v.detection;
  std::string name = v.entry->image_text;
  name.resize(std::max(name.size(), name_width), ' ');
  if (!d.found) return "  " + name + "  not found  " + calibration::failureText(d) + "\n";
  std::string line = "  " + name + "  found  " + std::to_string(d.image_points.size()) + " points";
  if (v.pnp && v.pnp->ok) {
    char rms[32];
    std::snprintf(rms, sizeof(rms), "%.3f", v.pnp->rms_px);
    line += "  PnP RMS " + std::string(rms) + " px";
  } else if (v.pnp) {
    line += "  PnP failed: " + v.pnp->failure;
  }
  return line + "\n";
}

// "calibrated", "nominal" (camera.yaml's calibrated: false: camera_T_target is approximate), or
// null without camera.yaml.
Document intrinsicsValue(const Dataset& dataset) {
  if (!dataset.camera) return Document();
  return dataset.camera->calibrated ? "calibrated" : "nominal";
}

// Where camera_T_target comes from, when it is not from calibrated intrinsics.
void noteIntrinsics(const Dataset& dataset, const Console& console) {
  if (console.quiet) return;
  const std::string dir = dataset.directory.string();
  if (!dataset.camera) {
    console.err << "pickcell: note: no camera.yaml in " << dir
                << ": image points only, no camera_T_target\n";
  } else if (!dataset.camera->calibrated) {
    console.err << "pickcell: note: camera.yaml in " << dir
                << " says calibrated: false: camera_T_target is from these nominal intrinsics, "
                   "so it is approximate (calibrated intrinsics give the exact pose)\n";
  }
}

int printViews(const Dataset& dataset, const std::vector<View>& views, bool json,
               const Console& console) {
  const auto object_points = vision::objectPoints(dataset.target);
  int found = 0;
  for (const View& v : views) found += v.detection->found ? 1 : 0;
  if (json) {
    Document images = Document::array();
    for (const View& v : views) images.push_back(viewValue(v, object_points));
    Document doc = {
        {"format", "pickcell-detect-1"},
        {"dataset", dataset.directory.string()},
        {"camera", dataset.camera ? calibration::report::cameraValue(*dataset.camera) : Document()},
        {"intrinsics", intrinsicsValue(dataset)},
        {"found", found},
        {"total", static_cast<int>(views.size())},
        {"images", std::move(images)}};
    console.out << io::json_write::toJson(doc);
  } else {
    std::size_t name_width = 0;
    for (const View& v : views) name_width = std::max(name_width, v.entry->image_text.size());
    for (const View& v : views) console.out << viewLine(v, name_width);
    console.out << "\n  target found in " << found << " of "
                << io::countText(views.size(), "image") << "\n";
  }
  return found > 0 ? kExitOk : kExitNoResult;
}

}  // namespace

int runDetect(const ParsedArgs& parsed, const Console& console) {
  if (parsed.positional.size() != 1) {
    throw UsageError(parsed.command, parsed.positional.empty()
                                         ? "missing DATASET (a dataset directory)"
                                         : "unexpected argument '" + parsed.positional[1] + "'");
  }
  const Dataset dataset = calibration::loadDataset(parsed.positional[0]);
  const calibration::DetectionRun run = detectWithCache(
      dataset, dataset.camera ? calibration::cameraSize(*dataset.camera) : std::nullopt,
      "camera.yaml", {datasetDetectionsFile(dataset)}, datasetDetectionsFile(dataset), console);
  noteIntrinsics(dataset, console);
  const auto object_points = vision::objectPoints(dataset.target);
  std::vector<View> views(dataset.entries.size());
  for (std::size_t i = 0; i < views.size(); ++i) {
    views[i].entry = &dataset.entries[i];
    views[i].detection = &run.detections[i];
    if (dataset.camera && run.detections[i].found) {
      views[i].pnp = vision::estimatePose(*dataset.camera, object_points, run.detections[i],
                                          vision::featureRadiusMm(dataset.target));
    }
  }
  return printViews(dataset, views, parsed.flag("json"), console);
}

}  // namespace pickcell::cli
