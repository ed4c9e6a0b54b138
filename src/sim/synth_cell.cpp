#include "sim/synth_cell.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <exception>
#include <fstream>
#include <mutex>
#include <numeric>
#include <random>
#include <sstream>
#include <stdexcept>
#include <thread>

#include <opencv2/imgcodecs.hpp>

#include "geometry/pose_convention.hpp"
#include "io/atomic_file.hpp"
#include "io/errors.hpp"
#include "io/output_directory.hpp"

namespace pickcell::sim {
namespace fs = std::filesystem;
using geometry::degToRad;
using geometry::makeTransform;
using geometry::Matrix3;
using geometry::Transform;
using geometry::Vector3;

namespace {

constexpr const char* kTruthHeading =
    "# Ground truth of a pickcell synthetic cell (pickcell-synth).";

// SplitMix64 finaliser: independent streams (poses, robot noise, outliers, image noise) from one
// seed, so changing one count does not reshuffle the others.
std::uint64_t mix64(std::uint64_t z) {
  z += 0x9e3779b97f4a7c15ULL;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

std::uint64_t streamSeed(std::uint64_t seed, std::uint64_t stream) {
  return mix64(mix64(seed) ^ mix64(stream * 0x632be59bd9b4e019ULL + 1));
}

enum Stream : std::uint64_t {
  kCalibrationPoses = 1,
  kValidationPoses = 2,
  kRobotNoise = 3,
  kOutliers = 4,
  kCalibrationImages = 5,
  kValidationImages = 6,
};

Vector3 randomUnitVector(std::mt19937_64& rng) {
  std::normal_distribution<double> normal(0.0, 1.0);
  for (;;) {
    const Vector3 v(normal(rng), normal(rng), normal(rng));
    if (v.norm() > 1e-6) return v.normalized();
  }
}

Vector3 boardCentre(const vision::TargetSpec& target) {
  const auto points = vision::objectPoints(target);
  Vector3 centre = Vector3::Zero();
  for (const auto& p : points) centre += p;
  return points.empty() ? centre : Vector3(centre / static_cast<double>(points.size()));
}

// Camera x right, y down, z along the optical axis, looking from `eye` at `centre`; `roll_deg`
// turns the image about the axis.
Transform lookAt(const Vector3& eye, const Vector3& centre, const Vector3& down, double roll_deg) {
  const Vector3 z = (centre - eye).normalized();
  const Vector3 y = (down - down.dot(z) * z).normalized();
  const Vector3 x = y.cross(z);
  Matrix3 r;
  r.col(0) = x;
  r.col(1) = y;
  r.col(2) = z;
  return makeTransform(r * geometry::rotZ(degToRad(roll_deg)), eye);
}

std::vector<Vector3> boardOutline(const vision::TargetSpec& target,
                                  const sim::RenderOptions& options) {
  const auto r = sim::boardRectangle(target, options);
  std::vector<Vector3> outline;
  constexpr int kPerSide = 8;  // the lens bends the sides: check points along them too
  for (int k = 0; k < kPerSide; ++k) {
    const double t = static_cast<double>(k) / kPerSide;
    outline.emplace_back(r.x_min + t * (r.x_max - r.x_min), r.y_min, 0);
    outline.emplace_back(r.x_max, r.y_min + t * (r.y_max - r.y_min), 0);
    outline.emplace_back(r.x_max - t * (r.x_max - r.x_min), r.y_max, 0);
    outline.emplace_back(r.x_min, r.y_max - t * (r.y_max - r.y_min), 0);
  }
  return outline;
}

bool inView(const vision::CameraIntrinsics& camera, const Transform& camera_T_target,
            const std::vector<Vector3>& outline, double margin) {
  for (const auto& p : outline) {
    const Vector3 q = camera_T_target * p;
    if (q.z() < 1.0) return false;
    // Far off the axis the distortion polynomial folds back; never trust a projection there.
    if (std::hypot(q.x() / q.z(), q.y() / q.z()) > 1.0) return false;
    const Eigen::Vector2d pixel = vision::project(camera, q);
    if (!(pixel.x() >= margin && pixel.y() >= margin && pixel.x() <= camera.width - 1 - margin &&
          pixel.y() <= camera.height - 1 - margin)) {
      return false;
    }
  }
  return true;
}

std::vector<Transform> sampleBoardPoses(const SceneConfig& config, int count,
                                        std::mt19937_64& rng) {
  const vision::CameraIntrinsics& camera = config.true_camera;
  const auto outline = boardOutline(config.target, config.render);
  const Vector3 centre = boardCentre(config.target);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  std::uniform_real_distribution<double> pixel_u(0.0, camera.width - 1.0);
  std::uniform_real_distribution<double> pixel_v(0.0, camera.height - 1.0);
  std::vector<Transform> poses;
  poses.reserve(static_cast<std::size_t>(count));
  constexpr int kAttemptsPerPose = 20000;
  for (int i = 0; i < count; ++i) {
    bool found = false;
    for (int attempt = 0; attempt < kAttemptsPerPose && !found; ++attempt) {
      const double depth = config.working_distance_mm + config.depth_spread_mm * unit(rng);
      // Board centre on the (pinhole) ray of a random pixel: the whole image gets used.
      const Vector3 ray((pixel_u(rng) - camera.cx) / camera.fx,
                        (pixel_v(rng) - camera.cy) / camera.fy, 1.0);
      const double tilt_x = degToRad(config.max_tilt_deg) * unit(rng);
      const double tilt_y = degToRad(config.max_tilt_deg) * unit(rng);
      const double spin = degToRad(config.max_rotation_deg) * unit(rng);
      const Matrix3 r = geometry::rotX(tilt_x) * geometry::rotY(tilt_y) * geometry::rotZ(spin);
      const Transform camera_T_target = makeTransform(r, depth * ray - r * centre);
      if (inView(camera, camera_T_target, outline, config.image_margin_px)) {
        poses.push_back(camera_T_target);
        found = true;
      }
    }
    if (!found) {
      throw std::invalid_argument(
          "generateCell: found no board pose with the whole board inside the image (margin " +
          std::to_string(config.image_margin_px) + " px) at " +
          std::to_string(config.working_distance_mm) + " +- " +
          std::to_string(config.depth_spread_mm) +
          " mm; expected a board that fits the field of view: move it further away, shrink the "
          "tilts or the board, or use a wider lens");
    }
  }
  return poses;
}

void validateConfig(const SceneConfig& c) {
  auto fail = [](const std::string& what) { throw std::invalid_argument("generateCell: " + what); };
  if (c.calibration_samples < 0 || c.validation_samples < 0) {
    fail("sample counts must be >= 0, got " + std::to_string(c.calibration_samples) + " and " +
         std::to_string(c.validation_samples));
  }
  if (c.outliers < 0 || c.outliers > c.calibration_samples) {
    fail("outliers must be in [0, calibration_samples = " + std::to_string(c.calibration_samples) +
         "], got " + std::to_string(c.outliers));
  }
  for (const auto& [name, value] : {std::pair{"robot_noise_mm", c.robot_noise_mm},
                                    {"robot_noise_deg", c.robot_noise_deg},
                                    {"outlier_mm", c.outlier_mm},
                                    {"outlier_deg", c.outlier_deg},
                                    {"depth_spread_mm", c.depth_spread_mm},
                                    {"max_tilt_deg", c.max_tilt_deg},
                                    {"max_rotation_deg", c.max_rotation_deg},
                                    {"image_margin_px", c.image_margin_px}}) {
    if (!(value >= 0) || !std::isfinite(value)) {
      fail(std::string(name) + " must be a finite number >= 0, got " + std::to_string(value));
    }
  }
  if (!(c.working_distance_mm > c.depth_spread_mm)) {
    fail("working_distance_mm must exceed depth_spread_mm, got " +
         std::to_string(c.working_distance_mm) + " and " + std::to_string(c.depth_spread_mm));
  }
  if (c.true_camera.width != c.nominal_camera.width ||
      c.true_camera.height != c.nominal_camera.height) {
    fail("true and nominal cameras must have the same image size");
  }
  (void)sim::boardRectangle(c.target, c.render);  // throws for a target it cannot render
}

std::vector<SyntheticSample> makeSamples(const SceneConfig& config,
                                         const std::vector<Transform>& camera_T_targets,
                                         Stream image_stream) {
  std::vector<SyntheticSample> samples;
  for (std::size_t i = 0; i < camera_T_targets.size(); ++i) {
    SyntheticSample s;
    char name[32];
    std::snprintf(name, sizeof(name), "images/%04zu.png", i + 1);
    s.image = name;
    s.camera_T_target = camera_T_targets[i];
    if (config.mount == geometry::Mount::kEyeToHand) {
      s.base_T_flange_true =
          config.base_T_camera * s.camera_T_target * config.flange_T_target.inverse();
    } else {
      s.base_T_flange_true =
          config.base_T_target * s.camera_T_target.inverse() * config.flange_T_camera.inverse();
    }
    s.base_T_flange_recorded = s.base_T_flange_true;
    s.render_seed = streamSeed(streamSeed(config.seed, image_stream), i);
    samples.push_back(s);
  }
  return samples;
}

// --- text output -----------------------------------------------------------------------------

std::string number(double value, const char* format = "%.17g") {
  char text[64];
  std::snprintf(text, sizeof(text), format, value);
  return text;
}

std::string list(const std::vector<double>& values, const char* format = "%.17g") {
  std::string out = "[";
  for (std::size_t i = 0; i < values.size(); ++i)
    out += (i ? ", " : "") + number(values[i], format);
  return out + "]";
}

std::string cameraYaml(const vision::CameraIntrinsics& c, const std::string& indent) {
  std::ostringstream out;
  out << indent << "width: " << c.width << "\n"
      << indent << "height: " << c.height << "\n"
      << indent << "fx: " << number(c.fx) << "\n"
      << indent << "fy: " << number(c.fy) << "\n"
      << indent << "cx: " << number(c.cx) << "\n"
      << indent << "cy: " << number(c.cy) << "\n"
      << indent
      << "distortion: " << list(std::vector<double>(c.distortion.begin(), c.distortion.end()))
      << "\n"
      << indent << "calibrated: " << (c.calibrated ? "true" : "false") << "\n";
  return out.str();
}

std::string transformYaml(const std::string& key, const Transform& a_T_b) {
  const auto m = geometry::toValues(geometry::PoseConvention::kMatrix, a_T_b);
  const auto p = geometry::toXyzMmRpyDeg(a_T_b);
  return key + ":\n  matrix: " + list(m) + "\n  xyz_mm_rpy_deg: " +
         list({p.x_mm, p.y_mm, p.z_mm, p.roll_deg, p.pitch_deg, p.yaw_deg}, "%.9f") + "\n";
}

std::string posesCsv(const std::vector<SyntheticSample>& samples, bool recorded) {
  std::string out = "image,x,y,z,roll,pitch,yaw\n";
  for (const auto& s : samples) {
    const auto p =
        geometry::toXyzMmRpyDeg(recorded ? s.base_T_flange_recorded : s.base_T_flange_true);
    char line[320];
    std::snprintf(line, sizeof(line), "%s,%.9f,%.9f,%.9f,%.9f,%.9f,%.9f\n", s.image.c_str(), p.x_mm,
                  p.y_mm, p.z_mm, p.roll_deg, p.pitch_deg, p.yaw_deg);
    out += line;
  }
  return out;
}

std::string mountName(geometry::Mount mount) {
  return mount == geometry::Mount::kEyeInHand ? "eye_in_hand" : "eye_to_hand";
}

// An earlier pickcell-synth set: its truth.yaml begins with truthYaml()'s first line.
bool isSyntheticSet(const fs::path& dir) {
  std::ifstream in(dir / "truth.yaml");
  std::string first;
  return std::getline(in, first) && first.rfind(kTruthHeading, 0) == 0;
}

}  // namespace

vision::CameraIntrinsics defaultTrueCamera() {
  vision::CameraIntrinsics c;
  c.width = 1920;
  c.height = 1200;
  c.fx = 2412.0;
  c.fy = 2409.0;
  c.cx = 959.5 + 14.2;
  c.cy = 599.5 - 11.6;
  c.distortion = {-0.1, 0.1, 4e-4, -3e-4, 0.0};
  c.calibrated = true;  // exact values: the truth
  return c;
}

vision::CameraIntrinsics defaultNominalCamera() {
  vision::CameraIntrinsics c;
  c.width = 1920;
  c.height = 1200;
  c.fx = c.fy = 2400.0;
  // Pixel centres are at integers, so the image centre is at (size - 1) / 2.
  c.cx = 959.5;
  c.cy = 599.5;
  c.calibrated = false;
  return c;
}

vision::TargetSpec defaultTarget() {
  vision::TargetSpec t;
  t.type = vision::TargetType::kCirclesAsymmetric;
  t.rows = 9;
  t.cols = 7;
  t.spacing_mm = 20.0;
  t.diameter_mm = 12.0;
  return t;
}

Transform defaultBaseTCamera() {
  // Work area around (650, 150, 300) mm; the camera about 1 m away, above and beside it, so its
  // depth direction is mostly along the base's -y (like the research report's cell).
  const Vector3 work(650, 150, 300);
  return lookAt(work + Vector3(80, 900, 430), work, Vector3(0, 0, -1), 3.0);
}

Transform defaultFlangeTTarget() {
  // Board face away from the flange (target z, into the board, opposite to flange z), 75 mm out,
  // its centre 18 mm off the flange axis, rotated 15 deg about it and tilted 4 deg.
  const Matrix3 r =
      geometry::rotZ(degToRad(15)) * geometry::rotX(degToRad(180)) * geometry::rotY(degToRad(4));
  return makeTransform(r, Vector3(15, -10, 75) - r * boardCentre(defaultTarget()));
}

Transform defaultFlangeTCamera() {
  const Matrix3 r = geometry::rotZ(degToRad(90)) * geometry::rotY(degToRad(-5));
  return makeTransform(r, Vector3(80, 0, 60));
}

Transform defaultBaseTTarget() {
  // Face up on the table: target z (into the board) points down.
  const Matrix3 r = geometry::rotZ(degToRad(20)) * geometry::rotX(degToRad(180));
  return makeTransform(r, Vector3(550, -120, 15));
}

void setImageSize(SceneConfig& config, int width, int height) {
  if (width < 16 || height < 16) {
    throw std::invalid_argument("setImageSize: expected width and height >= 16, got " +
                                std::to_string(width) + "x" + std::to_string(height));
  }
  for (vision::CameraIntrinsics* c : {&config.true_camera, &config.nominal_camera}) {
    const double scale = static_cast<double>(width) / c->width;
    const double off_x = c->cx - (c->width - 1) / 2.0;
    const double off_y = c->cy - (c->height - 1) / 2.0;
    c->fx *= scale;
    c->fy *= scale;
    c->cx = (width - 1) / 2.0 + off_x * scale;
    c->cy = (height - 1) / 2.0 + off_y * scale;
    c->width = width;
    c->height = height;
  }
}

std::vector<Eigen::Vector2d> SyntheticCell::trueImagePoints(const SyntheticSample& sample) const {
  std::vector<Eigen::Vector2d> pixels;
  for (const auto& p : vision::objectPoints(config.target)) {
    pixels.push_back(vision::project(config.true_camera, sample.camera_T_target * p));
  }
  return pixels;
}

SyntheticCell generateCell(const SceneConfig& config) {
  validateConfig(config);
  SyntheticCell cell;
  cell.config = config;
  const bool eye_to_hand = config.mount == geometry::Mount::kEyeToHand;
  cell.robot_T_camera = eye_to_hand ? config.base_T_camera : config.flange_T_camera;
  cell.robot_T_target = eye_to_hand ? config.flange_T_target : config.base_T_target;

  std::mt19937_64 calibration_rng(streamSeed(config.seed, kCalibrationPoses));
  std::mt19937_64 validation_rng(streamSeed(config.seed, kValidationPoses));
  cell.calibration =
      makeSamples(config, sampleBoardPoses(config, config.calibration_samples, calibration_rng),
                  kCalibrationImages);
  cell.validation =
      makeSamples(config, sampleBoardPoses(config, config.validation_samples, validation_rng),
                  kValidationImages);

  // Robot noise on the calibration poses only; validation poses stay exact (the reference).
  std::mt19937_64 noise_rng(streamSeed(config.seed, kRobotNoise));
  std::normal_distribution<double> noise_mm(0.0, 1.0);
  for (auto& s : cell.calibration) {
    Vector3 dt;
    Vector3 dr;
    for (int k = 0; k < 3; ++k) dt[k] = config.robot_noise_mm * noise_mm(noise_rng);
    for (int k = 0; k < 3; ++k) dr[k] = degToRad(config.robot_noise_deg) * noise_mm(noise_rng);
    s.base_T_flange_recorded =
        makeTransform(s.base_T_flange_true.linear() * geometry::fromRotationVector(dr),
                      s.base_T_flange_true.translation() + dt);
  }

  std::mt19937_64 outlier_rng(streamSeed(config.seed, kOutliers));
  std::vector<int> order(static_cast<std::size_t>(config.calibration_samples));
  std::iota(order.begin(), order.end(), 0);
  // Partial Fisher-Yates with our own index draws, for the same picks on any standard library.
  for (int k = 0; k < config.outliers; ++k) {
    const auto remaining = static_cast<std::uint64_t>(config.calibration_samples - k);
    const auto pick =
        static_cast<std::size_t>(k) + static_cast<std::size_t>(outlier_rng() % remaining);
    std::swap(order[static_cast<std::size_t>(k)], order[pick]);
  }
  cell.outlier_indices.assign(order.begin(), order.begin() + config.outliers);
  std::sort(cell.outlier_indices.begin(), cell.outlier_indices.end());
  for (int index : cell.outlier_indices) {
    auto& s = cell.calibration[static_cast<std::size_t>(index)];
    s.outlier = true;
    const Vector3 direction = randomUnitVector(outlier_rng);
    const Vector3 axis = randomUnitVector(outlier_rng);
    s.base_T_flange_recorded =
        makeTransform(s.base_T_flange_recorded.linear() *
                          geometry::fromRotationVector(axis * degToRad(config.outlier_deg)),
                      s.base_T_flange_recorded.translation() + config.outlier_mm * direction);
  }
  return cell;
}

CellRenderer::CellRenderer(const SyntheticCell& cell)
    : rays_(cell.config.true_camera), target_(cell.config.target), options_(cell.config.render) {}

cv::Mat CellRenderer::render(const SyntheticSample& sample) const {
  std::mt19937_64 rng(sample.render_seed);
  return sim::renderTarget(rays_, target_, sample.camera_T_target, options_, rng);
}

std::string truthYaml(const SyntheticCell& cell) {
  const SceneConfig& c = cell.config;
  const bool eye_to_hand = c.mount == geometry::Mount::kEyeToHand;
  std::ostringstream out;
  out << kTruthHeading << " mm and degrees.\n"
      << "mount: " << mountName(c.mount) << "\n"
      << "seed: " << c.seed << "\n"
      << transformYaml(eye_to_hand ? "base_T_camera" : "flange_T_camera", cell.robot_T_camera)
      << transformYaml(eye_to_hand ? "flange_T_target" : "base_T_target", cell.robot_T_target)
      << "# The true lens (the images are rendered with it), in camera.yaml's keys.\n"
      << "camera:\n"
      << cameraYaml(c.true_camera, "  ")
      << "# What calibration/camera.yaml and validation/camera.yaml hold.\n"
      << "nominal_camera:\n"
      << cameraYaml(c.nominal_camera, "  ")
      << "# Recorded calibration poses = true poses with translation noise along the base axes "
         "and\n"
      << "# rotation noise about the flange axes (recorded = true * Exp(w)), 1 sigma per axis.\n"
      << "robot_noise:\n"
      << "  sigma_mm: " << number(c.robot_noise_mm) << "\n"
      << "  sigma_deg: " << number(c.robot_noise_deg) << "\n"
      << "outliers:\n"
      << "  translation_mm: " << number(c.outlier_mm) << "\n"
      << "  rotation_deg: " << number(c.outlier_deg) << "\n"
      << "  # 0-based rows of calibration/poses.csv\n"
      << "  indices: [";
  for (std::size_t i = 0; i < cell.outlier_indices.size(); ++i) {
    out << (i ? ", " : "") << cell.outlier_indices[i];
  }
  out << "]\n  images: [";
  for (std::size_t i = 0; i < cell.outlier_indices.size(); ++i) {
    out << (i ? ", " : "")
        << cell.calibration[static_cast<std::size_t>(cell.outlier_indices[i])].image;
  }
  out << "]\n"
      << "calibration_samples: " << cell.calibration.size() << "\n"
      << "# validation/poses.csv holds the EXACT true flange poses (the reference measurement).\n"
      << "validation_samples: " << cell.validation.size() << "\n"
      << "image_noise_sigma: " << number(c.render.noise_sigma) << "\n"
      << "blur_sigma_px: " << number(c.render.blur_sigma_px) << "\n"
      << "light_on_dark: " << (c.render.light_on_dark ? "true" : "false") << "\n";
  return out.str();
}

namespace {

// The whole set into `out` (a new, empty directory): the settings files, then the images on
// `thread_count` workers.
void writeFiles(const SyntheticCell& cell, const fs::path& out, int thread_count) {
  const SceneConfig& c = cell.config;
  const std::string truth = truthYaml(cell);
  const std::string target = vision::targetYaml(c.target);
  const std::string dataset = "mount: " + mountName(c.mount) + "\npose_format: xyz_mm_rpy_deg\n";

  struct Job {
    const SyntheticSample* sample;
    fs::path path;
  };
  std::vector<Job> jobs;
  for (const auto& [name, samples] :
       {std::pair{"calibration", &cell.calibration}, {"validation", &cell.validation}}) {
    const fs::path dir = out / name;
    io::createDirectoriesDurably(dir / "images");
    io::writeFileAtomically(dir / "target.yaml", target);
    io::writeFileAtomically(dir / "camera.yaml", cameraYaml(c.nominal_camera, ""));
    io::writeFileAtomically(dir / "dataset.yaml", dataset);
    io::writeFileAtomically(dir / "truth.yaml", truth);
    io::writeFileAtomically(dir / "poses.csv", posesCsv(*samples, true));
    // The exact poses beside the recorded ones, for checking the robot noise offline.
    io::writeFileAtomically(dir / "true_poses.csv", posesCsv(*samples, false));
    for (const auto& s : *samples) jobs.push_back({&s, dir / s.image});
  }
  io::writeFileAtomically(out / "truth.yaml", truth);

  const CellRenderer renderer(cell);
  const unsigned hardware = std::max(1u, std::thread::hardware_concurrency());
  const auto workers = std::min<std::size_t>(
      jobs.size(), thread_count > 0 ? static_cast<std::size_t>(thread_count) : hardware);
  std::atomic<std::size_t> next{0};
  std::mutex failure_mutex;
  std::exception_ptr failure;
  auto work = [&] {
    for (;;) {
      const std::size_t i = next++;
      if (i >= jobs.size()) return;
      try {
        const cv::Mat image = renderer.render(*jobs[i].sample);
        std::vector<unsigned char> png;
        if (!cv::imencode(".png", image, png)) {
          throw InputError(jobs[i].path.string(), 0, "", "cannot be encoded as PNG");
        }
        io::writeFileAtomically(
            jobs[i].path, std::string_view(reinterpret_cast<const char*>(png.data()), png.size()));
      } catch (...) {
        const std::lock_guard<std::mutex> lock(failure_mutex);
        if (!failure) failure = std::current_exception();
        next = jobs.size();
        return;
      }
    }
  };
  std::vector<std::thread> threads;
  for (std::size_t k = 1; k < workers; ++k) threads.emplace_back(work);
  work();
  for (auto& t : threads) t.join();
  if (failure) std::rethrow_exception(failure);
}

}  // namespace

void checkDatasetOutput(const fs::path& out, bool replace) {
  io::checkOutputDirectory(out, replace, "replace it as a whole");
  std::error_code ec;
  if (replace && fs::is_directory(out, ec) && !fs::is_empty(out, ec) && !isSyntheticSet(out)) {
    throw InputError(out.string(), 0, "",
                     "holds files, but no truth.yaml of pickcell-synth: --force replaces only an "
                     "earlier set; give a new or empty directory");
  }
}

void writeDataset(const SyntheticCell& cell, const fs::path& out, const WriteOptions& options) {
  checkDatasetOutput(out, options.replace);
  io::replaceDirectory(out, [&](const fs::path& dir) { writeFiles(cell, dir, options.threads); });
}

}  // namespace pickcell::sim
