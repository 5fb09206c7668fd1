#include "calib/camera/target_detector.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <glog/logging.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "calib/core/eigen_solvers.h"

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

// Refines `corners` in place by cv::cornerSubPix with window half-side
// `window_px`; a corner that moves more than kMaxRefineShiftPx keeps its
// detected position (ChessboardRefinement::kCornerSubPix).
void RefineCornersSubPix(const cv::Mat& gray, int window_px,
                         std::vector<cv::Point2f>* corners) {
  if (corners->empty() || window_px < 1) return;
  std::vector<cv::Point2f> refined = *corners;
  cv::cornerSubPix(
      gray, refined, cv::Size(window_px, window_px), cv::Size(-1, -1),
      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS,
                       kSubPixMaxIterations, kSubPixEpsilonPx));
  for (size_t i = 0; i < refined.size(); ++i) {
    if (cv::norm(refined[i] - (*corners)[i]) <= kMaxRefineShiftPx) {
      (*corners)[i] = refined[i];
    }
  }
}

// ---------------------------------------------------------------------------
// Chessboard corners by an X-junction model fit
// (ChessboardRefinement::kXJunctionFit).
//
// Near an inner corner the printed board is two straight edges crossing at
// the corner (any perspective view keeps them straight; lens distortion
// bends them slightly, hence a window of at most about a square). The model
// of a pixel's grey level is
//
//   I(x) = mean + amplitude * E1(d1(x)) * E2(d2(x)),
//
// d_k the signed distance of the pixel centre x from edge k, E_k in [-1, 1]
// the step across edge k as a pixel sees it: area-integrated over the unit
// pixel square (whose projection on the edge normal n is the convolution of
// two boxes of widths |n_x| and |n_y|) and blurred by a Gaussian of
// sigma_px. Far from the corner this is exactly a blurred, pixel-integrated
// edge; near it (within about a blur width) the product is an
// approximation, but one that is point-symmetric about the corner like the
// true junction, so it does not move the corner. The seven parameters
// (corner x, y, the two edge angles, mean, amplitude, sigma) are fitted by
// Levenberg-Marquardt to the pixels of a window shaped by the local grid:
// the parallelogram spanned by the two grid directions at the corner, up to
// kXWindowMaxGridHalf of a square along each and chessboard_fit_window_px
// from each edge, and kept kXWindowMarginPx clear of the next edges of the
// board (the parallel edges one square away). A strongly foreshortened view
// therefore gets a window that is long along the board's edges and short
// across its compressed direction, where cornerSubPix's square window
// either sees the neighbouring corners or, cut to half the smallest square,
// too few pixels. cornerSubPix also takes its gradients by finite
// differences, whose pixel-phase bias on sharp edges is ~0.05 px
// (docs/targets.md); the fit compares grey levels directly.

// Beyond this many sigmas (plus the pixel's half-width) an edge is fully
// black or white.
constexpr double kEdgeSaturationSigmas = 8.0;
// Boxes narrower than this (an edge within 0.06 deg of a pixel axis) are
// dropped from the pixel profile: the two-box formula divides by the width.
constexpr double kMinBoxWidth = 1e-3;
// The fitted blur is kept in [kMinBlurSigmaPx, kMaxBlurSigmaPx]; a fit that
// ends at the upper bound has found no edge and is rejected.
constexpr double kMinBlurSigmaPx = 0.05;
constexpr double kMaxBlurSigmaPx = 4.0;
constexpr double kStartBlurSigmaPx = 0.5;
// Window: at most this fraction of a square along each grid direction from
// the corner, and this far (px) from the next parallel edges.
constexpr double kXWindowMaxGridHalf = 0.7;
constexpr double kXWindowMarginPx = 2.0;
// Fewer window pixels than this: the corner is rejected.
constexpr size_t kXMinWindowPixels = 16;
// Levenberg-Marquardt: iteration cap, and convergence when the corner moves
// less than kXStepTolerancePx and the edge angles less than
// kXAngleStepTolerance rad in an accepted step.
constexpr int kXMaxIterations = 50;
constexpr double kXStepTolerancePx = 1e-3;
constexpr double kXAngleStepTolerance = 1e-3;
// Levenberg-Marquardt damping: start, and the value past which a rejected
// step means no descent is left.
constexpr double kXStartLambda = 1e-3;
constexpr double kXMaxLambda = 1e10;
// An accepted step that lowers the cost by less than this fraction ends the
// fit.
constexpr double kXMinRelativeDecrease = 1e-9;
// The window is re-centred on the fitted corner and the fit repeated until
// the corner moves less than kXRecentreTolerancePx, at most kXMaxRounds
// times.
constexpr int kXMaxRounds = 4;
constexpr double kXRecentreTolerancePx = 0.25;
// Rejection tests (the detector's own, no truth involved). A fitted corner
// is dropped when
//  - its fitted edges turn more than kXMaxEdgeTurnRad from the grid
//    directions seen by the coarse detector,
//  - its contrast (2 |amplitude|) is below kXMinContrast grey levels, or the
//    sign of the amplitude says the squares around it have the wrong colours
//    (an X-junction of another corner or of something else),
//  - it moved further than kXMaxGridShift of a square (along either grid
//    direction) from the coarse detection (it ran to a neighbour),
//  - its residual RMS exceeds both kXResidualMedianFactor times the median
//    over the board's corners and kXMaxResidualFraction of its amplitude
//    (the window holds something the model does not: an occluder, a glint,
//    the board's outline),
//  - its standard deviation from the fit's covariance exceeds
//    DetectorOptions::chessboard_max_corner_sigma_px, or
//  - it lies closer to another fitted corner than kXMinCornerSeparation
//    times the smallest distance between two coarse corners.
constexpr double kXMaxEdgeTurnRad = 20.0 * M_PI / 180.0;
constexpr double kXMinContrast = 20.0;
constexpr double kXMaxGridShift = 0.4;
constexpr double kXResidualMedianFactor = 3.0;
constexpr double kXMaxResidualFraction = 0.1;
constexpr double kXMinCornerSeparation = 0.5;

