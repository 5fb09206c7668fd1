#include "calib/target_detector.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <optional>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <glog/logging.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

extern "C" {
#include <apriltag/apriltag.h>
#include <apriltag/tag36h11.h>
}

namespace mmcal {
namespace {

// cornerSubPix stops after this many iterations or a step below this, px.
constexpr int kSubPixMaxIterations = 40;
constexpr double kSubPixEpsilonPx = 0.001;
// A refined corner that moved further than this from its detection is
// treated as a refinement failure and the detected position is kept.
constexpr double kMaxRefineShiftPx = 1.5;
// Offset of libapriltag's pixel grid: it places pixel centres at +0.5
// (measured by target_detector_test's synthetic images, see
// docs/targets.md), ours sit at integers.
constexpr double kAprilTagPixelOffset = 0.5;
// Bit errors libapriltag may correct when decoding; tag36h11 has minimum
// Hamming distance 11, so 2 keeps false decodes negligible.
constexpr int kAprilTagBitsCorrected = 2;

cv::Mat ToGray(const cv::Mat& image) {
  CHECK(!image.empty()) << "DetectTarget: empty image";
  CHECK_EQ(image.depth(), CV_8U) << "DetectTarget: expected an 8-bit image";
  if (image.channels() == 1) return image;
  cv::Mat gray;
  if (image.channels() == 3) {
    cv::cvtColor(image, gray, cv::COLOR_BGR2GRAY);
  } else {
    CHECK_EQ(image.channels(), 4)
        << "DetectTarget: expected 1, 3 or 4 channels";
    cv::cvtColor(image, gray, cv::COLOR_BGRA2GRAY);
  }
  return gray;
}

double Cross(const cv::Point2f& a, const cv::Point2f& b) {
  return static_cast<double>(a.x) * b.y - static_cast<double>(a.y) * b.x;
}

// Bilinear intensity at (x, y) in OpenCV's pixel-centre convention; the
// nearest edge pixel outside the image.
double Sample(const cv::Mat& gray, const cv::Point2f& p) {
  const float x = std::clamp(p.x, 0.0f, static_cast<float>(gray.cols - 1));
  const float y = std::clamp(p.y, 0.0f, static_cast<float>(gray.rows - 1));
  const int x0 =
      std::min(static_cast<int>(x), gray.cols - 2 < 0 ? 0 : gray.cols - 2);
  const int y0 =
      std::min(static_cast<int>(y), gray.rows - 2 < 0 ? 0 : gray.rows - 2);
  const int x1 = std::min(x0 + 1, gray.cols - 1);
  const int y1 = std::min(y0 + 1, gray.rows - 1);
  const double fx = x - x0, fy = y - y0;
  const auto at = [&](int r, int c) {
    return static_cast<double>(gray.at<uint8_t>(r, c));
  };
  return (1 - fy) * ((1 - fx) * at(y0, x0) + fx * at(y0, x1)) +
         fy * ((1 - fx) * at(y1, x0) + fx * at(y1, x1));
}

// Mean intensity over the inner part of the quadrilateral a-b-c-d (a grid
// cell between four corners): nine samples around its centre.
double CellIntensity(const cv::Mat& gray, const cv::Point2f& a,
                     const cv::Point2f& b, const cv::Point2f& c,
                     const cv::Point2f& d) {
  double sum = 0.0;
  for (int i = 1; i <= 3; ++i) {
    for (int j = 1; j <= 3; ++j) {
      // Bilinear interpolation of the corners, at 3/8, 1/2, 5/8 of the cell.
      const float u = 0.25f + 0.125f * i, v = 0.25f + 0.125f * j;
      const cv::Point2f p =
          (1 - u) * (1 - v) * a + u * (1 - v) * b + u * v * c + (1 - u) * v * d;
      sum += Sample(gray, p);
    }
  }
  return sum / 9.0;
}

// One way of reading the detected rows x cols grid: corner (r, c) of the
// board is detected corner index(r, c).
struct GridLabelling {
  int rows, cols;  // of the detected grid (as OpenCV returned it)
  bool transpose;  // swap r and c first (only when rows == cols)
  bool flip_r, flip_c;

