// The detection benchmark (a program, not a test): single-threaded detection time per 1920 x 1200
// image for chessboards and circle grids at varied poses and lens distortion, for images without
// the target, and for ViSP's real images; found counts and point errors against the renderer's
// truth, next to the slow thorough search (DetectorOptions::coarse_to_fine = false).
//
//   pickcell-bench-detection [--poses N] [--quick] [--verbose]
//
// --quick skips the slow search (and so the found-count comparison, about 2 minutes of it).
// Exits 1 when the coarse-to-fine search finds fewer boards than the slow one, or a point is
// further than 0.5 px from the truth.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <random>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "geometry/transform.hpp"
#include "sim/render.hpp"
#include "support/test_scenes.hpp"
#include "vision/camera_model.hpp"
#include "vision/detector.hpp"
#include "vision/target.hpp"

namespace pickcell::bench {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;
using geometry::Transform;
using vision::TargetSpec;
using vision::TargetType;

struct Args {
  int poses = 12;
  bool quick = false;
  bool verbose = false;  // one line per image
};


Args parseArgs(int argc, char** argv) {
  Args args;
  for (int i = 1; i < argc; ++i) {
    const std::string flag = argv[i];
    if (flag == "--quick") {
      args.quick = true;
    } else if (flag == "--verbose") {
      args.verbose = true;
    } else if (flag == "--poses" && i + 1 < argc) {
      char* end = nullptr;
      const long n = std::strtol(argv[++i], &end, 10);
      if (*end != '\0' || n < 1 || n > 1000) {
        std::fprintf(stderr, "pickcell-bench-detection: error: --poses expects 1..1000, got '%s'\n",
                     argv[i]);
        std::exit(2);
      }
      args.poses = static_cast<int>(n);
    } else {
      std::fprintf(stderr,
                   "pickcell-bench-detection: error: unknown option '%s' (--poses N, --quick, --verbose)\n",
                   flag.c_str());
      std::exit(2);
    }
  }
  return args;
}

// Wall and thread-CPU milliseconds of one call.
struct Timing {
  double wall_ms = 0;
  double cpu_ms = 0;
};

double threadCpuMs() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return 1e3 * static_cast<double>(t.tv_sec) + 1e-6 * static_cast<double>(t.tv_nsec);
}

vision::Detection timedDetect(const cv::Mat& image, const TargetSpec& t,
                              const vision::DetectorOptions& options, Timing* timing) {
  const double cpu0 = threadCpuMs();
  const auto wall0 = std::chrono::steady_clock::now();
  vision::Detection d = vision::detectTarget(image, t, options);
  timing->wall_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - wall0).count();
  timing->cpu_ms = threadCpuMs() - cpu0;
  return d;
}

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const auto k = static_cast<std::size_t>(std::ceil(q * static_cast<double>(v.size())) - 1);
  return v[std::min(k, v.size() - 1)];
}

// The true image of every feature point: a chessboard corner's projection, a circle's disk
// centroid (a polygon of projected boundary points: what a centre detector measures).
std::vector<Vector2d> truthOf(const vision::CameraIntrinsics& camera, const TargetSpec& t,
                              const Transform& camera_T_target) {
  std::vector<Vector2d> out;
  for (const Vector3d& p : vision::objectPoints(t)) {
    if (t.type == TargetType::kChessboard) {
      out.push_back(vision::project(camera, camera_T_target * p));
      continue;
    }
    constexpr int kN = 240;
    double area = 0;
    Vector2d sum = Vector2d::Zero();
    Vector2d prev;
    for (int k = 0; k <= kN; ++k) {
      const double a = 2.0 * geometry::kPi * k / kN;
      const Vector3d rim =
          p + 0.5 * t.diameter_mm * Vector3d(std::cos(a), std::sin(a), 0.0);
      const Vector2d q = vision::project(camera, camera_T_target * rim);
      if (k > 0) {
        const double cross = prev.x() * q.y() - q.x() * prev.y();
        area += cross;
        sum += (prev + q) * cross;
      }
      prev = q;
    }
    out.push_back(sum / (3.0 * area));
  }
  return out;
}

// Worst distance of a detection's points to the truth; infinity when not found.
double worstError(const vision::Detection& d, const std::vector<Vector2d>& truth, double* rms) {
  if (!d.found || d.image_points.size() != truth.size()) return INFINITY;
  double worst = 0;
  double sum = 0;
  for (std::size_t k = 0; k < d.image_points.size(); ++k) {
    const double e =
        (d.image_points[k] - truth[static_cast<std::size_t>(d.object_indices[k])]).norm();
    worst = std::max(worst, e);
    sum += e * e;
  }
  *rms = std::sqrt(sum / static_cast<double>(truth.size()));
  return worst;
}

