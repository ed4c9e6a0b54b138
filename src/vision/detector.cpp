#include "vision/detector.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <string>
#include <utility>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include "vision/detector_internal.hpp"

namespace pickcell::vision {
namespace {

using Eigen::Vector2d;

cv::Ptr<cv::SimpleBlobDetector> makeBlobDetector(const cv::Mat& gray, int point_count, bool dark) {
  cv::SimpleBlobDetector::Params p;
  p.minThreshold = 20;
  p.maxThreshold = 240;
  p.thresholdStep = 10;
  p.minRepeatability = 2;
  p.minDistBetweenBlobs = 3;
  p.filterByColor = true;
  p.blobColor = dark ? 0 : 255;
  p.filterByArea = true;
  // About 3 px across: below that the centre cannot be refined anyway. The same at every pyramid
  // level, so a level passes smaller circles on to the finer levels.
  p.minArea = 8;
  // A feature cannot cover more than its share of the image.
  p.maxArea = static_cast<float>(gray.total()) / static_cast<float>(std::max(point_count, 1));
  p.filterByCircularity = true;
  p.minCircularity = 0.6f;  // ellipses up to ~65 degrees of tilt
  p.filterByInertia = true;
  p.minInertiaRatio = 0.15f;
  p.filterByConvexity = true;
  p.minConvexity = 0.85f;
  return cv::SimpleBlobDetector::create(p);
}

// Blob candidates of one polarity in `image`, cleaned for the grid search.
std::vector<cv::KeyPoint> circleCandidates(const cv::Mat& image, int point_count, bool dark) {
  std::vector<cv::KeyPoint> detected;
  makeBlobDetector(image, point_count, dark)->detect(image, detected);
  // At steep views the blob detector reports some circles twice, the second a few pixels off
  // (a separate group of thresholds); those extra candidates defeat the grid search. Two real
  // circles cannot lie within each other's radius: of such a pair, keep the larger blob.
  std::sort(detected.begin(), detected.end(),
            [](const cv::KeyPoint& a, const cv::KeyPoint& b) { return a.size > b.size; });
  std::vector<cv::KeyPoint> keypoints;
  for (const auto& kp : detected) {
    const bool duplicate = std::any_of(keypoints.begin(), keypoints.end(), [&](const auto& kept) {
      return std::hypot(kp.pt.x - kept.pt.x, kp.pt.y - kept.pt.y) < 0.5 * kept.size;
    });
    if (!duplicate) keypoints.push_back(kp);
  }
  // The grid's circles are the majority and of similar size: drop blobs far from the median
  // size (board corners, background patches), which confuse the grid search.
  if (keypoints.size() > static_cast<std::size_t>(point_count)) {
    std::vector<float> sizes;
    for (const auto& kp : keypoints) sizes.push_back(kp.size);
    std::nth_element(sizes.begin(), sizes.begin() + static_cast<long>(sizes.size() / 2),
                     sizes.end());
    const float median = sizes[sizes.size() / 2];
    std::vector<cv::KeyPoint> kept;
    for (const auto& kp : keypoints) {
      if (kp.size > 0.4f * median && kp.size < 2.5f * median) kept.push_back(kp);
    }
    if (kept.size() >= static_cast<std::size_t>(point_count)) keypoints = kept;
  }
  return keypoints;
}

// The grid labellings findCirclesGrid makes of the candidates, cheapest finder first: the
// clustering finder takes a fraction of a millisecond, the default one ~10 ms for 63 points but
// copes better with stray candidates. `accept` decides whether a labelling is used; the next
// finder runs only when it is not.
template <typename Accept>
bool findGrid(const std::vector<cv::KeyPoint>& keypoints, const TargetSpec& target,
              const Accept& accept) {
  if (keypoints.size() < static_cast<std::size_t>(target.pointCount())) return false;
  const cv::Size pattern(target.cols, target.rows);
  const int base_flags = target.type == TargetType::kCirclesAsymmetric
                             ? cv::CALIB_CB_ASYMMETRIC_GRID
                             : cv::CALIB_CB_SYMMETRIC_GRID;
  std::vector<cv::Point2f> candidates;
  for (const auto& kp : keypoints) candidates.push_back(kp.pt);
  // With no blob detector, findCirclesGrid takes the candidate points themselves.
  for (const int extra : {static_cast<int>(cv::CALIB_CB_CLUSTERING), 0}) {
    std::vector<cv::Point2f> centres;
    const bool found = cv::findCirclesGrid(candidates, pattern, centres, base_flags | extra,
                                           nullptr, cv::CirclesGridFinderParameters());
    if (found && centres.size() == static_cast<std::size_t>(target.pointCount()) &&
        accept(centres)) {
      return true;
    }
  }
  return false;
}

// The number of 2x pyrDown levels above the full image searched first. The blob detector's cost
// goes with the pixel count (~130 ms at 1920 x 1200), so such an image is searched at 480 x 300
// first; circles too small there (minArea holds at every level: about 2-3 px across, i.e. ~8-10
// px at full resolution) are found on the finer levels.
int coarsestLevel(const cv::Mat& gray, const DetectorOptions& options) {
  constexpr int kMinLevelSide = 240;  // px: the smallest image side searched
  constexpr int kMaxLevels = 3;
  // The blob detector's own centres are only comparable at full resolution.
  if (options.refinement == CentreRefinement::kNone) return 0;
  const int limit = options.pyramid_levels >= 0 ? std::min(options.pyramid_levels, 8) : kMaxLevels;
  int level = 0;
  while (level < limit && (std::min(gray.cols, gray.rows) >> (level + 1)) >=
                              (options.pyramid_levels >= 0 ? 16 : kMinLevelSide)) {
    ++level;
  }
  return level;
}

bool isAmbiguous(const internal::GridLabelling& labelling) {
  return labelling.failure.find("ambiguous") != std::string::npos;
}

// The image and its pyrDown copies, finest first, as deep as coarsestLevel() says.
std::vector<cv::Mat> searchPyramid(const cv::Mat& gray, const DetectorOptions& options) {
  std::vector<cv::Mat> pyramid = {gray};
  for (int level = 1; level <= coarsestLevel(gray, options); ++level) {
    cv::Mat down;
    cv::pyrDown(pyramid.back(), down);
    pyramid.push_back(down);
  }
  return pyramid;
}

// The centres of a labelling found on a pyramid level `scale` times coarser, in full-resolution
// pixels, with the diameter of the blob each came from (0 when no blob is within 2 level px).
void toFullResolution(const std::vector<cv::Point2f>& centres,
                      const std::vector<cv::KeyPoint>& keypoints, double scale,
                      std::vector<Vector2d>* coarse, std::vector<double>* diameters) {
  for (const auto& c : centres) {
    coarse->emplace_back(scale * c.x, scale * c.y);
    double best = std::numeric_limits<double>::infinity();
    double size = 0;
    for (const auto& kp : keypoints) {
      const double dist = std::hypot(kp.pt.x - c.x, kp.pt.y - c.y);
      if (dist < best) {
        best = dist;
        size = kp.size;
      }
    }
    diameters->push_back(best < 2.0 ? scale * size : 0.0);
  }
}

// What the search saw of one feature polarity, for the search itself and the failure message.
struct PolarityTrace {
  bool dark = true;
  // A grid of this polarity found on a coarse level had centres that could not be refined there:
  // this polarity is searched at full resolution only. (The other polarity is not affected.)
  bool full_resolution_only = false;
  std::vector<std::pair<int, std::size_t>> candidates;  // (level, candidate count) per level tried
  std::string grid_failure;  // why the last grid found of this polarity was not used
  // The pre-check of the finer levels (spotCount): -1 until run, -2 when passed; its level.
  int spots = -1;
  int spot_level = 0;
};

// Spots of one polarity: connected regions at least 10 grey levels darker (lighter) than their
// 31 x 31 neighbourhood, of 2 px up to a feature's share of the image. Every circle the blob
// detector can find on this level or a finer one is such a spot here (circles larger than the
// window give a ring: still one spot), so fewer spots than circles mean no grid on the finer
// levels. About 5 ms on 960 x 600.
int spotCount(const cv::Mat& image, int point_count, bool dark) {
  constexpr double kMinContrast = 10.0;
  cv::Mat local_mean;
  cv::blur(image, local_mean, cv::Size(31, 31));
  cv::Mat mask;
  if (dark) {
    cv::compare(image, local_mean - kMinContrast, mask, cv::CMP_LT);
  } else {
    cv::compare(image, local_mean + kMinContrast, mask, cv::CMP_GT);
  }
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(mask, labels, stats, centroids, 8, CV_32S);
  const int max_area = static_cast<int>(image.total()) / std::max(point_count, 1);
  int count = 0;
  for (int k = 1; k < n; ++k) {
    const int area = stats.at<int>(k, cv::CC_STAT_AREA);
    if (area >= 2 && area <= max_area) ++count;
  }
  return count;
}

std::string describe(const PolarityTrace& trace) {
  std::string out = std::string(trace.dark ? "dark" : "light") + " circles: ";
  for (std::size_t k = 0; k < trace.candidates.size(); ++k) {
    const auto& [level, count] = trace.candidates[k];
    if (k > 0) out += ", ";
    out += std::to_string(count) + " circle candidates " +
           (level == 0 ? std::string("at full resolution")
                       : "at 1/" + std::to_string(1 << level) + " scale");
  }
  if (trace.full_resolution_only) out += ", coarse-level centres not refinable";
  if (trace.spots >= 0) {
    out += ", finer levels skipped: " + std::to_string(trace.spots) + " spots " +
           (trace.spot_level == 0 ? std::string("at full resolution")
                                  : "at 1/" + std::to_string(1 << trace.spot_level) + " scale");
  }
  if (!trace.grid_failure.empty()) return out + "; a grid was found but " + trace.grid_failure;
  return out + "; no grid formed";
}

// The circle-grid search over the pyramid levels (coarsest first) and both polarities: at every
// level, dark circles (the usual print) first, then light-on-dark ones.
class CircleSearch {
 public:
  CircleSearch(const cv::Mat& gray, const TargetSpec& target, const DetectorOptions& options)
      : gray_(gray), target_(target), options_(options) {
    traces_[0].dark = true;
    traces_[1].dark = false;
  }

