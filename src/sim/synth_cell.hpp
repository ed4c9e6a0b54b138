// The synthetic cell: a simulated robot cell with known ground truth, rendered as real images.
//
// Like the research report's set-up (eye-to-hand by default): a fixed camera looks at an asymmetric circle
// grid carried by the robot flange. generateCell() draws flange poses that keep the whole board in
// view, records them with robot noise and a few gross outliers, and keeps the truth.
// CellRenderer turns a sample into the camera's 8-bit image through the TRUE lens model;
// writeDataset() writes the dataset directories the calibration reads.
//
// The validation set plays the role of the research report's pencil-lead reference measurement: its recorded
// poses are the exact true poses (no robot noise, no outliers), so whatever a calibrated cell
// computes from its images can be compared with the truth.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core/mat.hpp>

#include "geometry/mount.hpp"
#include "geometry/transform.hpp"
#include "vision/camera_model.hpp"
#include "sim/render.hpp"
#include "vision/detector.hpp"
#include "vision/target.hpp"

namespace pickcell::sim {

/// The default lens, target and cell (documented values; see README "Synthetic cell").
vision::CameraIntrinsics defaultTrueCamera();  ///< 1920x1200, fx 2412, fy 2409, off-centre, k1 -0.1
vision::CameraIntrinsics defaultNominalCamera();  ///< fx = fy = 2400, centre, no distortion
vision::TargetSpec defaultTarget();               ///< circles_asymmetric 9 x 7, 20 mm, 12 mm
geometry::Transform defaultBaseTCamera();         ///< ~1 m from the work area, looking along -y
geometry::Transform defaultFlangeTTarget();       ///< board 75 mm off the flange, rotated 15 deg
geometry::Transform defaultFlangeTCamera();       ///< eye-in-hand: camera 80 mm off the axis
geometry::Transform defaultBaseTTarget();         ///< eye-in-hand: board on the table

struct SceneConfig {
  int calibration_samples = 168;
  int validation_samples = 20;
  std::uint64_t seed = 1;  ///< everything (poses, noise, outliers, image noise) follows from it
  geometry::Mount mount = geometry::Mount::kEyeToHand;

  vision::CameraIntrinsics true_camera = defaultTrueCamera();        ///< renders the images
  vision::CameraIntrinsics nominal_camera = defaultNominalCamera();  ///< written to camera.yaml
  vision::TargetSpec target = defaultTarget();
  sim::RenderOptions render;  ///< noise 2 grey levels, blur 0.6 px, dark circles on light

  /// Truth. Eye-to-hand: base_T_camera and flange_T_target; eye-in-hand: flange_T_camera and
  /// base_T_target.
  geometry::Transform base_T_camera = defaultBaseTCamera();
  geometry::Transform flange_T_target = defaultFlangeTTarget();
  geometry::Transform flange_T_camera = defaultFlangeTCamera();
  geometry::Transform base_T_target = defaultBaseTTarget();

  /// Board poses in the camera: the board centre at a random image position and depth
  /// working_distance_mm +- depth_spread_mm (uniform), tilted up to +-max_tilt_deg about the
  /// camera's x and y axes and rotated up to +-max_rotation_deg about the board normal.
  double working_distance_mm = 1000;
  double depth_spread_mm = 150;
  double max_tilt_deg = 35;
  double max_rotation_deg = 45;
  /// Every point of the board's outline projects at least this far inside the image.
  double image_margin_px = 30;

  /// Robot noise on the recorded calibration poses, 1 sigma per axis: translation along the base
  /// axes, rotation about the flange axes (recorded = true * Exp(noise)).
  double robot_noise_mm = 0.1;
  double robot_noise_deg = 0.02;
  /// Gross outliers among the calibration samples (distinct random samples), on top of the noise:
  /// a translation of exactly outlier_mm in a random direction and a rotation of exactly
  /// outlier_deg about a random axis.
  int outliers = 3;
  double outlier_mm = 8;
  double outlier_deg = 2;
};

/// Sets the image size, scaling both cameras' focal lengths and principal points with the width
/// (same field of view, same board coverage). Throws std::invalid_argument for sizes < 16.
void setImageSize(SceneConfig& config, int width, int height);

struct SyntheticSample {
  std::string image;  ///< relative to the dataset directory, e.g. images/0001.png
  geometry::Transform base_T_flange_true;
  geometry::Transform base_T_flange_recorded;  ///< what the controller reports (poses.csv)
  geometry::Transform camera_T_target;         ///< true
  bool outlier = false;
  std::uint64_t render_seed = 0;  ///< image noise seed of this sample
};

struct SyntheticCell {
  SceneConfig config;
  /// Eye-to-hand: base_T_camera and flange_T_target. Eye-in-hand: flange_T_camera and
  /// base_T_target (as calibration::Result names them).
  geometry::Transform robot_T_camera;
  geometry::Transform robot_T_target;
  std::vector<SyntheticSample> calibration;
  std::vector<SyntheticSample> validation;
  std::vector<int> outlier_indices;  ///< into `calibration`, ascending

  /// The true (noise-free) image positions of the target's points, objectPoints() order.
  std::vector<Eigen::Vector2d> trueImagePoints(const SyntheticSample& sample) const;
};

/// Draws the cell. Identical output for an identical config. Throws std::invalid_argument for an
/// impossible config (say what and what was expected), e.g. a board that cannot be kept in view.
SyntheticCell generateCell(const SceneConfig& config);

/// Renders samples of one cell; holds the true camera's ray grid (build once, ~0.1-0.2 s).
/// Thread-safe: render() may be called from several threads.
class CellRenderer {
 public:
  explicit CellRenderer(const SyntheticCell& cell);
  /// The sample's 8-bit image; the same pixels every time (seeded by sample.render_seed).
  cv::Mat render(const SyntheticSample& sample) const;

 private:
  sim::PixelRayGrid rays_;
  vision::TargetSpec target_;
  sim::RenderOptions options_;
};

/// Renders and detects `samples` on `threads` workers (0: all cores); per sample, in order.
/// `detect_seconds` (may be null) gets the summed time of the detections alone.
std::vector<vision::Detection> renderAndDetect(const CellRenderer& renderer,
                                               const std::vector<SyntheticSample>& samples,
                                               const vision::TargetSpec& target, int threads = 0,
                                               double* detect_seconds = nullptr);

struct WriteOptions {
  int threads = 0;       ///< image workers; 0: hardware concurrency
  bool replace = false;  ///< OUT may hold an earlier set (truth.yaml of pickcell-synth): replace it
};

/// Throws pickcell::InputError naming `out` unless writeDataset() may write there: `out` is new
/// or an empty directory, or, with `replace`, a directory holding an earlier set (its truth.yaml
/// written by truthYaml()). Other files are never replaced.
void checkDatasetOutput(const std::filesystem::path& out, bool replace);

/// Writes OUT/calibration/ and OUT/validation/ (each: target.yaml, camera.yaml with the NOMINAL
/// intrinsics and calibrated: false, dataset.yaml, poses.csv, images/NNNN.png, truth.yaml) and
/// OUT/truth.yaml. The set is built in a temporary directory beside OUT and put in OUT's place in
/// one rename (io/output_directory.hpp): nothing of an earlier set stays, and a reader never sees
/// a mix. Checks OUT with checkDatasetOutput() first. Throws pickcell::InputError naming the file
/// or directory when writing fails.
void writeDataset(const SyntheticCell& cell, const std::filesystem::path& out,
                  const WriteOptions& options = {});

/// The truth.yaml text (also used by tests).
std::string truthYaml(const SyntheticCell& cell);

}  // namespace pickcell::sim