struct CaseResult {
  std::string name;
  int images = 0;
  int found = 0;
  int found_slow = -1;  // -1: not run
  int accurate = 0;     // found with every point within 0.5 px of the truth
  std::vector<double> wall_ms, cpu_ms, slow_wall_ms;
  double rms_sum = 0, worst = 0, slow_rms_sum = 0;
  int slow_accurate = 0;
  bool verbose = false;  // print every image
};

void printHeader() {
  std::printf("%-44s %6s %6s %6s %7s %7s %7s %8s %9s %9s\n", "case", "images", "found", "slow",
              "p50 ms", "p99 ms", "max ms", "p50 cpu", "rms px", "worst px");
}

void printRow(const CaseResult& r) {
  const int with_truth = std::max(r.accurate, 1);
  char slow[16];
  std::snprintf(slow, sizeof slow, r.found_slow < 0 ? "-" : "%d", r.found_slow);
  std::printf("%-44s %6d %6d %6s %7.1f %7.1f %7.1f %8.1f %9.4f %9.4f\n", r.name.c_str(), r.images,
              r.found, slow, percentile(r.wall_ms, 0.5), percentile(r.wall_ms, 0.99),
              percentile(r.wall_ms, 1.0), percentile(r.cpu_ms, 0.5), r.rms_sum / with_truth,
              r.worst);
  if (!r.slow_wall_ms.empty()) {
    std::printf("%-44s %6s %6s %6s %7.1f %7.1f %7.1f %8s %9.4f\n", "    slow thorough search", "",
                "", "", percentile(r.slow_wall_ms, 0.5), percentile(r.slow_wall_ms, 0.99),
                percentile(r.slow_wall_ms, 1.0), "",
                r.slow_rms_sum / std::max(r.slow_accurate, 1));
  }
}

// One image through both searches; `truth` empty for an image without the target.
void measure(const cv::Mat& image, const TargetSpec& t, const std::vector<Vector2d>& truth,
             bool run_slow, CaseResult* r) {
  vision::DetectorOptions fast;
  vision::DetectorOptions slow;
  slow.coarse_to_fine = false;
  Timing timing;
  const vision::Detection d = timedDetect(image, t, fast, &timing);
  if (r->verbose) {
    std::printf("  %s #%d: %s, %.1f ms (cpu %.1f) %s\n", r->name.c_str(), r->images,
                d.found ? "found" : "not found", timing.wall_ms, timing.cpu_ms, d.failure.c_str());
  }
  ++r->images;
  r->wall_ms.push_back(timing.wall_ms);
  r->cpu_ms.push_back(timing.cpu_ms);
  r->found += d.found ? 1 : 0;
  double rms = 0;
  if (!truth.empty()) {
    const double worst = worstError(d, truth, &rms);
    if (worst < 0.5) {
      ++r->accurate;
      r->rms_sum += rms;
      r->worst = std::max(r->worst, worst);
    }
  }
  if (!run_slow) return;
  if (r->found_slow < 0) r->found_slow = 0;
  const vision::Detection s = timedDetect(image, t, slow, &timing);
  r->slow_wall_ms.push_back(timing.wall_ms);
  r->found_slow += s.found ? 1 : 0;
  if (!truth.empty() && worstError(s, truth, &rms) < 0.5) {
    ++r->slow_accurate;
    r->slow_rms_sum += rms;
  }
}

Vector3d boardCentre(const TargetSpec& t) {
  Vector3d c = Vector3d::Zero();
  for (const auto& p : vision::objectPoints(t)) c += p;
  return c / static_cast<double>(t.pointCount());
}

// Pose k of n: distance, roll, tilt and position in the view spread over their ranges (a fixed
// low-discrepancy sequence, the same on every run).
Transform poseOf(const TargetSpec& t, int k, int n, double near_mm, double far_mm,
                 double max_roll_deg, const vision::CameraIntrinsics& camera) {
  const auto frac = [&](double golden) {
    return std::fmod(0.5 + golden * static_cast<double>(k), 1.0);
  };
  const double distance = near_mm + (far_mm - near_mm) * (n > 1 ? k / (n - 1.0) : 0.5);
  const double roll = max_roll_deg * (2.0 * frac(0.6180339887) - 1.0);
  const double tilt = 40.0 * frac(0.4142135624);
  const double axis = 360.0 * frac(0.7320508076);
  // The board centre anywhere in the middle half of the view.
  const double x = (frac(0.2360679775) - 0.5) * 0.5 * distance * camera.width / camera.fx;
  const double y = (frac(0.8284271247) - 0.5) * 0.5 * distance * camera.height / camera.fy;
  using geometry::degToRad;
  const geometry::Matrix3 r = geometry::rotZ(degToRad(roll)) * geometry::rotZ(degToRad(axis)) *
                              geometry::rotX(degToRad(tilt)) * geometry::rotZ(-degToRad(axis));
  return geometry::makeTransform(r, Vector3d(x, y, distance)) *
         geometry::makeTransform(geometry::Matrix3::Identity(), -boardCentre(t));
}