  Detection run() {
    const std::vector<cv::Mat> pyramid = searchPyramid(gray_, options_);
    for (int level = static_cast<int>(pyramid.size()) - 1; level >= 0; --level) {
      for (PolarityTrace& trace : traces_) {
        if (trace.full_resolution_only && level > 0) continue;
        if (level + 1 < static_cast<int>(pyramid.size()) && !finerLevelsMayHold(pyramid, trace)) {
          continue;
        }
        if (searchLevel(pyramid[static_cast<std::size_t>(level)], level, trace)) {
          Detection d = internal::detectionOf(result_);
          d.search_level = level;
          return d;
        }
      }
    }
    return notFound();
  }

 private:
  // The pre-check before the finer levels (the costly ones): enough spots of this polarity for
  // the grid, counted once on 1/2 scale (the full image when that is the finer level). A grid
  // found and handed on to full resolution always goes there.
  bool finerLevelsMayHold(const std::vector<cv::Mat>& pyramid, PolarityTrace& trace) const {
    if (!options_.coarse_to_fine || trace.full_resolution_only) return true;
    if (trace.spots == -1) {
      trace.spot_level = std::min(static_cast<int>(pyramid.size()) - 2, 1);
      trace.spots = spotCount(pyramid[static_cast<std::size_t>(trace.spot_level)],
                              target_.pointCount(), trace.dark);
    }
    if (trace.spots >= target_.pointCount()) trace.spots = -2;  // passed: not reported
    return trace.spots == -2;
  }