// Standard normal cdf and pdf.
double NormalCdf(double x) { return 0.5 * std::erfc(-x * M_SQRT1_2); }
double NormalPdf(double x) {
  return 0.3989422804014327 * std::exp(-0.5 * x * x);
}

struct EdgeValue {
  double value = 0.0;   // in [-1, 1]: -1 far on the negative side
  double slope = 0.0;   // d value / d distance, 1/px
  double dsigma = 0.0;  // d value / d sigma, 1/px
};

// The step edge with unit normal (nx, ny) seen by a pixel whose centre lies
// `d_px` from it (positive side: +1), blurred by `sigma_px`: the step
// convolved with boxes of widths |nx| and |ny| and the Gaussian. With
// Phi the normal cdf, Phi1(x) = x Phi + phi and Phi2(x) = ((x^2 + 1) Phi +
// x phi) / 2 its first two antiderivatives, the white fraction is
//   P(d) = sigma^2 / (w1 w2) sum_i s_i Phi2((d + o_i) / sigma),
// o = (w1 + w2, w1 - w2, w2 - w1, -w1 - w2) / 2, s = (+, -, -, +);
// dP/dd and dP/dsigma follow with Phi1 and Phi.
EdgeValue PixelEdge(double d_px, double nx, double ny, double sigma_px) {
  double w1 = std::abs(nx), w2 = std::abs(ny);
  if (w1 < w2) std::swap(w1, w2);  // w1 >= 1 / sqrt(2)
  const double reach = 0.5 * (w1 + w2) + kEdgeSaturationSigmas * sigma_px;
  EdgeValue e;
  if (d_px >= reach) {
    e.value = 1.0;
    return e;
  }
  if (d_px <= -reach) {
    e.value = -1.0;
    return e;
  }
  double p = 0.0, k = 0.0, s = 0.0;  // P, dP/dd, dP/dsigma
  if (w2 < kMinBoxWidth) {
    // One box: P = sigma / w1 [Phi1(x+) - Phi1(x-)].
    for (const double sign : {1.0, -1.0}) {
      const double x = (d_px + sign * 0.5 * w1) / sigma_px;
      const double cdf = NormalCdf(x), pdf = NormalPdf(x);
      p += sign * (x * cdf + pdf);
      k += sign * cdf;
      s += sign * pdf;
    }
    p *= sigma_px / w1;
    k /= w1;
    s /= w1;
  } else {
    const double a = 0.5 * (w1 + w2), b = 0.5 * (w1 - w2);
    const double offsets[4] = {a, b, -b, -a};
    const double signs[4] = {1.0, -1.0, -1.0, 1.0};
    for (int i = 0; i < 4; ++i) {
      const double x = (d_px + offsets[i]) / sigma_px;
      const double cdf = NormalCdf(x), pdf = NormalPdf(x);
      p += signs[i] * 0.5 * ((x * x + 1.0) * cdf + x * pdf);
      k += signs[i] * (x * cdf + pdf);
      s += signs[i] * cdf;
    }
    const double scale = sigma_px / (w1 * w2);
    p *= scale * sigma_px;
    k *= scale;
    s *= scale;
  }
  e.value = 2.0 * p - 1.0;
  e.slope = 2.0 * k;
  e.dsigma = 2.0 * s;
  return e;
}