struct BoardCase {
  const char* name;
  TargetSpec target;
  double near_mm, far_mm, max_roll_deg;
};

struct Lens {
  const char* name;
  vision::CameraIntrinsics camera;
  double distance_scale;  // a wider lens sees the board larger: keep it in the frame
};

std::vector<CaseResult> runBoards(const Args& args, std::mt19937_64& rng) {
  using testing::makeGrid;
  const std::vector<BoardCase> boards = {
      {"chessboard 10 x 7", makeGrid(TargetType::kChessboard, 7, 10, 25.0), 650, 1800, 40},
      {"chessboard 17 x 12", makeGrid(TargetType::kChessboard, 12, 17, 16.0), 650, 1700, 40},
      {"circles asymmetric 4 x 11", testing::asymmetricGrid(), 450, 1500, 40},
      {"circles symmetric 9 x 6", makeGrid(TargetType::kCirclesSymmetric, 6, 9, 22.0, 11.0), 450,
       1500, 40}};
  const std::vector<Lens> lenses = {
      {"k1 -0.1", testing::makeCamera(1920, 1200, 1800, 1800, 958, 603, {-0.1, 0.02, 0, 0, 0}),
       1.0},
      {"k1 -0.3", testing::makeCamera(1920, 1200, 1900, 1900, 962, 598, {-0.3, 0.0, 0, 0, 0}),
       1.0}};
  std::vector<CaseResult> results;
  for (const BoardCase& b : boards) {
    for (const Lens& l : lenses) {
      const sim::PixelRayGrid rays(l.camera);
      CaseResult r;
      r.verbose = args.verbose;
      r.name = std::string(b.name) + ", " + l.name;
      for (int k = 0; k < args.poses; ++k) {
        const Transform pose = poseOf(b.target, k, args.poses, l.distance_scale * b.near_mm,
                                      l.distance_scale * b.far_mm, b.max_roll_deg, l.camera);
        sim::RenderOptions o;
        o.light_on_dark = (k % 4 == 3);  // every fourth print inverted
        const cv::Mat image = sim::renderTarget(rays, b.target, pose, o, rng);
        measure(image, b.target, truthOf(l.camera, b.target, pose), !args.quick, &r);
      }
      printRow(r);
      std::fflush(stdout);
      results.push_back(r);
    }
  }
  return results;
}

std::string vispImage(const char* folder, int n) {
  return std::string(PICKCELL_SOURCE_DIR) + "/tests/data/visp/" + folder + "/franka_image-" +
         std::to_string(n) + ".png";
}

// The images without the target: an empty rendered scene (a board far outside the view), sensor
// noise, the other kind of target, and ViSP's real eye-to-hand images (a robot cell, an AprilTag).
std::vector<cv::Mat> emptyScenes(const TargetSpec& wanted, std::mt19937_64& rng) {
  std::vector<cv::Mat> out;
  const vision::CameraIntrinsics camera =
      testing::makeCamera(1920, 1200, 1800, 1800, 958, 603, {-0.1, 0.02, 0, 0, 0});
  const sim::PixelRayGrid rays(camera);
  // (A chessboard's dark squares are a staggered grid of blobs: a large one passes for an
  // asymmetric circle grid, so the circle searches get a small one as clutter.)
  const TargetSpec other = wanted.type == TargetType::kChessboard
                               ? testing::asymmetricGrid()
                               : testing::makeGrid(TargetType::kChessboard, 3, 4, 30.0);
  sim::RenderOptions o;
  const Transform away = geometry::makeTransform(geometry::Matrix3::Identity(), {5000, 0, 800});
  out.push_back(sim::renderTarget(rays, other, away, o, rng));
  sim::RenderOptions noisy = o;
  noisy.noise_sigma = 6.0;
  out.push_back(sim::renderTarget(rays, other, away, noisy, rng));
  for (int k = 0; k < 2; ++k) {
    out.push_back(sim::renderTarget(rays, other, poseOf(other, k, 2, 500, 900, 30, camera), o, rng));
  }
  for (int n = 1; n <= 4; ++n) {
    const cv::Mat real = cv::imread(vispImage("data-eye-to-hand", n), cv::IMREAD_GRAYSCALE);
    if (real.empty()) continue;
    cv::Mat large;
    cv::resize(real, large, cv::Size(1920, 1440), 0, 0, cv::INTER_LINEAR);
    out.push_back(large(cv::Rect(0, 120, 1920, 1200)).clone());
    out.push_back(real);
  }
  return out;
}