  // True when a grid of this polarity found on this level settles the image (result_ is then
  // the labelling).
  bool searchLevel(const cv::Mat& image, int level, PolarityTrace& trace) {
    const std::vector<cv::KeyPoint> keypoints =
        circleCandidates(image, target_.pointCount(), trace.dark);
    trace.candidates.emplace_back(level, keypoints.size());
    const auto accept = [&](const std::vector<cv::Point2f>& centres) {
      return acceptGrid(centres, keypoints, level, trace);
    };
    return findGrid(keypoints, target_, accept);
  }

  // Refines a labelling at full resolution and orders it; true when that settles the image.
  bool acceptGrid(const std::vector<cv::Point2f>& centres,
                  const std::vector<cv::KeyPoint>& keypoints, int level, PolarityTrace& trace) {
    std::vector<Vector2d> coarse;
    std::vector<double> diameters;
    // pyrDown's pixel (x, y) is centred on the finer level's pixel (2x, 2y).
    toFullResolution(centres, keypoints, static_cast<double>(1 << level), &coarse, &diameters);
    // A labelling that is no image of the layout is dropped before the costly refinement.
    const internal::GridLabelling check =
        internal::canonicalGridOrder(coarse, target_, options_.ambiguity_margin_deg);
    if (!check.ok && !isAmbiguous(check)) {
      trace.grid_failure = withoutPrefix(check.failure);
      return false;
    }
    int unrefined = 0;
    const auto refined = internal::refineCircleCentres(gray_, coarse, diameters, trace.dark,
                                                       options_.refinement, &unrefined);
    // A grid found on a coarse level whose centres could not all be refined goes to full
    // resolution: an unrefined centre from a coarse level is off by up to a pixel.
    if (level > 0 && unrefined > 0) {
      trace.full_resolution_only = true;
      return false;
    }
    result_ = internal::canonicalGridOrder(refined, target_, options_.ambiguity_margin_deg);
    // An ambiguous order is a property of the view, the same at every level.
    if (result_.ok || isAmbiguous(result_)) return true;
    trace.grid_failure = withoutPrefix(result_.failure);
    return false;
  }