// The model's parameters; edge k runs along (cos theta_k, sin theta_k)
// through `corner` (px), its positive side to the left of that direction in
// image coordinates (normal (-sin, cos)).
struct XJunction {
  Eigen::Vector2d corner = Eigen::Vector2d::Zero();
  double theta1 = 0.0, theta2 = 0.0;
  double mean = 0.0, amplitude = 0.0;  // grey levels
  double sigma_px = kStartBlurSigmaPx;
};

struct WindowPixel {
  Eigen::Vector2d position;  // pixel centre, px
  double intensity;          // grey level
};

constexpr int kXParams = 7;  // corner x, y, theta1, theta2, mean, amp, sigma
using XMatrix = Eigen::Matrix<double, kXParams, kXParams>;
using XVector = Eigen::Matrix<double, kXParams, 1>;

// Sum of squared residuals (grey level minus model) and, when jtj is not
// null, the Gauss-Newton normal equations J'J and J'r (J = d model / d
// parameters). The edge widths' dependence on the angles is left out of J
// (it moves the profile by far less than its position does).
double XJunctionCost(const std::vector<WindowPixel>& pixels, const XJunction& m,
                     XMatrix* jtj, XVector* jtr) {
  const Eigen::Vector2d t1(std::cos(m.theta1), std::sin(m.theta1));
  const Eigen::Vector2d t2(std::cos(m.theta2), std::sin(m.theta2));
  const Eigen::Vector2d n1(-t1.y(), t1.x()), n2(-t2.y(), t2.x());
  if (jtj != nullptr) {
    jtj->setZero();
    jtr->setZero();
  }
  double cost = 0.0;
  XVector j;
  for (const WindowPixel& px : pixels) {
    const Eigen::Vector2d x = px.position - m.corner;
    const EdgeValue e1 = PixelEdge(n1.dot(x), n1.x(), n1.y(), m.sigma_px);
    const EdgeValue e2 = PixelEdge(n2.dot(x), n2.x(), n2.y(), m.sigma_px);
    const double r =
        px.intensity - (m.mean + m.amplitude * e1.value * e2.value);
    cost += r * r;
    if (jtj == nullptr) continue;
    const double g1 = m.amplitude * e1.slope * e2.value;
    const double g2 = m.amplitude * e1.value * e2.slope;
    j << -(g1 * n1.x() + g2 * n2.x()), -(g1 * n1.y() + g2 * n2.y()),
        -g1 * t1.dot(x), -g2 * t2.dot(x), 1.0, e1.value * e2.value,
        m.amplitude * (e1.dsigma * e2.value + e1.value * e2.dsigma);
    jtj->selfadjointView<Eigen::Upper>().rankUpdate(j);
    *jtr += j * r;
  }
  if (jtj != nullptr) *jtj = jtj->selfadjointView<Eigen::Upper>();
  return cost;
}

struct XFit {
  XJunction model;
  bool converged = false;
  double rms_residual = 0.0;   // grey levels
  double corner_sigma_px = 0;  // larger axis of the corner's covariance
};

// Levenberg-Marquardt from `start` on a fixed set of pixels.
XFit FitXJunction(const std::vector<WindowPixel>& pixels,
                  const XJunction& start) {
  XFit fit;
  fit.model = start;
  XJunction& m = fit.model;
  XMatrix jtj;
  XVector jtr;
  double cost = XJunctionCost(pixels, m, &jtj, &jtr);
  double lambda = kXStartLambda;
  for (int it = 0; it < kXMaxIterations && !fit.converged; ++it) {
    XMatrix a = jtj;
    a.diagonal() *= 1.0 + lambda;
    a.diagonal().array() += 1e-9;
    const XVector dp = a.ldlt().solve(jtr);
    if (!dp.allFinite()) break;
    const bool small = dp.head<2>().norm() < kXStepTolerancePx &&
                       std::abs(dp[2]) + std::abs(dp[3]) < kXAngleStepTolerance;
    XJunction trial = m;
    trial.corner += dp.head<2>();
    trial.theta1 += dp[2];
    trial.theta2 += dp[3];
    trial.mean += dp[4];
    trial.amplitude += dp[5];
    trial.sigma_px =
        std::clamp(m.sigma_px + dp[6], kMinBlurSigmaPx, kMaxBlurSigmaPx);
    XMatrix trial_jtj;
    XVector trial_jtr;
    const double trial_cost =
        XJunctionCost(pixels, trial, &trial_jtj, &trial_jtr);
    if (trial_cost < cost) {
      // A decrease lost in rounding (the kink of the box widths, see below)
      // counts as convergence as well as a small step.
      const bool negligible = cost - trial_cost < kXMinRelativeDecrease * cost;
      m = trial;
      cost = trial_cost;
      jtj = trial_jtj;
      jtr = trial_jtr;
      lambda = std::max(1e-7, 0.3 * lambda);
      fit.converged = small || negligible;
    } else {
      // At the minimum no step lowers the cost by more than rounding, and
      // where an edge turns through a pixel axis the model has a kink (the
      // box widths are |n_x| and |n_y|): when even a vanishing step along
      // the gradient does not descend, the fit has converged.
      lambda *= 10.0;
      if (small || lambda > kXMaxLambda) {
        fit.converged = true;
        break;
      }
    }
  }
  const double n = static_cast<double>(pixels.size());
  fit.rms_residual = std::sqrt(cost / n);
  // Corner covariance: the residual variance (per degree of freedom) times
  // the corner block of (J'J)^-1.
  if (pixels.size() > kXParams) {
    const double variance = cost / (n - kXParams);
    const Eigen::Matrix2d cov =
        variance * jtj.ldlt().solve(XMatrix::Identity()).topLeftCorner<2, 2>();
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig =
        SymmetricEigen<Eigen::Matrix2d>(cov);
    fit.corner_sigma_px = std::sqrt(std::max(0.0, eig.eigenvalues()[1]));
  } else {
    fit.corner_sigma_px = std::numeric_limits<double>::infinity();
  }
  if (!std::isfinite(fit.corner_sigma_px)) fit.converged = false;
  return fit;
}

