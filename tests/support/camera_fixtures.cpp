#include "support/camera_fixtures.hpp"

#include <limits>
#include <random>

#include <opencv2/imgproc.hpp>

#include "vision/camera_model.hpp"

namespace pickcell::camera::testing {

std::vector<Eigen::Vector2d> darkBlobCentroids(const cv::Mat& grey, int min_area) {
  // Features are rendered at 30, the background at 60 and the board at 210: 45 separates them.
  cv::Mat mask = grey < 45;
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(mask, labels, stats, centroids, 8, CV_32S);
  std::vector<Eigen::Vector2d> result;
  for (int i = 1; i < n; ++i) {
    if (stats.at<int>(i, cv::CC_STAT_AREA) < min_area) continue;
    // Weighted by darkness so the anti-aliased rim counts in proportion.
    double sw = 0, sx = 0, sy = 0;
    const int x0 = stats.at<int>(i, cv::CC_STAT_LEFT) - 2,
              y0 = stats.at<int>(i, cv::CC_STAT_TOP) - 2;
    const int x1 = x0 + stats.at<int>(i, cv::CC_STAT_WIDTH) + 4;
    const int y1 = y0 + stats.at<int>(i, cv::CC_STAT_HEIGHT) + 4;
    for (int y = std::max(0, y0); y < std::min(grey.rows, y1); ++y) {
      for (int x = std::max(0, x0); x < std::min(grey.cols, x1); ++x) {
        const double w = std::max(0.0, 210.0 - grey.at<unsigned char>(y, x));
        sw += w;
        sx += w * x;
        sy += w * y;
      }
    }
    result.emplace_back(sx / sw, sy / sw);
  }
  return result;
}

double worstCentroidError(const cv::Mat& image, const vision::CameraIntrinsics& camera,
                          const vision::TargetSpec& target,
                          const geometry::Transform& camera_T_target) {
  const auto blobs = darkBlobCentroids(image);
  const auto points = vision::objectPoints(target);
  if (blobs.size() != points.size()) return -1;
  double worst = 0;
  for (const auto& p : points) {
    const Eigen::Vector2d expected = vision::project(camera, camera_T_target * p);
    double best = std::numeric_limits<double>::infinity();
    for (const auto& b : blobs) best = std::min(best, (b - expected).norm());
    worst = std::max(worst, best);
  }
  return worst;
}

std::filesystem::path freshTempDir(const std::string& name) {
  std::random_device rd;
  const auto dir = std::filesystem::temp_directory_path() /
                   ("pickcell_camera_" + name + "_" + std::to_string(rd()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

}  // namespace pickcell::camera::testing