  static std::string withoutPrefix(const std::string& failure) {
    const std::string prefix = "target not found: ";
    return failure.rfind(prefix, 0) == 0 ? failure.substr(prefix.size()) : failure;
  }

  Detection notFound() const {
    Detection d;
    d.failure = "target not found: no " + std::to_string(target_.cols) + " x " +
                std::to_string(target_.rows) + " " + std::string(targetTypeName(target_.type)) +
                " grid of " + std::to_string(target_.pointCount()) + " circles (" +
                describe(traces_[0]) + "; " + describe(traces_[1]) + ")";
    return d;
  }

  const cv::Mat& gray_;
  const TargetSpec& target_;
  const DetectorOptions& options_;
  PolarityTrace traces_[2];  // dark, light
  internal::GridLabelling result_;
};

Detection detectCircles(const cv::Mat& gray, const TargetSpec& target,
                        const DetectorOptions& options) {
  return CircleSearch(gray, target, options).run();
}

}  // namespace

Detection detectTarget(const cv::Mat& gray, const TargetSpec& target) {
  return detectTarget(gray, target, DetectorOptions());
}

Detection detectTarget(const cv::Mat& gray, const TargetSpec& target,
                       const DetectorOptions& options) {
  Detection d;
  if (gray.empty() || gray.type() != CV_8UC1) {
    d.failure =
        "image is empty or not 8-bit single-channel (type " + std::to_string(gray.type()) + ")";
    return d;
  }
  if (target.type != TargetType::kAprilTag && (target.rows < 2 || target.cols < 2)) {
    d.failure = "target has " + std::to_string(target.rows) + " x " + std::to_string(target.cols) +
                " points; at least 2 x 2 needed";
    return d;
  }
  switch (target.type) {
    case TargetType::kCirclesAsymmetric:
    case TargetType::kCirclesSymmetric:
      return detectCircles(gray, target, options);
    case TargetType::kChessboard:
      return internal::detectChessboard(gray, target, options);
    case TargetType::kAprilTag:
      return internal::detectAprilTags(gray, target);
    case TargetType::kCharuco:
      return internal::detectCharuco(gray, target);
  }
  d.failure = "unknown target type";
  return d;
}

namespace internal {

Detection detectionOf(const GridLabelling& labelling) {
  Detection d;
  if (!labelling.ok) {
    d.failure = labelling.failure;
    return d;
  }
  d.found = true;
  d.image_points = labelling.points;
  d.object_indices.resize(labelling.points.size());
  std::iota(d.object_indices.begin(), d.object_indices.end(), 0);
  return d;
}

}  // namespace internal
}  // namespace pickcell::vision