  int Index(int r, int c) const {
    if (transpose) std::swap(r, c);
    if (flip_r) r = rows - 1 - r;
    if (flip_c) c = cols - 1 - c;
    return r * cols + c;
  }
};

// Relabels OpenCV's chessboard corners (see the header for the rules).
std::vector<cv::Point2f> CanonicalChessboardOrder(
    const cv::Mat& gray, const std::vector<cv::Point2f>& found, int rows,
    int cols) {
  std::vector<GridLabelling> candidates;
  for (int t = 0; t < (rows == cols ? 2 : 1); ++t) {
    for (int fr = 0; fr < 2; ++fr) {
      for (int fc = 0; fc < 2; ++fc) {
        candidates.push_back({rows, cols, t == 1, fr == 1, fc == 1});
      }
    }
  }
  const auto at = [&](const GridLabelling& l, int r, int c) {
    return found[l.Index(r, c)];
  };
  // (1) Proper rotation: board x (along a row) cross board y (down the rows)
  // is positive in image coordinates (y down), as for the printed side.
  std::vector<GridLabelling> proper;
  for (const GridLabelling& l : candidates) {
    const cv::Point2f origin = at(l, 0, 0);
    const cv::Point2f x_dir = at(l, 0, cols - 1) - origin;
    const cv::Point2f y_dir = at(l, rows - 1, 0) - origin;
    if (Cross(x_dir, y_dir) > 0.0) proper.push_back(l);
  }
  if (proper.empty()) proper = candidates;  // degenerate; keep OpenCV's
  // (2) Colour: the cell bounded by corners (0,0), (0,1), (1,1), (1,0) is
  // black, its neighbour along the row (or the column on a 2-wide board)
  // white.
  std::vector<GridLabelling> coloured;
  for (const GridLabelling& l : proper) {
    const double first =
        CellIntensity(gray, at(l, 0, 0), at(l, 0, 1), at(l, 1, 1), at(l, 1, 0));
    double next;
    if (cols >= 3) {
      next = CellIntensity(gray, at(l, 0, 1), at(l, 0, 2), at(l, 1, 2),
                           at(l, 1, 1));
    } else if (rows >= 3) {
      next = CellIntensity(gray, at(l, 1, 0), at(l, 1, 1), at(l, 2, 1),
                           at(l, 2, 0));
    } else {
      next = first;  // a single cell: no colour evidence
    }
    if (first < next) coloured.push_back(l);
  }
  // Colour evidence that rejects every labelling is not evidence (odd
  // lighting); fall back to geometry alone.
  const std::vector<GridLabelling>& pool = coloured.empty() ? proper : coloured;
  // (3) Corner 0 nearest the image's top-left corner; ties (to float
  // precision) keep the earlier candidate, so the choice is deterministic.
  const GridLabelling* best = &pool.front();
  double best_d2 = std::numeric_limits<double>::infinity();
  for (const GridLabelling& l : pool) {
    const cv::Point2f p = at(l, 0, 0);
    const double d2 =
        static_cast<double>(p.x) * p.x + static_cast<double>(p.y) * p.y;
    if (d2 < best_d2) {
      best_d2 = d2;
      best = &l;
    }
  }
  std::vector<cv::Point2f> ordered(found.size());
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) ordered[r * cols + c] = at(*best, r, c);
  }
  return ordered;
}

// Smallest distance between neighbouring corners of the detected grid, px.
double MinNeighbourDistance(const std::vector<cv::Point2f>& corners, int rows,
                            int cols) {
  double d = std::numeric_limits<double>::infinity();
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) {
      const cv::Point2f& p = corners[r * cols + c];
      if (c + 1 < cols) {
        d = std::min(d, cv::norm(corners[r * cols + c + 1] - p));
      }
      if (r + 1 < rows) {
        d = std::min(d, cv::norm(corners[(r + 1) * cols + c] - p));
      }
    }
  }
  return d;
}

cv::TermCriteria SubPixCriteria() {
  return cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS,
                          kSubPixMaxIterations, kSubPixEpsilonPx);
}