// Image displacement per grid step at corner (r, c) of a rows x cols grid,
// px: column 0 along a row (towards c + 1), column 1 down a column (towards
// r + 1); central differences inside the grid, one-sided at its border.
Eigen::Matrix2d GridJacobian(const std::vector<Eigen::Vector2d>& corners,
                             int rows, int cols, int r, int c) {
  const auto at = [&](int rr, int cc) { return corners[rr * cols + cc]; };
  const int c0 = std::max(c - 1, 0), c1 = std::min(c + 1, cols - 1);
  const int r0 = std::max(r - 1, 0), r1 = std::min(r + 1, rows - 1);
  Eigen::Matrix2d j;
  j.col(0) = (at(r, c1) - at(r, c0)) / (c1 - c0);
  j.col(1) = (at(r1, c) - at(r0, c)) / (r1 - r0);
  return j;
}

// The pixels of the window around `centre` (see the section comment):
// grid coordinates (u, v) = jacobian^-1 (x - centre), |u| <= hu, |v| <= hv.
std::vector<WindowPixel> GatherWindow(const cv::Mat& gray,
                                      const Eigen::Vector2d& centre,
                                      const Eigen::Matrix2d& jacobian,
                                      double max_window_px) {
  std::vector<WindowPixel> out;
  if (!(std::abs(jacobian.determinant()) > 1e-6)) return out;
  const Eigen::Matrix2d inv = jacobian.inverse();
  // |grad u| is 1 / (the distance between the edges u = 0 and u = 1), px.
  const double gu = inv.row(0).norm(), gv = inv.row(1).norm();
  const double hu = std::min(
      {kXWindowMaxGridHalf, 1.0 - kXWindowMarginPx * gu, max_window_px * gu});
  const double hv = std::min(
      {kXWindowMaxGridHalf, 1.0 - kXWindowMarginPx * gv, max_window_px * gv});
  if (hu <= 0.0 || hv <= 0.0) return out;
  const Eigen::Vector2d extent =
      hu * jacobian.col(0).cwiseAbs() + hv * jacobian.col(1).cwiseAbs();
  const int x0 =
      std::max(0, static_cast<int>(std::ceil(centre.x() - extent.x())));
  const int x1 = std::min(
      gray.cols - 1, static_cast<int>(std::floor(centre.x() + extent.x())));
  const int y0 =
      std::max(0, static_cast<int>(std::ceil(centre.y() - extent.y())));
  const int y1 = std::min(
      gray.rows - 1, static_cast<int>(std::floor(centre.y() + extent.y())));
  for (int y = y0; y <= y1; ++y) {
    const uint8_t* row = gray.ptr<uint8_t>(y);
    for (int x = x0; x <= x1; ++x) {
      const Eigen::Vector2d p(x, y);
      const Eigen::Vector2d uv = inv * (p - centre);
      if (std::abs(uv.x()) <= hu && std::abs(uv.y()) <= hv) {
        out.push_back({p, static_cast<double>(row[x])});
      }
    }
  }
  return out;
}