std::vector<CaseResult> runEmpty(const Args& args, std::mt19937_64& rng) {
  std::vector<CaseResult> results;
  for (const TargetSpec& t : {testing::makeGrid(TargetType::kChessboard, 7, 10, 25.0),
                              testing::makeGrid(TargetType::kChessboard, 12, 17, 16.0),
                              testing::asymmetricGrid(),
                              testing::makeGrid(TargetType::kCirclesSymmetric, 6, 9, 22.0, 11.0)}) {
    CaseResult r;
    r.verbose = args.verbose;
    r.name = "no target: " + std::string(vision::targetTypeName(t.type)) + " " +
             std::to_string(t.cols) + " x " + std::to_string(t.rows) + " wanted";
    for (const cv::Mat& image : emptyScenes(t, rng)) measure(image, t, {}, !args.quick, &r);
    printRow(r);
    std::fflush(stdout);
    results.push_back(r);
  }
  return results;
}

// ViSP's eye-in-hand chessboard views (640 x 480): time, and the points against the slow search.
CaseResult runVisp(const Args& args) {
  const TargetSpec t = testing::makeGrid(TargetType::kChessboard, 6, 9, 23.6);
  CaseResult r;
  r.verbose = args.verbose;
  r.name = "ViSP eye-in-hand chessboard 9 x 6 (real)";
  double largest = 0;
  for (int n = 1; n <= 8; ++n) {
    const cv::Mat image = cv::imread(vispImage("data-eye-in-hand", n), cv::IMREAD_GRAYSCALE);
    if (image.empty()) {
      std::fprintf(stderr, "pickcell-bench-detection: error: cannot read %s\n",
                   vispImage("data-eye-in-hand", n).c_str());
      std::exit(2);
    }
    measure(image, t, {}, false, &r);
    vision::DetectorOptions slow;
    slow.coarse_to_fine = false;
    Timing timing;
    const vision::Detection s = timedDetect(image, t, slow, &timing);
    const vision::Detection d = vision::detectTarget(image, t);
    if (args.verbose && d.found && s.found) {
      double worst = 0;
      for (std::size_t k = 0; k < d.image_points.size(); ++k) {
        worst = std::max(worst, (d.image_points[k] - s.image_points[k]).norm());
      }
      std::printf("    image %d: %.3f px from the slow search's points\n", n, worst);
    }
    r.slow_wall_ms.push_back(timing.wall_ms);
    r.found_slow = std::max(r.found_slow, 0) + (s.found ? 1 : 0);
    if (d.found && s.found) {
      for (std::size_t k = 0; k < d.image_points.size(); ++k) {
        largest = std::max(largest, (d.image_points[k] - s.image_points[k]).norm());
      }
    }
  }
  printRow(r);
  std::printf("    largest difference to the slow search's points: %.3f px\n", largest);
  return r;
}

}  // namespace
}  // namespace pickcell::bench

int main(int argc, char** argv) {
  using namespace pickcell::bench;
  const Args args = parseArgs(argc, argv);
  // The pick cycle's budget is for one thread.
  cv::setNumThreads(1);
  std::mt19937_64 rng(2024);
  std::printf("pickcell-bench-detection: %d poses per case, 1 OpenCV thread%s\n", args.poses,
              args.quick ? ", coarse-to-fine search only" : "");
  std::printf("(found: coarse to fine; slow: the thorough search alone; rms/worst: points vs the "
              "renderer's truth, over the boards found within 0.5 px)\n");
  printHeader();
  std::vector<CaseResult> all = runBoards(args, rng);
  const std::vector<CaseResult> empty = runEmpty(args, rng);
  all.insert(all.end(), empty.begin(), empty.end());
  all.push_back(runVisp(args));
  int status = 0;
  for (const CaseResult& r : all) {
    const bool is_empty = r.name.rfind("no target", 0) == 0;
    if (r.found_slow >= 0 && r.found < r.found_slow && !is_empty) {
      std::printf("REGRESSION: %s: %d found, the slow search finds %d\n", r.name.c_str(), r.found,
                  r.found_slow);
      status = 1;
    }
    if (!is_empty && r.accurate < r.found && r.name.find("ViSP") == std::string::npos) {
      std::printf("INACCURATE: %s: %d of %d found boards have a point over 0.5 px off\n",
                  r.name.c_str(), r.found - r.accurate, r.found);
      status = 1;
    }
    if (is_empty && r.found > 0) {
      std::printf("FALSE DETECTION: %s: %d\n", r.name.c_str(), r.found);
      status = 1;
    }
  }
  return status;
}