// Refines `corners` in place with window half-side `window_px`; a corner
// that moves more than kMaxRefineShiftPx keeps its detected position.
void RefineCorners(const cv::Mat& gray, int window_px,
                   std::vector<cv::Point2f>* corners) {
  if (corners->empty() || window_px < 1) return;
  std::vector<cv::Point2f> refined = *corners;
  cv::cornerSubPix(gray, refined, cv::Size(window_px, window_px),
                   cv::Size(-1, -1), SubPixCriteria());
  for (size_t i = 0; i < refined.size(); ++i) {
    if (cv::norm(refined[i] - (*corners)[i]) <= kMaxRefineShiftPx) {
      (*corners)[i] = refined[i];
    }
  }
}

CornerObservations DetectChessboard(const TargetSpec& target,
                                    const cv::Mat& gray,
                                    const DetectorOptions& options) {
  const cv::Size pattern(target.cols, target.rows);
  std::vector<cv::Point2f> found;
  // Sector-based detector first: on a strongly tilted 1280 x 720 view of the
  // synthetic lab it takes 0.12 s where the classic one takes 15 s (with or
  // without CALIB_CB_FAST_CHECK). Its corners are then refined by
  // cornerSubPix like the classic detector's, which is what makes the
  // classic pair accurate (docs/targets.md). The classic detector is the
  // fallback only when asked (DetectorOptions::chessboard_classic_fallback).
  bool ok = cv::findChessboardCornersSB(gray, pattern, found,
                                        cv::CALIB_CB_NORMALIZE_IMAGE);
  if (!ok && options.chessboard_classic_fallback) {
    int flags = cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE;
    if (options.chessboard_fast_check) flags |= cv::CALIB_CB_FAST_CHECK;
    ok = cv::findChessboardCorners(gray, pattern, found, flags);
  }
  if (!ok) return {};
  if (static_cast<int>(found.size()) != target.NumCorners()) return {};
  found = CanonicalChessboardOrder(gray, found, target.rows, target.cols);
  if (options.subpixel_refine) {
    // Keep the window within half a square so it never sees a neighbour.
    const double spacing =
        MinNeighbourDistance(found, target.rows, target.cols);
    const int window =
        std::min(options.subpixel_window_px,
                 static_cast<int>(std::floor(0.5 * spacing)) - 1);
    RefineCorners(gray, window, &found);
  }
  CornerObservations obs;
  for (int id = 0; id < target.NumCorners(); ++id) {
    obs.Add(id, Eigen::Vector2d(found[id].x, found[id].y));
  }
  return obs;
}

// Owns a libapriltag detector set up for tag36h11 and frees it all when
// destroyed. Building the family's decode table takes ~0.1 s, so each thread
// keeps one (ThreadAprilTagDetector); a libapriltag detector must not be used
// by two threads at once.
class AprilTagDetector {
 public:
  AprilTagDetector()
      : family_(tag36h11_create()), detector_(apriltag_detector_create()) {
    CHECK(family_ != nullptr && detector_ != nullptr);
    apriltag_detector_add_family_bits(detector_, family_,
                                      kAprilTagBitsCorrected);
    detector_->quad_sigma = 0.0f;  // a blur would be done in place
    detector_->nthreads = 1;
    detector_->refine_edges = true;
  }
  ~AprilTagDetector() {
    apriltag_detector_destroy(detector_);
    tag36h11_destroy(family_);
  }
  AprilTagDetector(const AprilTagDetector&) = delete;
  AprilTagDetector& operator=(const AprilTagDetector&) = delete;

  void SetQuadDecimate(double decimate) {
    detector_->quad_decimate = static_cast<float>(decimate);
  }
  const apriltag_family_t& family() const { return *family_; }