// Mean and amplitude of `m` by linear least squares for its geometry.
void FitIntensities(const std::vector<WindowPixel>& pixels, XJunction* m) {
  const Eigen::Vector2d t1(std::cos(m->theta1), std::sin(m->theta1));
  const Eigen::Vector2d t2(std::cos(m->theta2), std::sin(m->theta2));
  const Eigen::Vector2d n1(-t1.y(), t1.x()), n2(-t2.y(), t2.x());
  Eigen::Matrix2d ata = Eigen::Matrix2d::Zero();
  Eigen::Vector2d atb = Eigen::Vector2d::Zero();
  for (const WindowPixel& px : pixels) {
    const Eigen::Vector2d x = px.position - m->corner;
    const double e = PixelEdge(n1.dot(x), n1.x(), n1.y(), m->sigma_px).value *
                     PixelEdge(n2.dot(x), n2.x(), n2.y(), m->sigma_px).value;
    const Eigen::Vector2d row(1.0, e);
    ata += row * row.transpose();
    atb += row * px.intensity;
  }
  if (!(std::abs(ata.determinant()) > 1e-9)) return;
  const Eigen::Vector2d mean_amplitude = ata.inverse() * atb;
  m->mean = mean_amplitude[0];
  m->amplitude = mean_amplitude[1];
}

enum class CornerVerdict {
  kAccepted,
  kWindowTooSmall,
  kNotConverged,
  kWrongShape,  // edges turned, low contrast, wrong colours, ran off
  kPoorFit,     // residual too large
  kUncertain,   // covariance too large
};

struct CornerFit {
  CornerVerdict verdict = CornerVerdict::kNotConverged;
  Eigen::Vector2d corner = Eigen::Vector2d::Zero();
  double amplitude = 0.0;     // grey levels
  double rms_residual = 0.0;  // grey levels
};

// Angle between two lines (directions up to sign), rad.
double LineAngle(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  const double c = std::abs(a.normalized().dot(b.normalized()));
  return std::acos(std::min(1.0, c));
}

// Fits the X-junction at the coarse corner `start` whose grid directions are
// the columns of `jacobian`. The colours are checked by the caller (from
// CornerFit::amplitude).
CornerFit RefineXCorner(const cv::Mat& gray, const Eigen::Vector2d& start,
                        const Eigen::Matrix2d& jacobian,
                        const DetectorOptions& options) {
  CornerFit out;
  XJunction m;
  m.corner = start;
  m.theta1 = std::atan2(jacobian(1, 0), jacobian(0, 0));
  m.theta2 = std::atan2(jacobian(1, 1), jacobian(0, 1));
  XFit fit;
  bool settled = false;
  Eigen::Vector2d centre = start;
  for (int round = 0; round < kXMaxRounds && !settled; ++round) {
    const std::vector<WindowPixel> pixels =
        GatherWindow(gray, centre, jacobian, options.chessboard_fit_window_px);
    if (pixels.size() < kXMinWindowPixels) {
      out.verdict = CornerVerdict::kWindowTooSmall;
      return out;
    }
    if (round == 0) FitIntensities(pixels, &m);
    fit = FitXJunction(pixels, m);
    if (!fit.converged) return out;  // kNotConverged
    m = fit.model;
    settled = (m.corner - centre).norm() < kXRecentreTolerancePx;
    centre = m.corner;
  }
  out.corner = m.corner;
  out.amplitude = m.amplitude;
  out.rms_residual = fit.rms_residual;
  if (!settled) return out;  // kNotConverged
  const Eigen::Vector2d t1(std::cos(m.theta1), std::sin(m.theta1));
  const Eigen::Vector2d t2(std::cos(m.theta2), std::sin(m.theta2));
  const Eigen::Vector2d grid_shift = jacobian.inverse() * (m.corner - start);
  if (LineAngle(t1, jacobian.col(0)) > kXMaxEdgeTurnRad ||
      LineAngle(t2, jacobian.col(1)) > kXMaxEdgeTurnRad ||
      2.0 * std::abs(m.amplitude) < kXMinContrast ||
      m.sigma_px >= kMaxBlurSigmaPx ||
      grid_shift.cwiseAbs().maxCoeff() > kXMaxGridShift) {
    out.verdict = CornerVerdict::kWrongShape;
  } else if (fit.corner_sigma_px > options.chessboard_max_corner_sigma_px) {
    out.verdict = CornerVerdict::kUncertain;
  } else {
    out.verdict = CornerVerdict::kAccepted;
  }
  return out;
}

