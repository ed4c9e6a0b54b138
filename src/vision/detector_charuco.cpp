// ChArUco corners through OpenCV 4.6's aruco module: the markers identify the board's squares,
// the chessboard corners between them are interpolated from the markers and refined to sub-pixel
// accuracy. Every corner carries its id, so partial views are as good as full ones.
#include <algorithm>
#include <cmath>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/aruco.hpp>
#include <opencv2/aruco/charuco.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "io/count_text.hpp"
#include "vision/detector_internal.hpp"

namespace pickcell::vision::internal {
namespace {

// Fewer corners than this give a pose, but one too weak to calibrate with.
constexpr int kMinCorners = 6;
// A corner's window: the detected corners up to this many squares away along each axis.
constexpr int kWindowSquares = 2;
// Detected markers within this distance (pixels) of where the board says a missing one is are
// taken as that marker (refineDetectedMarkers).
constexpr float kRecoverDistancePx = 10.0f;
// Corner refinement windows larger than this add time, not accuracy.
constexpr int kMaxHalfWindowPx = 12;

struct Markers {
  std::vector<std::vector<cv::Point2f>> corners;
  std::vector<int> ids;
  std::vector<std::vector<cv::Point2f>> rejected;
};

// Why `target` cannot be a ChArUco board (empty when it can).
std::string targetProblem(const TargetSpec& target, const std::optional<ArucoDictionary>& dict) {
  if (!dict) {
    return "unknown ArUco dictionary '" + target.dictionary + "' (expected one of " +
           arucoDictionaryNames() + ")";
  }
  if (!(target.spacing_mm > 0) || !(target.marker_mm > 0) ||
      !(target.marker_mm < target.spacing_mm)) {
    return "charuco target needs 0 < marker_mm < square_mm";
  }
  if (dict->markers < charucoMarkerCount(target)) {
    return "dictionary " + target.dictionary + " has fewer markers than the board";
  }
  return {};
}

cv::Ptr<cv::aruco::DetectorParameters> detectorParameters() {
  cv::Ptr<cv::aruco::DetectorParameters> p = cv::aruco::DetectorParameters::create();
  // Marker corners only seed the chessboard corners, which are refined on their own.
  p->cornerRefinementMethod = cv::aruco::CORNER_REFINE_NONE;
  // Light-on-dark boards in the same pass (about the cost of a second one saved).
  p->detectInvertedMarker = true;
  return p;
}

// The board's markers in `image`: detected, then the missing ones looked for where the board
// layout puts them. Ids not on the board are dropped.
Markers findMarkers(const cv::Mat& image, const cv::Ptr<cv::aruco::CharucoBoard>& board) {
  const cv::Ptr<cv::aruco::DetectorParameters> params = detectorParameters();
  Markers m;
  cv::aruco::detectMarkers(image, board->dictionary, m.corners, m.ids, params, m.rejected);
  const int on_board = static_cast<int>(board->ids.size());
  Markers kept;
  for (std::size_t k = 0; k < m.ids.size(); ++k) {
    if (m.ids[k] >= 0 && m.ids[k] < on_board) {
      kept.corners.push_back(m.corners[k]);
      kept.ids.push_back(m.ids[k]);
    }
  }
  kept.rejected = std::move(m.rejected);
  if (kept.ids.size() >= 2) {
    cv::aruco::refineDetectedMarkers(image, board, kept.corners, kept.ids, kept.rejected,
                                     cv::noArray(), cv::noArray(), kRecoverDistancePx, 3.0f, true,
                                     cv::noArray(), params);
  }
  return kept;
}

// A marker id seen more than once (two boards, or a misread), or -1.
int repeatedId(const std::vector<int>& ids) {
  std::map<int, int> count;
  for (const int id : ids) {
    if (++count[id] > 1) return id;
  }
  return -1;
}

struct Corners {
  std::vector<cv::Point2f> points;
  std::vector<int> ids;
};

// Drops corners that do not fit their neighbours: the homography of the detected corners in the
// window around a corner (itself left out) must predict it to within kMaxLocalLayoutRatio of the
// local square size. Lens distortion keeps such a window close to a homography; a corner refined
// onto the wrong feature does not. Corners with too few neighbours to judge are kept.
Corners consistentCorners(const Corners& in, const TargetSpec& target, int* dropped) {
  std::map<int, std::size_t> by_id;
  for (std::size_t k = 0; k < in.ids.size(); ++k) by_id[in.ids[k]] = k;
  Corners out;
  for (std::size_t k = 0; k < in.ids.size(); ++k) {
    const int row = in.ids[k] / target.cols;
    const int col = in.ids[k] % target.cols;
    std::vector<Eigen::Vector2d> board;
    std::vector<Eigen::Vector2d> image;
    for (int r = row - kWindowSquares; r <= row + kWindowSquares; ++r) {
      for (int c = col - kWindowSquares; c <= col + kWindowSquares; ++c) {
        if (r < 0 || c < 0 || r >= target.rows || c >= target.cols || (r == row && c == col)) {
          continue;
        }
        const auto it = by_id.find(r * target.cols + c);
        if (it == by_id.end()) continue;
        board.emplace_back(c, r);
        image.emplace_back(in.points[it->second].x, in.points[it->second].y);
      }
    }
    Eigen::Matrix3d h;
    bool keep = true;
    if (board.size() >= 6 && fitHomography(board, image, &h)) {
      const Eigen::Vector3d p = h * Eigen::Vector3d(col, row, 1);
      const Eigen::Vector3d px = h * Eigen::Vector3d(col + 1, row, 1);
      const Eigen::Vector3d py = h * Eigen::Vector3d(col, row + 1, 1);
      const Eigen::Vector2d predicted = p.hnormalized();
      const double square_px =
          std::min((px.hnormalized() - predicted).norm(), (py.hnormalized() - predicted).norm());
      const Eigen::Vector2d seen(in.points[k].x, in.points[k].y);
      keep = (seen - predicted).norm() <= kMaxLocalLayoutRatio * square_px;
    }
    if (keep) {
      out.points.push_back(in.points[k]);
      out.ids.push_back(in.ids[k]);
    } else {
      ++*dropped;
    }
  }
  return out;
}

// The image size of a square at each corner: the distance to its nearest detected neighbour
// along a board axis (the shorter one under foreshortening); the median where none is detected.
std::vector<double> squareSizes(const Corners& c, const TargetSpec& target) {
  std::map<int, std::size_t> by_id;
  for (std::size_t k = 0; k < c.ids.size(); ++k) by_id[c.ids[k]] = k;
  std::vector<double> sizes(c.ids.size(), 0.0);
  std::vector<double> known;
  for (std::size_t k = 0; k < c.ids.size(); ++k) {
    const int row = c.ids[k] / target.cols;
    const int col = c.ids[k] % target.cols;
    double best = 0;
    for (const auto& [dr, dc] : {std::pair{0, 1}, {0, -1}, {1, 0}, {-1, 0}}) {
      const int r = row + dr, cc = col + dc;
      if (r < 0 || cc < 0 || r >= target.rows || cc >= target.cols) continue;
      const auto it = by_id.find(r * target.cols + cc);
      if (it == by_id.end()) continue;
      const double d = cv::norm(c.points[k] - c.points[it->second]);
      best = best > 0 ? std::min(best, d) : d;
    }
    sizes[k] = best;
    if (best > 0) known.push_back(best);
  }
  if (known.empty()) return sizes;
  std::nth_element(known.begin(), known.begin() + static_cast<long>(known.size() / 2), known.end());
  for (double& size : sizes) size = size > 0 ? size : known[known.size() / 2];
  return sizes;
}

// Sub-pixel refinement of the interpolated corners: OpenCV 4.6's interpolateCornersCharuco
// returns them unrefined, about half a pixel off (measured on rendered boards). Each window stays
// inside the gap between the corner and its markers' corners, so only the two square edges
// through the corner are in it. Corners too close to the image border or that move more than
// half their window (onto another feature) are dropped.
Corners refineCorners(const cv::Mat& image, const Corners& in, const TargetSpec& target,
                      int* dropped) {
  const std::vector<double> sizes = squareSizes(in, target);
  const double gap_ratio = (target.spacing_mm - target.marker_mm) / (2 * target.spacing_mm);
  const cv::TermCriteria stop(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 40, 1e-3);
  Corners out;
  for (std::size_t k = 0; k < in.ids.size(); ++k) {
    const int half = std::clamp(static_cast<int>(0.8 * gap_ratio * sizes[k]), 2, kMaxHalfWindowPx);
    const cv::Point2f start = in.points[k];
    const cv::Rect inside(half + 1, half + 1, image.cols - 2 * half - 2, image.rows - 2 * half - 2);
    std::vector<cv::Point2f> point = {start};
    if (inside.contains(start)) {
      cv::cornerSubPix(image, point, cv::Size(half, half), cv::Size(-1, -1), stop);
    }
    if (!inside.contains(point[0]) || cv::norm(point[0] - start) > 0.5 * half) {
      ++*dropped;
      continue;
    }
    out.points.push_back(point[0]);
    out.ids.push_back(in.ids[k]);
  }
  return out;
}

// Corners interpolated from `markers` (sub-pixel), checked; the detection or why there is none.
Detection cornersFromMarkers(const cv::Mat& image, const Markers& markers,
                             const cv::Ptr<cv::aruco::CharucoBoard>& board,
                             const TargetSpec& target) {
  Detection d;
  if (const int id = repeatedId(markers.ids); id >= 0) {
    d.failure = "marker id " + std::to_string(id) + " of " + target.dictionary +
                " seen more than once (two boards in view?)";
    return d;
  }
  if (markers.ids.empty()) {
    d.failure = "target not found: no " + target.dictionary + " marker of the board in the image";
    return d;
  }
  Corners raw;
  if (markers.ids.size() >= 2) {
    cv::aruco::interpolateCornersCharuco(markers.corners, markers.ids, image, board, raw.points,
                                         raw.ids);
  }
  if (repeatedId(raw.ids) >= 0) {
    d.failure = "ChArUco corner id " + std::to_string(repeatedId(raw.ids)) + " found twice";
    return d;
  }
  int dropped = 0;
  const Corners corners =
      consistentCorners(refineCorners(image, raw, target, &dropped), target, &dropped);
  const std::string counts = io::countText(corners.ids.size(), "ChArUco corner") + " from " +
                             io::countText(markers.ids.size(), "marker") + " (" +
                             target.dictionary + ")";
  if (static_cast<int>(corners.ids.size()) < kMinCorners) {
    d.failure = "target not found: " + counts + ", expected at least " +
                std::to_string(kMinCorners) + " corners";
    if (dropped > 0) {
      d.failure += "; " + std::to_string(dropped) +
                   " more left out (at the image border or off their neighbours)";
    }
    return d;
  }
  if (cv::aruco::testCharucoCornersCollinear(board, corners.ids)) {
    d.failure = "target not usable: the " + counts + " lie on one line";
    return d;
  }
  for (std::size_t k = 0; k < corners.ids.size(); ++k) {
    d.image_points.emplace_back(corners.points[k].x, corners.points[k].y);
    d.object_indices.push_back(corners.ids[k]);
  }
  d.found = true;
  return d;
}

}  // namespace

Detection detectCharuco(const cv::Mat& gray, const TargetSpec& target) {
  Detection d;
  const std::optional<ArucoDictionary> dict = arucoDictionary(target.dictionary);
  d.failure = targetProblem(target, dict);
  if (!d.failure.empty()) return d;
  try {
    const cv::Ptr<cv::aruco::CharucoBoard> board = cv::aruco::CharucoBoard::create(
        target.cols + 1, target.rows + 1, static_cast<float>(target.spacing_mm),
        static_cast<float>(target.marker_mm), cv::aruco::getPredefinedDictionary(dict->opencv_id));
    return cornersFromMarkers(gray, findMarkers(gray, board), board, target);
  } catch (const cv::Exception& e) {
    d.failure = std::string("ChArUco detection failed in OpenCV: ") + e.what();
    return d;
  }
}

}  // namespace pickcell::vision::internal