  // Detections as (tag id, the four corners p[0..3] in OUR pixel
  // convention). Does not modify the image.
  std::vector<std::pair<int, std::array<cv::Point2f, 4>>> Detect(
      const cv::Mat& gray) {
    CHECK_EQ(gray.type(), CV_8UC1);
    // Wraps the pixels without copying; libapriltag reads rows `stride`
    // bytes apart, so a cv::Mat ROI works as is.
    image_u8_t im{gray.cols, gray.rows, static_cast<int32_t>(gray.step[0]),
                  const_cast<uint8_t*>(gray.ptr<uint8_t>(0))};
    zarray_t* detections = apriltag_detector_detect(detector_, &im);
    std::vector<std::pair<int, std::array<cv::Point2f, 4>>> out;
    for (int i = 0; i < zarray_size(detections); ++i) {
      apriltag_detection_t* det = nullptr;
      zarray_get(detections, i, &det);
      std::array<cv::Point2f, 4> p;
      for (int k = 0; k < 4; ++k) {
        p[k] = cv::Point2f(
            static_cast<float>(det->p[k][0] - kAprilTagPixelOffset),
            static_cast<float>(det->p[k][1] - kAprilTagPixelOffset));
      }
      out.emplace_back(det->id, p);
    }
    apriltag_detections_destroy(detections);
    return out;
  }

 private:
  apriltag_family_t* family_;
  apriltag_detector_t* detector_;
};

AprilTagDetector& ThreadAprilTagDetector() {
  thread_local AprilTagDetector detector;
  return detector;
}

// Why not cornerSubPix for tags: a tag corner is an L-junction (black square
// on white), not a chessboard X-junction, and cornerSubPix pulls the
// blurred L's rounded tip inwards. On target_detector_test's synthetic
// AprilGrids it raised the RMS error from libapriltag's ~0.09 px to ~0.22 px,
// while the edge fit below brings it down to ~0.03 px (docs/targets.md).
// (Kalibr prints small black squares at the tag corners to make X-junctions for
// cornerSubPix, but those squares join the tags' borders and libapriltag 3 then
// misses most tags.)
//
// Fraction of each tag edge used for the line fit: the ends are skipped,
// where the neighbouring edge's blur bends the profile.
constexpr double kEdgeFitStart = 0.15;
constexpr double kEdgeFitEnd = 0.85;
// Along-normal profile sampling step, px.
constexpr double kProfileStepPx = 0.25;
// An edge needs this much black-to-white contrast (grey levels) to be
// refined, and this many usable profiles.
constexpr double kMinEdgeContrast = 10.0;
constexpr size_t kMinEdgePoints = 4;
// Edge points further than max(this, 3 x the median residual) from the
// first line fit are dropped before the second, px.
constexpr double kMinOutlierResidualPx = 0.2;

struct Line2 {
  Eigen::Vector2d point;      // on the line
  Eigen::Vector2d direction;  // unit
};

// Least-squares (total) line through `points`.
Line2 FitLine(const std::vector<Eigen::Vector2d>& points) {
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const auto& p : points) mean += p;
  mean /= static_cast<double>(points.size());
  Eigen::Matrix2d scatter = Eigen::Matrix2d::Zero();
  for (const auto& p : points) scatter += (p - mean) * (p - mean).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(scatter);
  return {mean, eig.eigenvectors().col(1)};  // largest eigenvalue
}

double DistanceToLine(const Line2& line, const Eigen::Vector2d& p) {
  const Eigen::Vector2d d = p - line.point;
  return std::abs(d.x() * line.direction.y() - d.y() * line.direction.x());
}

std::optional<Eigen::Vector2d> Intersect(const Line2& a, const Line2& b) {
  // a.point + s a.direction = b.point + t b.direction
  Eigen::Matrix2d m;
  m.col(0) = a.direction;
  m.col(1) = -b.direction;
  if (std::abs(m.determinant()) < 1e-6) return std::nullopt;
  const Eigen::Vector2d st = m.inverse() * (b.point - a.point);
  return a.point + st[0] * a.direction;
}

double SampleAt(const cv::Mat& gray, const Eigen::Vector2d& p) {
  return Sample(
      gray, cv::Point2f(static_cast<float>(p.x()), static_cast<float>(p.y())));
}