// Refines the canonically ordered coarse corners by the X-junction fit.
// Returns, per corner, the fitted position or nothing (rejected), and
// counts the rejections in `report`.
std::vector<std::optional<Eigen::Vector2d>> RefineChessboardByFit(
    const cv::Mat& gray, const std::vector<cv::Point2f>& found, int rows,
    int cols, const DetectorOptions& options, DetectionReport* report) {
  std::vector<Eigen::Vector2d> coarse;
  coarse.reserve(found.size());
  for (const cv::Point2f& p : found) coarse.emplace_back(p.x, p.y);
  // Sign of the amplitude at corner (r, c). With the edges along the grid
  // directions g_u (theta1) and g_v (theta2), g_u x g_v > 0 (the canonical
  // order is a proper rotation), the square towards (c + 1, r + 1) lies on
  // the positive side of edge 1 and the negative side of edge 2, so its
  // grey level is mean - amplitude: amplitude > 0 when it is black, which
  // the canonical order makes true for r + c even. Which colour it has is
  // decided by the majority of the corners (the ordering falls back to
  // geometry alone when the colours are ambiguous).
  std::vector<CornerFit> fits(found.size());
  int agree = 0, disagree = 0;
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) {
      const int id = r * cols + c;
      fits[id] = RefineXCorner(gray, coarse[id],
                               GridJacobian(coarse, rows, cols, r, c), options);
      if (fits[id].verdict == CornerVerdict::kAccepted) {
        const double parity = (r + c) % 2 == 0 ? 1.0 : -1.0;
        (fits[id].amplitude * parity > 0.0 ? agree : disagree)++;
      }
    }
  }
  const double colours = agree >= disagree ? 1.0 : -1.0;
  // Residuals against the board's own: the median over its fitted corners
  // stands for the noise and the model's usual misfit.
  std::vector<double> residuals;
  for (const CornerFit& f : fits) {
    if (f.verdict == CornerVerdict::kAccepted)
      residuals.push_back(f.rms_residual);
  }
  double median_residual = 0.0;
  if (!residuals.empty()) {
    std::nth_element(residuals.begin(),
                     residuals.begin() + residuals.size() / 2, residuals.end());
    median_residual = residuals[residuals.size() / 2];
  }
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) {
      CornerFit& f = fits[r * cols + c];
      const double parity = (r + c) % 2 == 0 ? 1.0 : -1.0;
      if (f.verdict != CornerVerdict::kAccepted) continue;
      if (f.amplitude * parity * colours <= 0.0) {
        f.verdict = CornerVerdict::kWrongShape;
      } else if (f.rms_residual >
                 std::max(kXResidualMedianFactor * median_residual,
                          kXMaxResidualFraction * std::abs(f.amplitude))) {
        f.verdict = CornerVerdict::kPoorFit;
      }
    }
  }
  // Two corners that ran onto one another: both are wrong.
  std::vector<std::optional<Eigen::Vector2d>> refined(found.size());
  for (size_t i = 0; i < fits.size(); ++i) {
    if (fits[i].verdict == CornerVerdict::kAccepted)
      refined[i] = fits[i].corner;
  }
  double min_spacing_px = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < coarse.size(); ++i) {
    for (size_t k = i + 1; k < coarse.size(); ++k) {
      min_spacing_px = std::min(min_spacing_px, (coarse[i] - coarse[k]).norm());
    }
  }
  std::vector<bool> clash(found.size(), false);
  for (size_t i = 0; i < refined.size(); ++i) {
    for (size_t k = i + 1; k < refined.size(); ++k) {
      if (refined[i] && refined[k] &&
          (*refined[i] - *refined[k]).norm() <
              kXMinCornerSeparation * min_spacing_px) {
        clash[i] = clash[k] = true;
      }
    }
  }
  for (size_t i = 0; i < refined.size(); ++i) {
    if (clash[i]) {
      refined[i].reset();
      fits[i].verdict = CornerVerdict::kWrongShape;
    }
  }
  if (report != nullptr) {
    for (const CornerFit& f : fits) {
      switch (f.verdict) {
        case CornerVerdict::kAccepted:
          break;
        case CornerVerdict::kWindowTooSmall:
          ++report->rejected_window;
          break;
        case CornerVerdict::kNotConverged:
          ++report->rejected_not_converged;
          break;
        case CornerVerdict::kWrongShape:
          ++report->rejected_shape;
          break;
        case CornerVerdict::kPoorFit:
          ++report->rejected_residual;
          break;
        case CornerVerdict::kUncertain:
          ++report->rejected_uncertain;
          break;
      }
    }
  }
  return refined;
}

// ---------------------------------------------------------------------------
// Search for boards seen at grazing angles
// (DetectorOptions::chessboard_oblique_search).
//
// findChessboardCornersSB finds no board whose squares are foreshortened to
// thin slivers (in the lab: boards at 65 to 77 degrees from the line of
// sight, whose nearest corners are 5 to 9 px apart). Stretching the image
// along the compressed direction makes its squares squarer again. The
// direction is not known, so the search tries kObliqueStretches x
// kObliqueAngles affine stretches, on the region of the image that holds its
// saddle points only (the board's inner corners, where Ixx Iyy - Ixy^2 is
// strongly negative): SB takes ~0.3 s on that region, 2 to 6 s on the whole
// stretched image.
constexpr double kObliqueStretches[] = {2.0, 3.0};
constexpr double kObliqueAnglesDeg[] = {0.0, 45.0, 90.0, 135.0};
// Saddle response: Gaussian pre-blur, px; a pixel belongs to the region
// when its response exceeds this fraction of the image's strongest.
constexpr double kSaddleBlurSigmaPx = 1.0;
constexpr double kSaddleResponseFraction = 0.25;
// The region is grown by this margin (px) on every side.
constexpr int kSaddleRegionMarginPx = 24;