// Refines a tag's four corners: each edge of the black square is re-located
// at sub-pixel precision from intensity profiles across it, a line is fitted
// to each edge, and neighbouring lines are intersected. Each profile spans
// +-half_width_px about the detected edge (inside: the black border; outside:
// the white margin) and the edge sits where the profile's area says the
// step is (area method: unbiased for any symmetric blur, unlike a gradient
// peak or a mid-level crossing on pixel data). Returns false, leaving
// `corners` untouched, when an edge lacks contrast or a corner would move
// more than kMaxRefineShiftPx.
bool RefineTagCornersByEdges(const cv::Mat& gray, double half_width_px,
                             std::array<cv::Point2f, 4>* corners) {
  std::array<Eigen::Vector2d, 4> p;
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  for (int k = 0; k < 4; ++k) {
    p[k] = Eigen::Vector2d((*corners)[k].x, (*corners)[k].y);
    centre += 0.25 * p[k];
  }
  const int n_profile =
      std::max(2, static_cast<int>(std::floor(half_width_px / kProfileStepPx)));
  const double h = n_profile * kProfileStepPx;
  std::array<Line2, 4> lines;
  for (int k = 0; k < 4; ++k) {
    const Eigen::Vector2d a = p[k], b = p[(k + 1) % 4];
    const double length = (b - a).norm();
    const Eigen::Vector2d dir = (b - a) / length;
    Eigen::Vector2d normal(-dir.y(), dir.x());
    if (normal.dot(0.5 * (a + b) - centre) < 0) normal = -normal;  // outward
    const int n_samples =
        std::max(6, static_cast<int>(length * (kEdgeFitEnd - kEdgeFitStart)));
    // Profiles first, then black and white levels from all their ends.
    std::vector<std::vector<double>> profiles(n_samples);
    std::vector<Eigen::Vector2d> bases(n_samples);
    double black = 0.0, white = 0.0;
    for (int i = 0; i < n_samples; ++i) {
      const double t =
          kEdgeFitStart + (kEdgeFitEnd - kEdgeFitStart) * (i + 0.5) / n_samples;
      bases[i] = a + t * (b - a);
      profiles[i].resize(2 * n_profile + 1);
      for (int j = -n_profile; j <= n_profile; ++j) {
        profiles[i][j + n_profile] =
            SampleAt(gray, bases[i] + (j * kProfileStepPx) * normal);
      }
      black += profiles[i].front();
      white += profiles[i].back();
    }
    black /= n_samples;
    white /= n_samples;
    if (white - black < kMinEdgeContrast) return false;
    std::vector<Eigen::Vector2d> edge_points;
    edge_points.reserve(n_samples);
    for (int i = 0; i < n_samples; ++i) {
      // Trapezoid integral of the white fraction from -h to h: the white
      // part of the profile has length h - edge.
      double area = 0.0;
      for (int j = 0; j < 2 * n_profile; ++j) {
        const double f0 = (profiles[i][j] - black) / (white - black);
        const double f1 = (profiles[i][j + 1] - black) / (white - black);
        area += 0.5 * (f0 + f1) * kProfileStepPx;
      }
      const double edge = h - area;
      if (std::abs(edge) < 0.5 * h) {
        edge_points.push_back(bases[i] + edge * normal);
      }
    }
    if (edge_points.size() < kMinEdgePoints) return false;
    lines[k] = FitLine(edge_points);
    // One round of outlier rejection (a speck of dirt, a glint): drop points
    // far from the line, refit.
    std::vector<double> residuals;
    for (const auto& e : edge_points) {
      residuals.push_back(DistanceToLine(lines[k], e));
    }
    std::vector<double> sorted = residuals;
    std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2,
                     sorted.end());
    const double limit =
        std::max(kMinOutlierResidualPx, 3.0 * sorted[sorted.size() / 2]);
    std::vector<Eigen::Vector2d> inliers;
    for (size_t i = 0; i < edge_points.size(); ++i) {
      if (residuals[i] <= limit) inliers.push_back(edge_points[i]);
    }
    if (inliers.size() < kMinEdgePoints) return false;
    if (inliers.size() < edge_points.size()) lines[k] = FitLine(inliers);
  }
  std::array<cv::Point2f, 4> refined;
  for (int k = 0; k < 4; ++k) {
    // Corner k joins edge k-1 (into it) and edge k (out of it).
    const auto q = Intersect(lines[(k + 3) % 4], lines[k]);
    if (!q || (*q - p[k]).norm() > kMaxRefineShiftPx) return false;
    refined[k] =
        cv::Point2f(static_cast<float>(q->x()), static_cast<float>(q->y()));
  }
  *corners = refined;
  return true;
}