// Bounding box of the strong saddle points, grown by the margin and clipped
// to the image; the whole image when there are none.
cv::Rect SaddleRegion(const cv::Mat& gray) {
  cv::Mat blurred, ixx, iyy, ixy;
  gray.convertTo(blurred, CV_32F);
  cv::GaussianBlur(blurred, blurred, cv::Size(0, 0), kSaddleBlurSigmaPx);
  cv::Sobel(blurred, ixx, CV_32F, 2, 0);
  cv::Sobel(blurred, iyy, CV_32F, 0, 2);
  cv::Sobel(blurred, ixy, CV_32F, 1, 1);
  cv::Mat response = ixy.mul(ixy) - ixx.mul(iyy);  // -det(Hessian)
  double max_response = 0.0;
  cv::minMaxLoc(response, nullptr, &max_response);
  const cv::Rect image_rect(0, 0, gray.cols, gray.rows);
  if (!(max_response > 0.0)) return image_rect;
  cv::Mat strong = response > kSaddleResponseFraction * max_response;
  std::vector<cv::Point> points;
  cv::findNonZero(strong, points);
  if (points.empty()) return image_rect;
  cv::Rect box = cv::boundingRect(points);
  box.x -= kSaddleRegionMarginPx;
  box.y -= kSaddleRegionMarginPx;
  box.width += 2 * kSaddleRegionMarginPx;
  box.height += 2 * kSaddleRegionMarginPx;
  return box & image_rect;
}

// Tries SB on the saddle region stretched by each factor along each
// direction; returns the first board found, its corners mapped back to the
// image (in SB's order), or nothing.
std::optional<std::vector<cv::Point2f>> FindObliqueChessboard(
    const cv::Mat& gray, const cv::Size& pattern) {
  const cv::Rect region = SaddleRegion(gray);
  const cv::Mat roi = gray(region);
  for (const double stretch : kObliqueStretches) {
    for (const double angle_deg : kObliqueAnglesDeg) {
      // M = I + (stretch - 1) d d', d the unit stretch direction.
      const double a = angle_deg * M_PI / 180.0;
      const Eigen::Vector2d d(std::cos(a), std::sin(a));
      const Eigen::Matrix2d m =
          Eigen::Matrix2d::Identity() + (stretch - 1.0) * d * d.transpose();
      // Place the stretched region's bounding box at the origin.
      Eigen::Vector2d lo(std::numeric_limits<double>::infinity(),
                         std::numeric_limits<double>::infinity());
      Eigen::Vector2d hi = -lo;
      for (const double x : {0.0, static_cast<double>(roi.cols)}) {
        for (const double y : {0.0, static_cast<double>(roi.rows)}) {
          const Eigen::Vector2d q = m * Eigen::Vector2d(x, y);
          lo = lo.cwiseMin(q);
          hi = hi.cwiseMax(q);
        }
      }
      const cv::Matx23d forward(m(0, 0), m(0, 1), -lo.x(), m(1, 0), m(1, 1),
                                -lo.y());
      const cv::Size size(static_cast<int>(std::ceil(hi.x() - lo.x())),
                          static_cast<int>(std::ceil(hi.y() - lo.y())));
      cv::Mat stretched;
      cv::warpAffine(roi, stretched, forward, size, cv::INTER_LINEAR,
                     cv::BORDER_REPLICATE);
      std::vector<cv::Point2f> found;
      if (!cv::findChessboardCornersSB(stretched, pattern, found,
                                       cv::CALIB_CB_NORMALIZE_IMAGE) ||
          static_cast<int>(found.size()) != pattern.area()) {
        continue;
      }
      const Eigen::Matrix2d back = m.inverse();
      for (cv::Point2f& p : found) {
        const Eigen::Vector2d q = back * (Eigen::Vector2d(p.x, p.y) + lo) +
                                  Eigen::Vector2d(region.x, region.y);
        p = cv::Point2f(static_cast<float>(q.x()), static_cast<float>(q.y()));
      }
      return found;
    }
  }
  return std::nullopt;
}