CornerObservations DetectAprilGrid(const TargetSpec& target,
                                   const cv::Mat& gray,
                                   const DetectorOptions& options) {
  AprilTagDetector& detector = ThreadAprilTagDetector();
  detector.SetQuadDecimate(options.apriltag_quad_decimate);
  const auto detections = detector.Detect(gray);
  const int width_at_border = detector.family().width_at_border;

  // Count ids first: a tag id seen twice means a stray tag (or a second
  // board) in view, and we cannot tell which one is ours.
  std::map<int, int> seen;
  for (const auto& [id, corners] : detections) ++seen[id];

  const double margin = options.min_border_distance_px;
  const auto inside = [&](const cv::Point2f& p) {
    return p.x >= margin && p.y >= margin && p.x <= gray.cols - 1 - margin &&
           p.y <= gray.rows - 1 - margin;
  };

  std::map<int, std::array<cv::Point2f, 4>> tags;  // sorted by tag id
  for (const auto& [id, corners] : detections) {
    if (id < 0 || id >= target.NumTags()) continue;  // not on this board
    if (seen[id] != 1) {
      LOG(WARNING) << "AprilGrid tag " << id << " seen " << seen[id]
                   << " times; dropped (hide stray tags)";
      continue;
    }
    if (!std::all_of(corners.begin(), corners.end(), inside)) continue;
    tags[id] = corners;
  }

  CornerObservations obs;
  for (auto& [id, corners] : tags) {
    if (options.subpixel_refine) {
      // Profiles stay inside the tag's one-cell black border (beyond it lie
      // the data bits) and inside the white gap to the next tag.
      double edge_px = std::numeric_limits<double>::infinity();
      for (int k = 0; k < 4; ++k) {
        edge_px =
            std::min(edge_px, cv::norm(corners[(k + 1) % 4] - corners[k]));
      }
      const double cell_px = edge_px / width_at_border;
      const double gap_px = edge_px * target.tag_spacing;
      const double half_width =
          std::min({0.75 * cell_px, 0.75 * gap_px,
                    static_cast<double>(options.subpixel_window_px)});
      if (half_width >= 1.0)
        RefineTagCornersByEdges(gray, half_width, &corners);
    }
    // libapriltag's p[0..3] wrap the tag starting at the corner that is
    // bottom-left on the upright printed tag (tag coordinates (-1, 1), (1, 1),
    // (1, -1), (-1, -1) with tag y pointing down the printed tag), which is
    // exactly Kalibr's k = 0..3 (target.h): no reordering.
    for (int k = 0; k < 4; ++k) {
      obs.Add(4 * id + k, Eigen::Vector2d(corners[k].x, corners[k].y));
    }
  }
  return obs;
}

}  // namespace

bool DetectorOptions::Check() const {
  return subpixel_window_px >= 1 && subpixel_window_px <= 30 &&
         std::isfinite(apriltag_quad_decimate) &&
         apriltag_quad_decimate >= 1.0 && apriltag_quad_decimate <= 8.0 &&
         std::isfinite(min_border_distance_px) &&
         min_border_distance_px >= 0.0 && min_border_distance_px <= 1000.0;
}

CornerObservations DetectTarget(const TargetSpec& target, const cv::Mat& image,
                                const DetectorOptions& options) {
  std::string why;
  CHECK(target.Check(&why)) << "DetectTarget: invalid target: " << why;
  CHECK(options.Check()) << "DetectTarget: invalid DetectorOptions";
  const cv::Mat gray = ToGray(image);
  if (target.type == TargetType::kChessboard) {
    return DetectChessboard(target, gray, options);
  }
  return DetectAprilGrid(target, gray, options);
}

}  // namespace mmcal