CornerObservations DetectChessboard(const TargetSpec& target,
                                    const cv::Mat& gray,
                                    const DetectorOptions& options,
                                    DetectionReport* report) {
  const cv::Size pattern(target.cols, target.rows);
  std::vector<cv::Point2f> found;
  // Sector-based detector first: on a strongly tilted 1280 x 720 view of the
  // synthetic lab it takes 0.12 s where the classic one takes 15 s (with or
  // without CALIB_CB_FAST_CHECK). Its corners are refined afterwards. The
  // classic detector and the oblique search are fallbacks, only when asked.
  bool ok = cv::findChessboardCornersSB(gray, pattern, found,
                                        cv::CALIB_CB_NORMALIZE_IMAGE) &&
            static_cast<int>(found.size()) == target.NumCorners();
  if (!ok && options.chessboard_classic_fallback) {
    int flags = cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE;
    if (options.chessboard_fast_check) flags |= cv::CALIB_CB_FAST_CHECK;
    ok = cv::findChessboardCorners(gray, pattern, found, flags) &&
         static_cast<int>(found.size()) == target.NumCorners();
  }
  if (!ok && options.chessboard_oblique_search) {
    if (auto oblique = FindObliqueChessboard(gray, pattern)) {
      found = std::move(*oblique);
      ok = true;
      if (report != nullptr) report->oblique_search_used = true;
    }
  }
  if (!ok) return {};
  found = CanonicalChessboardOrder(gray, found, target.rows, target.cols);
  if (report != nullptr) report->found = true;
  CornerObservations obs;
  if (options.subpixel_refine &&
      options.chessboard_refinement == ChessboardRefinement::kXJunctionFit) {
    const std::vector<std::optional<Eigen::Vector2d>> refined =
        RefineChessboardByFit(gray, found, target.rows, target.cols, options,
                              report);
    for (int id = 0; id < target.NumCorners(); ++id) {
      if (refined[id]) obs.Add(id, *refined[id]);
    }
    return obs;
  }
  if (options.subpixel_refine) {
    // Keep the window within half a square so it never sees a neighbour.
    const double spacing =
        MinNeighbourDistance(found, target.rows, target.cols);
    const int window =
        std::min(options.subpixel_window_px,
                 static_cast<int>(std::floor(0.5 * spacing)) - 1);
    RefineCornersSubPix(gray, window, &found);
  }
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
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig =
      SymmetricEigen<Eigen::Matrix2d>(scatter);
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
                                   const DetectorOptions& options,
                                   DetectionReport* report) {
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
      if (half_width < 1.0 ||
          !RefineTagCornersByEdges(gray, half_width, &corners)) {
        if (report != nullptr) ++report->tags_unrefined;
      }
    }
    // libapriltag's p[0..3] wrap the tag starting at the corner that is
    // bottom-left on the upright printed tag (tag coordinates (-1, 1), (1, 1),
    // (1, -1), (-1, -1) with tag y pointing down the printed tag), which is
    // exactly Kalibr's k = 0..3 (target.h): no reordering.
    for (int k = 0; k < 4; ++k) {
      obs.Add(4 * id + k, Eigen::Vector2d(corners[k].x, corners[k].y));
    }
  }
  if (report != nullptr) report->found = !obs.empty();
  return obs;
}

}  // namespace

bool DetectorOptions::Check(std::string* why) const {
  std::ostringstream s;
  if (subpixel_window_px < 1 || subpixel_window_px > 30) {
    s << "subpixel_window_px must be in [1, 30], got " << subpixel_window_px;
  } else if (!(chessboard_fit_window_px >= 2.0 &&
               chessboard_fit_window_px <= 100.0)) {
    s << "chessboard_fit_window_px must be in [2, 100], got "
      << chessboard_fit_window_px;
  } else if (!(chessboard_max_corner_sigma_px > 0.0 &&
               chessboard_max_corner_sigma_px <= 10.0)) {
    s << "chessboard_max_corner_sigma_px must be in (0, 10], got "
      << chessboard_max_corner_sigma_px;
  } else if (!(apriltag_quad_decimate >= 1.0 &&
               apriltag_quad_decimate <= 8.0)) {
    s << "apriltag_quad_decimate must be in [1, 8], got "
      << apriltag_quad_decimate;
  } else if (!(min_border_distance_px >= 0.0 &&
               min_border_distance_px <= 1000.0)) {
    s << "min_border_distance_px must be in [0, 1000], got "
      << min_border_distance_px;
  }
  if (why != nullptr) *why = s.str();
  return s.str().empty();
}

CornerObservations DetectTarget(const TargetSpec& target, const cv::Mat& image,
                                const DetectorOptions& options,
                                DetectionReport* report) {
  std::string why;
  CHECK(target.Check(&why)) << "DetectTarget: invalid target: " << why;
  CHECK(options.Check(&why))
      << "DetectTarget: invalid DetectorOptions: " << why;
  if (report != nullptr) *report = DetectionReport{};
  const cv::Mat gray = ToGray(image);
  if (target.type == TargetType::kChessboard) {
    return DetectChessboard(target, gray, options, report);
  }
  return DetectAprilGrid(target, gray, options, report);
}

}  // namespace mmcal
