#include "calib/camera/stereo_planes.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <sstream>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <glog/logging.h>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "calib/camera/camera_io.h"
#include "calib/core/eigen_solvers.h"
#include "calib/core/input_error.h"
#include "calib/core/stats.h"

namespace mmcal {
namespace {

std::string SizeString(const cv::Mat& image) {
  return std::to_string(image.cols) + "x" + std::to_string(image.rows) +
         " with " + std::to_string(image.channels()) + " channel(s) of depth " +
         std::to_string(image.depth());
}

// 8-bit grey copy of a scene image; InputError when it does not fit its
// camera.
cv::Mat GreyImage(const cv::Mat& image, const CameraIntrinsics& camera,
                  const char* field) {
  const std::string expected = "an 8-bit 1- or 3-channel image of " +
                               std::to_string(camera.width) + "x" +
                               std::to_string(camera.height);
  if (image.empty())
    throw InputError("stereo planes", field, expected, "empty");
  if (image.cols != camera.width || image.rows != camera.height ||
      image.depth() != CV_8U ||
      (image.channels() != 1 && image.channels() != 3)) {
    throw InputError("stereo planes", field, expected, SizeString(image));
  }
  cv::Mat grey;
  if (image.channels() == 3) {
    cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  } else {
    grey = image.clone();
  }
  return grey;
}

int CvSgbmMode(SgbmMode mode) {
  switch (mode) {
    case SgbmMode::kSgbm:
      return cv::StereoSGBM::MODE_SGBM;
    case SgbmMode::kHh:
      return cv::StereoSGBM::MODE_HH;
    case SgbmMode::kSgbm3Way:
      return cv::StereoSGBM::MODE_SGBM_3WAY;
    case SgbmMode::kHh4:
      return cv::StereoSGBM::MODE_HH4;
  }
  return cv::StereoSGBM::MODE_SGBM;
}

// A regular subsample of at most kMaxSupportPixels of the mask's pixels.
std::vector<Eigen::Vector2d> SupportPixels(
    const std::vector<Eigen::Vector2d>& all) {
  std::vector<Eigen::Vector2d> out;
  const size_t step = std::max<size_t>(
      1, (all.size() + kMaxSupportPixels - 1) / kMaxSupportPixels);
  for (size_t i = 0; i < all.size(); i += step) out.push_back(all[i]);
  return out;
}

// Huber weight of a residual z in units of the threshold's scale.
double HuberWeight(double abs_z, double k) {
  return abs_z <= k ? 1.0 : k / abs_z;
}

struct UnitPlane {
  Eigen::Vector3d normal;
  double offset_m;
  double Distance(const Eigen::Vector3d& p) const {
    return normal.dot(p) + offset_m;
  }
};

UnitPlane Normalised(const Eigen::Vector3d& normal, double offset_m) {
  const double norm = normal.norm();
  CHECK(norm > 0 && std::isfinite(norm)) << "plane prior normal is zero";
  return {normal / norm, offset_m / norm};
}

PlaneMeasurement Failed(const std::string& name, const std::string& why) {
  PlaneMeasurement m;
  m.name = name;
  m.ok = false;
  m.message = why;
  return m;
}

// A plane in disparity space: on the rectified grid the disparity of a
// plane n_r . p + D = 0 (rectified frame) is affine in the pixel,
//   d(u, v) = abc . (u - cx', v - cy', 1),  abc = -(B / D) (n_x, n_y, f' n_z),
// so with additive disparity noise the fit is linear least squares and
// unbiased (a fit of the 3D points is not: 1/d is biased and the points'
// sigmas depend on their own errors).
struct RectifiedGeometry {
  double f, cx, cy, baseline;
  Eigen::Matrix3d left_from_rect;
  explicit RectifiedGeometry(const StereoPointCloud& cloud)
      : f(cloud.rectified_focal_px),
        cx(cloud.projection_left(0, 2)),
        cy(cloud.projection_left(1, 2)),
        baseline(cloud.baseline_m),
        left_from_rect(cloud.rect_left_from_left.transpose()) {}
  Eigen::Vector3d Row(const StereoPoint& p) const {
    return Eigen::Vector3d(p.rect_px.x() - cx, p.rect_px.y() - cy, 1.0);
  }
  // Disparity-space plane -> left-frame plane (normal oriented along
  // `orientation`). False for a plane through the camera centre.
  bool ToPlane(const Eigen::Vector3d& abc, const Eigen::Vector3d& orientation,
               UnitPlane* plane) const {
    const Eigen::Vector3d m(abc.x(), abc.y(), abc.z() / f);
    const double norm = m.norm();
    if (!(norm > 0) || !std::isfinite(norm)) return false;
    // n_r = -m D / B with D = B / |m| > 0.
    Eigen::Vector3d n = left_from_rect * (-m / norm);
    double d = baseline / norm;
    if (n.dot(orientation) < 0) {
      n = -n;
      d = -d;
    }
    *plane = {n, d};
    return true;
  }
};

// Least squares d_i = abc . row_i with weights; false when singular.
bool SolveDisparityPlane(const Eigen::Matrix3d& normal,
                         const Eigen::Vector3d& rhs, Eigen::Vector3d* abc) {
  const Eigen::LDLT<Eigen::Matrix3d> ldlt(normal);
  if (ldlt.info() != Eigen::Success || !(std::abs(normal.determinant()) > 0)) {
    return false;
  }
  *abc = ldlt.solve(rhs);
  return abc->allFinite();
}

// The measurement's covariance from the disparity plane's: (a1, a2, s) at
// centre c as functions of abc, by central differences.
Eigen::Matrix3d MeasurementJacobian(const RectifiedGeometry& geometry,
                                    const Eigen::Vector3d& abc,
                                    const UnitPlane& estimate,
                                    const Eigen::Vector3d& t1,
                                    const Eigen::Vector3d& t2,
                                    const Eigen::Vector3d& centre) {
  Eigen::Matrix3d j;
  for (int k = 0; k < 3; ++k) {
    const double h = 1e-7 * std::max(1.0, std::abs(abc(k)));
    Eigen::Vector3d values[2];
    for (int side = 0; side < 2; ++side) {
      Eigen::Vector3d q = abc;
      q(k) += side ? -h : h;
      UnitPlane p;
      CHECK(geometry.ToPlane(q, estimate.normal, &p));
      values[side] = Eigen::Vector3d(t1.dot(p.normal), t2.dot(p.normal),
                                     p.Distance(centre));
    }
    j.col(k) = (values[0] - values[1]) / (2 * h);
  }
  return j;
}

// The point on the plane, near `centre`, where the offset is uncorrelated
// with the two angles: moving the centre by delta (in the tangent basis)
// changes s by a . delta, so delta = -C_aa^-1 C_as.
Eigen::Vector3d DecorrelatedCentre(const Eigen::Matrix3d& covariance,
                                   const Eigen::Vector3d& t1,
                                   const Eigen::Vector3d& t2,
                                   const Eigen::Vector3d& centre) {
  const Eigen::Vector2d delta = -covariance.topLeftCorner<2, 2>().ldlt().solve(
      covariance.topRightCorner<2, 1>());
  return centre + delta.x() * t1 + delta.y() * t2;
}

// The candidates' rows of the disparity-plane system d_k = abc . row_k
// (RectifiedGeometry), k indexing the candidates.
struct DisparitySystem {
  std::vector<Eigen::Vector3d> rows;
  std::vector<double> disparity;
  int size() const { return static_cast<int>(rows.size()); }
  double Residual(int k, const Eigen::Vector3d& abc) const {
    return disparity[k] - abc.dot(rows[k]);
  }
  // The residuals in disparity sigmas.
  std::vector<double> Whitened(const Eigen::Vector3d& abc,
                               double sigma_d) const {
    std::vector<double> z(size());
    for (int k = 0; k < size(); ++k) z[k] = Residual(k, abc) / sigma_d;
    return z;
  }
};

DisparitySystem BuildDisparitySystem(const StereoPointCloud& cloud,
                                     const std::vector<int>& candidates,
                                     const RectifiedGeometry& geometry) {
  DisparitySystem system;
  const int n_cand = static_cast<int>(candidates.size());
  system.rows.resize(n_cand);
  system.disparity.resize(n_cand);
  for (int k = 0; k < n_cand; ++k) {
    const StereoPoint& p = cloud.points[candidates[k]];
    system.rows[k] = geometry.Row(p);
    system.disparity[k] = p.disparity_px;
  }
  return system;
}

// The prior in disparity space: abc = -(B / D) (n_x, n_y, f n_z) in the
// rectified frame.
Eigen::Vector3d PriorDisparityPlane(const StereoPointCloud& cloud,
                                    const RectifiedGeometry& geometry,
                                    const UnitPlane& prior) {
  const Eigen::Vector3d prior_rect = cloud.rect_left_from_left * prior.normal;
  return -(geometry.baseline / prior.offset_m) *
         Eigen::Vector3d(prior_rect.x(), prior_rect.y(),
                         geometry.f * prior_rect.z());
}

// Step 1: RANSAC on a random subsample of the candidates, from the prior's
// own plane: three points give abc exactly; inliers within ransac_sigmas
// disparity sigmas; planes tilted beyond max_angle_to_prior_deg from the
// prior are not scored.
Eigen::Vector3d RansacDisparityPlane(const DisparitySystem& system,
                                     const StereoPointCloud& cloud,
                                     const RectifiedGeometry& geometry,
                                     const UnitPlane& prior,
                                     const PlaneFitOptions& options) {
  const int n_cand = system.size();
  std::mt19937_64 rng(options.seed);
  std::vector<int> sample(n_cand);
  for (int k = 0; k < n_cand; ++k) sample[k] = k;
  if (n_cand > options.ransac_sample_points) {
    std::shuffle(sample.begin(), sample.end(), rng);
    sample.resize(options.ransac_sample_points);
  }
  std::uniform_int_distribution<int> pick(0,
                                          static_cast<int>(sample.size()) - 1);
  const double min_cos_to_prior =
      std::cos(options.max_angle_to_prior_deg * M_PI / 180.0);
  const double ransac_px = options.ransac_sigmas * cloud.disparity_sigma_px;
  const auto count_inliers = [&](const Eigen::Vector3d& abc) {
    int count = 0;
    for (int k : sample) {
      if (std::abs(system.Residual(k, abc)) < ransac_px) ++count;
    }
    return count;
  };
  Eigen::Vector3d best = PriorDisparityPlane(cloud, geometry, prior);
  int best_count = count_inliers(best);
  for (int it = 0; it < options.ransac_iterations; ++it) {
    Eigen::Matrix3d a;
    Eigen::Vector3d b;
    for (int r = 0; r < 3; ++r) {
      const int k = sample[pick(rng)];
      a.row(r) = system.rows[k].transpose();
      b(r) = system.disparity[k];
    }
    const Eigen::FullPivLU<Eigen::Matrix3d> lu(a);
    if (lu.rank() < 3) continue;
    const Eigen::Vector3d abc = lu.solve(b);
    UnitPlane plane;
    if (!geometry.ToPlane(abc, prior.normal, &plane) ||
        plane.normal.dot(prior.normal) < min_cos_to_prior) {
      continue;
    }
    const int count = count_inliers(abc);
    if (count > best_count) {
      best_count = count;
      best = abc;
    }
  }
  return best;
}

// Step 2: IRLS with Huber weights on the whitened residuals, scaled by
// their MAD over the current inliers; residuals beyond inlier_sigmas robust
// sigmas are dropped. Refines *abc; returns the final inlier threshold
// (whitened units).
double IrlsDisparityPlane(const DisparitySystem& system, double sigma_d,
                          const PlaneFitOptions& options,
                          Eigen::Vector3d* abc) {
  const int n_cand = system.size();
  double threshold = options.ransac_sigmas;
  std::vector<double> abs_z;
  for (int it = 0; it < options.irls_iterations; ++it) {
    const std::vector<double> z = system.Whitened(*abc, sigma_d);
    abs_z.clear();
    for (int k = 0; k < n_cand; ++k) {
      if (std::abs(z[k]) < threshold) abs_z.push_back(std::abs(z[k]));
    }
    if (static_cast<int>(abs_z.size()) < options.min_inliers) break;
    // The robust sigma of the whitened residuals.
    const double scale = std::max(1.4826 * MedianInPlace(&abs_z), 1e-6);
    threshold = options.inlier_sigmas * scale;
    Eigen::Matrix3d normal = Eigen::Matrix3d::Zero();
    Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
    for (int k = 0; k < n_cand; ++k) {
      const double a = std::abs(z[k]);
      if (a >= threshold) continue;
      const double w = HuberWeight(a / scale, options.huber_k);
      normal.noalias() += w * system.rows[k] * system.rows[k].transpose();
      rhs.noalias() += w * system.disparity[k] * system.rows[k];
    }
    Eigen::Vector3d next;
    if (!SolveDisparityPlane(normal, rhs, &next)) break;
    const double change = (next - *abc).cwiseAbs().maxCoeff();
    *abc = next;
    if (change < 1e-12) break;
  }
  return threshold;
}

// The candidates whose whitened residual is below the threshold.
std::vector<int> DisparityInliers(const DisparitySystem& system,
                                  const Eigen::Vector3d& abc, double sigma_d,
                                  double threshold) {
  const std::vector<double> z = system.Whitened(abc, sigma_d);
  std::vector<int> inliers;
  for (int k = 0; k < system.size(); ++k) {
    if (std::abs(z[k]) < threshold) inliers.push_back(k);
  }
  return inliers;
}

// Step 3's normal equations: least squares on the inliers, equal weights
// (every disparity has the same sigma).
void InlierNormalEquations(const DisparitySystem& system,
                           const std::vector<int>& inliers,
                           Eigen::Matrix3d* normal, Eigen::Vector3d* rhs) {
  *normal = Eigen::Matrix3d::Zero();
  *rhs = Eigen::Vector3d::Zero();
  for (int k : inliers) {
    normal->noalias() += system.rows[k] * system.rows[k].transpose();
    rhs->noalias() += system.disparity[k] * system.rows[k];
  }
}

// The final plane's fit statistics over its inliers.
struct InlierSummary {
  double chi2 = 0.0;    // sum of the squared disparity residuals / sigma^2
  double sum_r2 = 0.0;  // sum of the squared 3D distances to the plane, m^2
  Eigen::Vector3d sum_p = Eigen::Vector3d::Zero();  // of the points' feet
  cv::Mat mask;  // CV_8UC1, the inliers' left pixels
};

InlierSummary SummariseInliers(const StereoPointCloud& cloud,
                               const std::vector<int>& candidates,
                               const DisparitySystem& system,
                               const std::vector<int>& inliers,
                               const Eigen::Vector3d& abc,
                               const UnitPlane& plane) {
  const double sigma_d = cloud.disparity_sigma_px;
  InlierSummary summary;
  summary.mask = cv::Mat::zeros(cloud.image_size, CV_8UC1);
  for (int k : inliers) {
    const StereoPoint& p = cloud.points[candidates[k]];
    const double r = system.Residual(k, abc);
    summary.chi2 += r * r / (sigma_d * sigma_d);
    const double dist = plane.Distance(p.p_in_left);
    summary.sum_r2 += dist * dist;
    summary.sum_p += p.p_in_left - dist * plane.normal;  // on the plane
    const int u = static_cast<int>(std::lround(p.left_px.x()));
    const int v = static_cast<int>(std::lround(p.left_px.y()));
    if (u >= 0 && v >= 0 && u < summary.mask.cols && v < summary.mask.rows) {
      summary.mask.at<uint8_t>(v, u) = 255;
    }
  }
  return summary;
}

// The covariance of (a1, a2, s) from the disparity plane's (the inverse
// normal matrix, inflated by m->covariance_inflation): first at the
// inliers' mean point, then at the decorrelated centre (where m's centroid
// goes), plus the systematic floors (isotropic in the angles: the centre
// stays decorrelated). Needs m's tangent basis.
void SetStereoPlaneCovariance(
    const StereoPointCloud& cloud, const RectifiedGeometry& geometry,
    const Eigen::Vector3d& abc, const UnitPlane& plane,
    const Eigen::Matrix3d& normal, const Eigen::Vector3d& mean_point,
    const PlaneFitOptions& options, PlaneMeasurement* m) {
  const double sigma_d = cloud.disparity_sigma_px;
  const Eigen::Matrix3d abc_covariance =
      normal.inverse() * (sigma_d * sigma_d * m->covariance_inflation);
  Eigen::Vector3d centre = mean_point;
  for (int pass = 0; pass < 2; ++pass) {
    const Eigen::Matrix3d j = MeasurementJacobian(
        geometry, abc, plane, m->tangent_1, m->tangent_2, centre);
    m->covariance = j * abc_covariance * j.transpose();
    if (pass == 0) {
      centre =
          DecorrelatedCentre(m->covariance, m->tangent_1, m->tangent_2, centre);
    }
  }
  m->centroid_in_left = centre;
  const double floor_angle2 =
      options.systematic_angle_sigma_rad * options.systematic_angle_sigma_rad;
  m->covariance(0, 0) += floor_angle2;
  m->covariance(1, 1) += floor_angle2;
  m->covariance(2, 2) +=
      options.systematic_offset_sigma_m * options.systematic_offset_sigma_m;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> angles =
      SymmetricEigen<Eigen::Matrix2d>(m->covariance.topLeftCorner<2, 2>());
  m->angle_sigma_rad = std::sqrt(std::max(0.0, angles.eigenvalues()(1)));
  m->offset_sigma_m = std::sqrt(m->covariance(2, 2));
}

// The inliers sit on the rectified grid every point_stride_px pixels,
// which maps onto the left pixels with gaps of up to a stride (plus the
// remap's own small gaps): close them, with a square of half-width one
// stride, so the mask is the inliers' region (RefinePlanePhotometric erodes
// it further; dots a stride apart would vanish). The support pixels are a
// regular subsample of the region.
void SetInlierRegion(const StereoPointCloud& cloud, const cv::Mat& inlier_mask,
                     PlaneMeasurement* m) {
  const int close_px = 2 * std::max(1, cloud.point_stride_px) + 1;
  cv::morphologyEx(
      inlier_mask, m->inlier_mask_left, cv::MORPH_CLOSE,
      cv::getStructuringElement(cv::MORPH_RECT, cv::Size(close_px, close_px)));
  std::vector<Eigen::Vector2d> all;
  for (int v = 0; v < m->inlier_mask_left.rows; ++v) {
    for (int u = 0; u < m->inlier_mask_left.cols; ++u) {
      if (m->inlier_mask_left.at<uint8_t>(v, u)) all.emplace_back(u, v);
    }
  }
  m->support_left_px = SupportPixels(all);
}

// The robust fit on candidate points (indices into cloud.points), in
// disparity space (see RectifiedGeometry): RANSAC, IRLS, a final least
// squares on the inliers, then the measurement's covariance and region.
PlaneMeasurement FitCandidates(const StereoPointCloud& cloud,
                               const std::vector<int>& candidates,
                               const UnitPlane& prior, const std::string& name,
                               const PlaneFitOptions& options) {
  const double sigma_d = cloud.disparity_sigma_px;
  const int n_cand = static_cast<int>(candidates.size());
  if (n_cand < std::max(3, options.min_inliers)) {
    return Failed(name, "only " + std::to_string(n_cand) +
                            " stereo points near the prior plane (need " +
                            std::to_string(options.min_inliers) + ")");
  }
  const RectifiedGeometry geometry(cloud);
  const DisparitySystem system =
      BuildDisparitySystem(cloud, candidates, geometry);
  Eigen::Vector3d abc =
      RansacDisparityPlane(system, cloud, geometry, prior, options);
  const double threshold = IrlsDisparityPlane(system, sigma_d, options, &abc);

  // Step 3: the final least squares on the inliers.
  const std::vector<int> inliers =
      DisparityInliers(system, abc, sigma_d, threshold);
  if (static_cast<int>(inliers.size()) < options.min_inliers) {
    return Failed(name, "only " + std::to_string(inliers.size()) + " of " +
                            std::to_string(n_cand) +
                            " candidate points fit a plane (need " +
                            std::to_string(options.min_inliers) + ")");
  }
  Eigen::Matrix3d normal;
  Eigen::Vector3d rhs;
  InlierNormalEquations(system, inliers, &normal, &rhs);
  UnitPlane plane;
  if (!SolveDisparityPlane(normal, rhs, &abc) ||
      !geometry.ToPlane(abc, prior.normal, &plane)) {
    return Failed(name, "the inliers do not determine a plane (collinear?)");
  }
  const int n_in = static_cast<int>(inliers.size());
  const InlierSummary summary =
      SummariseInliers(cloud, candidates, system, inliers, abc, plane);

  PlaneMeasurement m;
  m.name = name;
  m.ok = true;
  m.message = "ok";
  m.method = PlaneMethod::kStereoPoints;
  m.normal_in_left = plane.normal;
  m.offset_m = plane.offset_m;
  PlaneTangentBasis(plane.normal, &m.tangent_1, &m.tangent_2);
  m.num_candidates = n_cand;
  m.num_inliers = n_in;
  m.rms_m = std::sqrt(summary.sum_r2 / n_in);
  m.variance_factor = summary.chi2 / (n_in - 3);
  const double stride = cloud.point_stride_px;
  m.correlation_factor = std::max(
      1.0, (options.correlation_patch_px * options.correlation_patch_px) /
               (stride * stride));
  m.covariance_inflation =
      m.correlation_factor * (options.inflate_by_variance_factor
                                  ? std::max(1.0, m.variance_factor)
                                  : 1.0);
  SetStereoPlaneCovariance(cloud, geometry, abc, plane, normal,
                           summary.sum_p / n_in, options, &m);
  SetInlierRegion(cloud, summary.mask, &m);
  return m;
}

// Candidate indices for a prior; `keep` is an extra test (exclusivity).
template <typename Keep>
std::vector<int> Candidates(const StereoPointCloud& cloud,
                            const PlanePrior& prior, const UnitPlane& plane,
                            const std::vector<ImageDisc>& excluded,
                            const PlaneFitOptions& options, const Keep& keep) {
  const bool use_mask = !prior.mask.empty();
  if (use_mask) {
    CHECK(prior.mask.type() == CV_8UC1)
        << "plane prior '" << prior.name << "': mask must be CV_8UC1";
  }
  std::vector<int> out;
  for (int i = 0; i < static_cast<int>(cloud.points.size()); ++i) {
    const StereoPoint& p = cloud.points[i];
    if (!(std::abs(plane.Distance(p.p_in_left)) <= prior.band_m)) continue;
    if (prior.box_in_left && !prior.box_in_left->contains(p.p_in_left)) {
      continue;
    }
    if (use_mask) {
      const int u = static_cast<int>(std::lround(p.left_px.x()));
      const int v = static_cast<int>(std::lround(p.left_px.y()));
      if (u < 0 || v < 0 || u >= prior.mask.cols || v >= prior.mask.rows ||
          prior.mask.at<uint8_t>(v, u) == 0) {
        continue;
      }
    }
    bool in_disc = false;
    for (const ImageDisc& disc : excluded) {
      const double r = disc.radius_px + options.disc_margin_px;
      if ((p.left_px.cast<double>() - disc.centre_px).squaredNorm() < r * r) {
        in_disc = true;
        break;
      }
    }
    if (in_disc || !keep(p)) continue;
    out.push_back(i);
  }
  return out;
}

}  // namespace

bool StereoDenseOptions::Check(std::string* why) const {
  std::ostringstream s;
  if (!(rectify_alpha >= -1.0 && rectify_alpha <= 1.0)) {
    s << "rectify_alpha must be -1 (OpenCV's default) or in [0, 1]";
  } else if (min_disparity_px < 0) {
    s << "min_disparity_px must be >= 0";
  } else if (num_disparities_px < 16 || num_disparities_px % 16 != 0) {
    s << "num_disparities_px must be a positive multiple of 16";
  } else if (block_size_px < 1 || block_size_px % 2 == 0) {
    s << "block_size_px must be odd and >= 1";
  } else if (p1_per_px < 0 || p2_per_px <= p1_per_px) {
    s << "need 0 <= p1_per_px < p2_per_px";
  } else if (uniqueness_ratio_percent < 0 || speckle_window_px < 0 ||
             speckle_range_px < 0 || pre_filter_cap < 1) {
    s << "uniqueness_ratio_percent, speckle_window_px, speckle_range_px >= 0 "
         "and pre_filter_cap >= 1";
  } else if (!(disparity_sigma_px > 0 && std::isfinite(disparity_sigma_px))) {
    s << "disparity_sigma_px must be positive";
  } else if (point_stride_px < 1) {
    s << "point_stride_px must be >= 1";
  }
  if (why) *why = s.str();
  return s.str().empty();
}

bool PlaneFitOptions::Check(std::string* why) const {
  std::ostringstream s;
  if (ransac_iterations < 0 || ransac_sample_points < 3) {
    s << "ransac_iterations >= 0 and ransac_sample_points >= 3";
  } else if (!(ransac_sigmas > 0) || !(inlier_sigmas > 0) || !(huber_k > 0)) {
    s << "ransac_sigmas, inlier_sigmas and huber_k must be positive";
  } else if (!(max_angle_to_prior_deg > 0 && max_angle_to_prior_deg <= 90)) {
    s << "max_angle_to_prior_deg must be in (0, 90]";
  } else if (irls_iterations < 1 || min_inliers < 3) {
    s << "irls_iterations >= 1 and min_inliers >= 3";
  } else if (!(correlation_patch_px >= 0) || !(disc_margin_px >= 0)) {
    s << "correlation_patch_px and disc_margin_px must be >= 0";
  } else if (!(systematic_angle_sigma_rad >= 0) ||
             !(systematic_offset_sigma_m >= 0) ||
             !std::isfinite(systematic_angle_sigma_rad) ||
             !std::isfinite(systematic_offset_sigma_m)) {
    s << "systematic_angle_sigma_rad and systematic_offset_sigma_m must be "
         "finite and >= 0";
  }
  if (why) *why = s.str();
  return s.str().empty();
}

namespace {

// Rectification of the pair with the calibrated lenses (OpenCV's R1, R2,
// P1, P2, Q) and the undistort-rectify maps of both cameras.
struct DenseRectification {
  cv::Mat r1, r2, p1, p2, q;
  cv::Mat map1x, map1y, map2x, map2y;
};

DenseRectification Rectify(const StereoRig& rig, const cv::Size& size,
                           const StereoDenseOptions& options) {
  const cv::Mat k1 = CvCameraMatrix(rig.left), d1 = CvDistortionRow(rig.left);
  const cv::Mat k2 = CvCameraMatrix(rig.right), d2 = CvDistortionRow(rig.right);
  const cv::Mat rotation =
      ToCvMat(rig.right_from_left.rotation.toRotationMatrix());
  const Eigen::Vector3d& t = rig.right_from_left.translation;
  const cv::Mat translation = (cv::Mat_<double>(3, 1) << t.x(), t.y(), t.z());
  DenseRectification rect;
  cv::stereoRectify(k1, d1, k2, d2, size, rotation, translation, rect.r1,
                    rect.r2, rect.p1, rect.p2, rect.q, cv::CALIB_ZERO_DISPARITY,
                    options.rectify_alpha, size);
  cv::initUndistortRectifyMap(k1, d1, rect.r1, rect.p1, size, CV_32FC1,
                              rect.map1x, rect.map1y);
  cv::initUndistortRectifyMap(k2, d2, rect.r2, rect.p2, size, CV_32FC1,
                              rect.map2x, rect.map2y);
  return rect;
}

// The rectified grey images and where each has a source pixel (alpha > 0
// leaves black borders that would otherwise match each other).
struct RectifiedPair {
  cv::Mat left, right;
  cv::Mat valid_left, valid_right;  // CV_8UC1, 255 where mapped
};

RectifiedPair RemapPair(const cv::Mat& left_grey, const cv::Mat& right_grey,
                        const DenseRectification& rect, const cv::Size& size) {
  RectifiedPair pair;
  cv::remap(left_grey, pair.left, rect.map1x, rect.map1y, cv::INTER_LINEAR,
            cv::BORDER_CONSTANT, 0);
  cv::remap(right_grey, pair.right, rect.map2x, rect.map2y, cv::INTER_LINEAR,
            cv::BORDER_CONSTANT, 0);
  const cv::Mat full(size, CV_8UC1, cv::Scalar(255));
  cv::remap(full, pair.valid_left, rect.map1x, rect.map1y, cv::INTER_NEAREST,
            cv::BORDER_CONSTANT, 0);
  cv::remap(full, pair.valid_right, rect.map2x, rect.map2y, cv::INTER_NEAREST,
            cv::BORDER_CONSTANT, 0);
  return pair;
}

// SGBM's disparity of the rectified pair, CV_16SC1 in 1/16 px.
cv::Mat MatchDisparity(const RectifiedPair& pair,
                       const StereoDenseOptions& options) {
  const int b2 = options.block_size_px * options.block_size_px;
  cv::Ptr<cv::StereoSGBM> sgbm = cv::StereoSGBM::create(
      options.min_disparity_px, options.num_disparities_px,
      options.block_size_px, options.p1_per_px * b2, options.p2_per_px * b2,
      options.disp12_max_diff_px, options.pre_filter_cap,
      options.uniqueness_ratio_percent, options.speckle_window_px,
      options.speckle_range_px, CvSgbmMode(options.mode));
  cv::Mat disparity16;
  sgbm->compute(pair.left, pair.right, disparity16);
  CHECK(disparity16.type() == CV_16SC1);
  return disparity16;
}

// The cloud's fixed part: noise, stride, size and the rectification.
StereoPointCloud EmptyCloud(const DenseRectification& rect,
                            const cv::Size& size,
                            const StereoDenseOptions& options) {
  StereoPointCloud cloud;
  cloud.disparity_sigma_px = options.disparity_sigma_px;
  cloud.point_stride_px = options.point_stride_px;
  cloud.image_size = size;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) {
      cloud.rect_left_from_left(r, c) = rect.r1.at<double>(r, c);
    }
    for (int c = 0; c < 4; ++c)
      cloud.projection_left(r, c) = rect.p1.at<double>(r, c);
  }
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c)
      cloud.disparity_to_depth(r, c) = rect.q.at<double>(r, c);
  }
  cloud.rectified_focal_px = rect.p1.at<double>(0, 0);
  cloud.baseline_m = -rect.p2.at<double>(0, 3) / rect.p2.at<double>(0, 0);
  return cloud;
}

// Every disparity whose pixels both images have counts (and is kept when
// keep_disparity); every point_stride_px-th is reprojected through Q into
// the left frame and becomes a point when the left lens projects it.
void ReprojectDisparities(const StereoRig& rig, const cv::Mat& disparity16,
                          const RectifiedPair& pair,
                          const StereoDenseOptions& options,
                          StereoPointCloud* cloud) {
  const cv::Size size = cloud->image_size;
  const Eigen::Matrix3d left_from_rect = cloud->rect_left_from_left.transpose();
  const Eigen::Matrix4d& qm = cloud->disparity_to_depth;
  if (options.keep_disparity) {
    cloud->disparity_px = cv::Mat(
        size, CV_32FC1, cv::Scalar(std::numeric_limits<float>::quiet_NaN()));
  }
  const int min_d16 = options.min_disparity_px * 16;
  for (int v = 0; v < size.height; ++v) {
    const int16_t* drow = disparity16.ptr<int16_t>(v);
    for (int u = 0; u < size.width; ++u) {
      const int d16 = drow[u];
      if (d16 < min_d16 || d16 <= 0) continue;
      const double d = d16 / 16.0;
      const int ur = static_cast<int>(std::floor(u - d));
      if (pair.valid_left.at<uint8_t>(v, u) == 0 || ur < 0 ||
          pair.valid_right.at<uint8_t>(v, ur) == 0 ||
          (ur + 1 < size.width &&
           pair.valid_right.at<uint8_t>(v, ur + 1) == 0)) {
        continue;
      }
      ++cloud->num_valid_px;
      if (options.keep_disparity) cloud->disparity_px.at<float>(v, u) = d;
      if (u % options.point_stride_px != 0 ||
          v % options.point_stride_px != 0) {
        continue;
      }
      const Eigen::Vector4d h = qm * Eigen::Vector4d(u, v, d, 1.0);
      if (!(h.w() > 0)) continue;
      const Eigen::Vector3d p_in_rect = h.head<3>() / h.w();
      StereoPoint point;
      point.p_in_left = left_from_rect * p_in_rect;
      const std::optional<Eigen::Vector2d> px =
          rig.left.Project(point.p_in_left);
      if (!px) continue;
      point.left_px = px->cast<float>();
      point.rect_px = Eigen::Vector2f(u, v);
      point.disparity_px = static_cast<float>(d);
      point.depth_sigma_m =
          static_cast<float>(p_in_rect.z() * options.disparity_sigma_px / d);
      cloud->points.push_back(point);
    }
  }
}

}  // namespace

// In steps: check the images, rectify, match, then reproject.
StereoPointCloud ComputeStereoPoints(const StereoRig& rig,
                                     const cv::Mat& left_image,
                                     const cv::Mat& right_image,
                                     const StereoDenseOptions& options) {
  std::string why;
  CHECK(options.Check(&why)) << why;
  const cv::Mat left_grey = GreyImage(left_image, rig.left, "left_image");
  const cv::Mat right_grey = GreyImage(right_image, rig.right, "right_image");
  if (rig.left.width != rig.right.width ||
      rig.left.height != rig.right.height) {
    throw InputError(
        "stereo planes", "rig", "left and right cameras of one image size",
        std::to_string(rig.left.width) + "x" + std::to_string(rig.left.height) +
            " and " + std::to_string(rig.right.width) + "x" +
            std::to_string(rig.right.height));
  }
  const cv::Size size(rig.left.width, rig.left.height);
  const DenseRectification rect = Rectify(rig, size, options);
  const RectifiedPair pair = RemapPair(left_grey, right_grey, rect, size);
  const cv::Mat disparity16 = MatchDisparity(pair, options);
  StereoPointCloud cloud = EmptyCloud(rect, size, options);
  ReprojectDisparities(rig, disparity16, pair, options, &cloud);
  return cloud;
}

PlaneMeasurement FitPlaneWeighted(const std::vector<Eigen::Vector3d>& points,
                                  const std::vector<double>& sigmas_m,
                                  const Eigen::Vector3d& orientation,
                                  double correlation_factor,
                                  bool inflate_by_variance_factor) {
  CHECK_EQ(points.size(), sigmas_m.size());
  CHECK(correlation_factor > 0);
  const int n_points = static_cast<int>(points.size());
  if (n_points < 4) {
    return Failed("", "a plane fit needs at least 4 points, got " +
                          std::to_string(n_points));
  }
  double sum_w = 0.0;
  Eigen::Vector3d sum_p = Eigen::Vector3d::Zero();
  for (int i = 0; i < n_points; ++i) {
    CHECK(sigmas_m[i] > 0) << "point sigma must be positive";
    const double w = 1.0 / (sigmas_m[i] * sigmas_m[i]);
    sum_w += w;
    sum_p += w * points[i];
  }
  const Eigen::Vector3d centroid = sum_p / sum_w;
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  for (int i = 0; i < n_points; ++i) {
    const Eigen::Vector3d q = points[i] - centroid;
    scatter.noalias() += q * q.transpose() / (sigmas_m[i] * sigmas_m[i]);
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig =
      SymmetricEigen<Eigen::Matrix3d>(scatter);
  const Eigen::Vector3d lambda = eig.eigenvalues();
  if (!(lambda(1) > 1e-9 * lambda(2))) {
    return Failed("", "the points are collinear: no plane");
  }
  Eigen::Vector3d n = eig.eigenvectors().col(0);
  if (n.dot(orientation) < 0) n = -n;

  PlaneMeasurement m;
  m.ok = true;
  m.message = "ok";
  m.normal_in_left = n;
  m.offset_m = -n.dot(centroid);
  m.centroid_in_left = centroid;
  PlaneTangentBasis(n, &m.tangent_1, &m.tangent_2);
  // Information of (a1, a2, s) for the residuals r_i = n.(p_i - c) +
  // a1 t1.(p_i - c) + a2 t2.(p_i - c) - s; the cross terms with s vanish
  // at the weighted centroid.
  Eigen::Matrix<double, 3, 2> basis;
  basis << m.tangent_1, m.tangent_2;
  Eigen::Matrix3d information = Eigen::Matrix3d::Zero();
  information.topLeftCorner<2, 2>() = basis.transpose() * scatter * basis;
  information(2, 2) = sum_w;
  double chi2 = 0.0, sum_r2 = 0.0;
  for (int i = 0; i < n_points; ++i) {
    const double r = n.dot(points[i] - centroid);
    sum_r2 += r * r;
    chi2 += r * r / (sigmas_m[i] * sigmas_m[i]);
  }
  m.num_inliers = n_points;
  m.rms_m = std::sqrt(sum_r2 / n_points);
  m.variance_factor = chi2 / (n_points - 3);
  m.correlation_factor = correlation_factor;
  m.covariance_inflation =
      correlation_factor *
      (inflate_by_variance_factor ? std::max(1.0, m.variance_factor) : 1.0);
  m.covariance = information.inverse() * m.covariance_inflation;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> angles =
      SymmetricEigen<Eigen::Matrix2d>(m.covariance.topLeftCorner<2, 2>());
  m.angle_sigma_rad = std::sqrt(std::max(0.0, angles.eigenvalues()(1)));
  m.offset_sigma_m = std::sqrt(m.covariance(2, 2));
  return m;
}

PlaneMeasurement MeasurePlane(const StereoPointCloud& cloud,
                              const PlanePrior& prior,
                              const std::vector<ImageDisc>& excluded,
                              const PlaneFitOptions& options) {
  std::string why;
  CHECK(options.Check(&why)) << why;
  const UnitPlane plane = Normalised(prior.normal_in_left, prior.offset_m);
  const std::vector<int> candidates =
      Candidates(cloud, prior, plane, excluded, options,
                 [](const StereoPoint&) { return true; });
  return FitCandidates(cloud, candidates, plane, prior.name, options);
}

std::vector<PlaneMeasurement> MeasurePlanes(
    const StereoPointCloud& cloud, const std::vector<PlanePrior>& priors,
    const std::vector<ImageDisc>& excluded, const PlaneFitOptions& options) {
  std::vector<PlaneMeasurement> first;
  for (const PlanePrior& prior : priors) {
    first.push_back(MeasurePlane(cloud, prior, excluded, options));
  }
  if (!options.exclusive_assignment || priors.size() < 2) return first;
  std::vector<PlaneMeasurement> out;
  for (size_t k = 0; k < priors.size(); ++k) {
    if (!first[k].ok) {
      out.push_back(first[k]);
      continue;
    }
    const UnitPlane own{first[k].normal_in_left, first[k].offset_m};
    std::vector<UnitPlane> others;
    for (size_t j = 0; j < priors.size(); ++j) {
      if (j != k && first[j].ok) {
        others.push_back({first[j].normal_in_left, first[j].offset_m});
      }
    }
    const auto nearest_is_own = [&](const StereoPoint& p) {
      const double d_own = std::abs(own.Distance(p.p_in_left));
      for (const UnitPlane& o : others) {
        if (std::abs(o.Distance(p.p_in_left)) < d_own) return false;
      }
      return true;
    };
    const UnitPlane plane =
        Normalised(priors[k].normal_in_left, priors[k].offset_m);
    const std::vector<int> candidates =
        Candidates(cloud, priors[k], plane, excluded, options, nearest_is_own);
    out.push_back(
        FitCandidates(cloud, candidates, plane, priors[k].name, options));
  }
  return out;
}

namespace {

// Catmull-Rom (Keys, a = -0.5) weights and their derivatives for a
// fractional offset t in [0, 1), taps at -1, 0, 1, 2.
void CubicWeights(double t, double w[4], double dw[4]) {
  const double t2 = t * t, t3 = t2 * t;
  w[0] = -0.5 * t3 + t2 - 0.5 * t;
  w[1] = 1.5 * t3 - 2.5 * t2 + 1.0;
  w[2] = -1.5 * t3 + 2.0 * t2 + 0.5 * t;
  w[3] = 0.5 * t3 - 0.5 * t2;
  dw[0] = -1.5 * t2 + 2.0 * t - 0.5;
  dw[1] = 4.5 * t2 - 5.0 * t;
  dw[2] = -4.5 * t2 + 4.0 * t + 0.5;
  dw[3] = 1.5 * t2 - t;
}

// Bicubic (Catmull-Rom) sample of a CV_32F image at (x, y) and its exact
// gradient (the derivative of the same interpolant, so that Gauss-Newton
// sees the function it minimises); false where the 4 x 4 support leaves the
// image. Bilinear interpolation would attenuate the texture by up to 12 %
// at half-pixel offsets for a 6 px wavelength, an error that follows the
// disparity's fractional part (measured: docs/stereo-planes.md).
bool Bicubic(const cv::Mat& image, double x, double y, double* value,
             double* grad_x, double* grad_y) {
  const int x0 = static_cast<int>(std::floor(x));
  const int y0 = static_cast<int>(std::floor(y));
  if (x0 < 1 || y0 < 1 || x0 + 2 >= image.cols || y0 + 2 >= image.rows) {
    return false;
  }
  double wx[4], dwx[4], wy[4], dwy[4];
  CubicWeights(x - x0, wx, dwx);
  CubicWeights(y - y0, wy, dwy);
  double v = 0, gx = 0, gy = 0;
  for (int j = 0; j < 4; ++j) {
    const float* row = image.ptr<float>(y0 - 1 + j) + (x0 - 1);
    double r = 0, dr = 0;
    for (int i = 0; i < 4; ++i) {
      r += wx[i] * row[i];
      dr += dwx[i] * row[i];
    }
    v += wy[j] * r;
    gx += wy[j] * dr;
    gy += dwy[j] * r;
  }
  *value = v;
  *grad_x = gx;
  *grad_y = gy;
  return true;
}

// Normalised undistorted (x, y) -> pixel Jacobian of a camera at (x, y).
Eigen::Matrix2d PixelPerNormalised(const CameraIntrinsics& camera, double x,
                                   double y) {
  constexpr double h = 1e-6;
  double ax, ay, bx, by, cx, cy, dx, dy;
  BrownConradyModel::Distort(camera.params.data(), x + h, y, &ax, &ay);
  BrownConradyModel::Distort(camera.params.data(), x - h, y, &bx, &by);
  BrownConradyModel::Distort(camera.params.data(), x, y + h, &cx, &cy);
  BrownConradyModel::Distort(camera.params.data(), x, y - h, &dx, &dy);
  Eigen::Matrix2d distortion;
  distortion << (ax - bx) / (2 * h), (cx - dx) / (2 * h), (ay - by) / (2 * h),
      (cy - dy) / (2 * h);
  return Eigen::DiagonalMatrix<double, 2>(camera.fx(), camera.fy()) *
         distortion;
}

// Pixel of a camera-frame point and its 2x3 Jacobian, Brown distortion
// included (the distortion's 2x2 Jacobian by central differences).
bool ProjectWithJacobian(const CameraIntrinsics& camera,
                         const Eigen::Vector3d& p, Eigen::Vector2d* uv,
                         Eigen::Matrix<double, 2, 3>* jacobian) {
  if (!(p.z() > 0)) return false;
  const double x = p.x() / p.z(), y = p.y() / p.z();
  double xd, yd;
  BrownConradyModel::Distort(camera.params.data(), x, y, &xd, &yd);
  *uv = Eigen::Vector2d(camera.fx() * xd + camera.cx(),
                        camera.fy() * yd + camera.cy());
  Eigen::Matrix<double, 2, 3> normalised;
  normalised << 1 / p.z(), 0, -x / p.z(), 0, 1 / p.z(), -y / p.z();
  *jacobian = PixelPerNormalised(camera, x, y) * normalised;
  return true;
}

cv::Mat FloatGrey(const cv::Mat& image, const CameraIntrinsics& camera,
                  const char* field) {
  cv::Mat out;
  GreyImage(image, camera, field).convertTo(out, CV_32F);
  return out;
}

// The photometric fit's parameters: the plane (a1, a2, s), the gain g0 and
// the bias, the vignetting ratio's (b1, b2) when it is fitted, then the
// gain field's coefficients (at most 5, degree 2).
constexpr int kMaxGainFieldTerms = 5;
constexpr int kVignettingTerms = 2;
constexpr int kMaxPhotometricParams = 5 + kVignettingTerms + kMaxGainFieldTerms;
using PhotometricRow = Eigen::Matrix<double, kMaxPhotometricParams, 1>;

int GainFieldTerms(const PhotometricPlaneOptions& options) {
  if (!options.estimate_gain_bias) return 0;
  return options.gain_field_degree == 0   ? 0
         : options.gain_field_degree == 1 ? 2
                                          : kMaxGainFieldTerms;
}

// The gain field's basis at a left pixel (PhotometricPlaneOptions::
// gain_field_degree): u', v', u'^2, u'v', v'^2.
Eigen::Matrix<double, kMaxGainFieldTerms, 1> GainFieldBasis(
    const Eigen::Vector2d& left_px, const CameraIntrinsics& left) {
  const double half_width = 0.5 * left.width;
  const double u = (left_px.x() - half_width) / half_width;
  const double v = (left_px.y() - 0.5 * left.height) / half_width;
  Eigen::Matrix<double, kMaxGainFieldTerms, 1> phi;
  phi << u, v, u * u, u * v, v * v;
  return phi;
}

// A pixel's squared radius from the camera's principal point over its
// image's half diagonal squared (PhotometricPlaneOptions::
// vignetting_ratio).
double NormalisedRadius2(const Eigen::Vector2d& px,
                         const CameraIntrinsics& camera) {
  const double half_diagonal2 =
      0.25 * (static_cast<double>(camera.width) * camera.width +
              static_cast<double>(camera.height) * camera.height);
  return (px - Eigen::Vector2d(camera.cx(), camera.cy())).squaredNorm() /
         half_diagonal2;
}

struct WallPixel {
  float intensity;
  Eigen::Vector3d ray;  // (x, y, 1), undistorted normalised
  Eigen::Vector2d left_px;
  Eigen::Vector2d left_gradient;  // of the smoothed left image, grey / px
  // The brightness terms' instrument, grey: BrightnessInstrument of the
  // raw left image (or the presmoothed image's 8 neighbours' mean at
  // PhotometricPlaneOptions::brightness_instrument_ring_px 0).
  float left_ring_mean;
  Eigen::Matrix<double, 3, 2> ray_per_px;  // d ray / d (u, v)
  int tile = -1;  // PhotometricImages::tiles index, -1: the whole image
  // The brightness model's terms of this pixel: GainFieldBasis and the
  // left image's NormalisedRadius2.
  Eigen::Matrix<double, kMaxGainFieldTerms, 1> gain_basis;
  double radius2_left;
};

}  // namespace

bool PhotometricPlaneOptions::Check(std::string* why) const {
  std::ostringstream s;
  if (max_iterations < 1 || pixel_stride < 1 || erode_px < 0 ||
      min_pixels < 10 || correlation_radius_px < 0 || footprint_tile_px < 0 ||
      brightness_instrument_ring_px < 0) {
    s << "max_iterations >= 1, pixel_stride >= 1, erode_px >= 0, "
         "correlation_radius_px >= 0, footprint_tile_px >= 0, "
         "brightness_instrument_ring_px >= 0 and min_pixels >= 10";
  } else if (!(huber_k > 0) || !(inlier_sigmas > 0)) {
    s << "huber_k and inlier_sigmas must be positive";
  } else if (gain_field_degree < 0 || gain_field_degree > 2) {
    s << "gain_field_degree must be 0, 1 or 2";
  } else if (!(correlation_patch_px >= 0) || !(convergence_px > 0) ||
             !(disc_margin_px >= 0) || !(presmooth_sigma_px >= 0) ||
             !(native_blur_sigma_px >= 0) || !(jacobian_smoothing_px >= 0)) {
    s << "correlation_patch_px, disc_margin_px, presmooth_sigma_px, "
         "native_blur_sigma_px and "
         "jacobian_smoothing_px >= 0 and "
         "convergence_px > 0";
  }
  if (why) *why = s.str();
  return s.str().empty();
}

bool StereoPlanesOptions::Check(std::string* why) const {
  std::string sub;
  if (!dense.Check(&sub)) {
    if (why) *why = "dense: " + sub;
    return false;
  }
  if (!fit.Check(&sub)) {
    if (why) *why = "fit: " + sub;
    return false;
  }
  if (!photometric.Check(&sub)) {
    if (why) *why = "photometric: " + sub;
    return false;
  }
  if (why) why->clear();
  return true;
}

namespace {

// A part of the right image low-passed with one tile's footprint kernel:
// right pixel (x, y) is image(y - origin.y, x - origin.x).
struct RightTile {
  cv::Mat image;  // empty: the tile uses the whole (isotropic) right image
  cv::Point origin;
};

// The images the photometric fit compares (grey, float, given the same
// presmoothing so they stay comparable), the wall mask eroded by erode_px,
// and the left image smoothed for the left-side Jacobian. With
// match_footprints the right image seen by left pixel (u, v) is that of
// tile TileOf(u, v) when its image is set; else `right`.
struct PhotometricImages {
  cv::Mat left, right;
  cv::Mat raw_left;  // the left image before the presmoothing
  cv::Mat mask;      // never the caller's mask eroded in place
  cv::Mat smooth;    // a new buffer when smoothed: left itself stays as it is
  std::vector<RightTile> tiles;
  int tile_px = 0;  // 0: one tile (index 0) when tiles is not empty
  int tiles_per_row = 1;
  int TileOf(int u, int v) const {
    if (tiles.empty()) return -1;
    if (tile_px == 0) return tiles[0].image.empty() ? -1 : 0;
    const int k = (v / tile_px) * tiles_per_row + u / tile_px;
    return tiles[k].image.empty() ? -1 : k;
  }
};

// The right pixel that sees the point of the plane n . p + d = 0 (left
// frame, unit n) on left pixel `left_px`'s ray; nullopt where the left
// pixel has no ray, the ray runs along the plane, or the point has no right
// pixel. `fold` is FoldRadius(rig.left).
std::optional<Eigen::Vector2d> RightPixelOnPlane(
    const StereoRig& rig, double fold, const Eigen::Vector3d& n, double d,
    const Eigen::Vector2d& left_px) {
  const std::optional<Eigen::Vector2d> xy = rig.left.Unproject(left_px, fold);
  if (!xy) return std::nullopt;
  const Eigen::Vector3d ray(xy->x(), xy->y(), 1.0);
  if (!(std::abs(n.dot(ray)) > 1e-9)) return std::nullopt;
  return rig.right.Project(rig.right_from_left * ((-d / n.dot(ray)) * ray));
}

// The left-to-right warp of the plane n . p + d = 0 (right px per left px)
// at left pixel `left_px`, by central differences; nullopt where a ray
// misses the plane or a camera.
std::optional<Eigen::Matrix2d> WarpJacobianAt(const StereoRig& rig, double fold,
                                              const Eigen::Vector3d& n,
                                              double d,
                                              const Eigen::Vector2d& left_px) {
  Eigen::Matrix2d a;
  constexpr double kStepPx = 0.5;
  for (int k = 0; k < 2; ++k) {
    const Eigen::Vector2d step = kStepPx * Eigen::Vector2d::Unit(k);
    const std::optional<Eigen::Vector2d> plus =
        RightPixelOnPlane(rig, fold, n, d, left_px + step);
    const std::optional<Eigen::Vector2d> minus =
        RightPixelOnPlane(rig, fold, n, d, left_px - step);
    if (!plus || !minus) return std::nullopt;
    a.col(k) = (*plus - *minus) / (2 * kStepPx);
  }
  return a;
}

// The right image's footprint kernel for warp Jacobian `a`: the covariance
// A (native^2 + presmooth^2) A^T - native^2 I (px^2), symmetrised; nullopt
// when it is not positive definite.
std::optional<Eigen::Matrix2d> FootprintBlur(
    const Eigen::Matrix2d& a, const PhotometricPlaneOptions& options) {
  const double native2 = std::pow(options.native_blur_sigma_px, 2);
  const Eigen::Matrix2d c =
      (native2 + std::pow(options.presmooth_sigma_px, 2)) * a * a.transpose() -
      native2 * Eigen::Matrix2d::Identity();
  if (!(c.allFinite() && c.determinant() > 0 && c.trace() > 0)) {
    return std::nullopt;
  }
  return Eigen::Matrix2d(0.5 * (c + c.transpose()));
}

// The half width (px) of AnisotropicBlur's kernel for covariance `c`.
int BlurHalfWidth(const Eigen::Matrix2d& c) {
  return std::max(
      1, static_cast<int>(std::ceil(3.0 * std::sqrt(c.diagonal().maxCoeff()))));
}

// `source` low-passed by the Gaussian of covariance `c` (px^2) into
// *out. `source` may be a region of a larger image, whose pixels around
// it then enter the filter (BORDER_REFLECT only at the image's border).
void AnisotropicBlur(const Eigen::Matrix2d& c, const cv::Mat& source,
                     cv::Mat* out) {
  const Eigen::Matrix2d information = c.inverse();
  const int half = BlurHalfWidth(c);
  cv::Mat kernel(2 * half + 1, 2 * half + 1, CV_32F);
  double sum = 0.0;
  for (int dv = -half; dv <= half; ++dv) {
    for (int du = -half; du <= half; ++du) {
      const Eigen::Vector2d x(du, dv);
      const double w = std::exp(-0.5 * x.dot(information * x));
      kernel.at<float>(dv + half, du + half) = static_cast<float>(w);
      sum += w;
    }
  }
  kernel /= sum;
  cv::filter2D(source, *out, -1, kernel, cv::Point(-1, -1), 0,
               cv::BORDER_REFLECT);
}

// The bounding box (right px) of the right pixels that see the left
// region [x0, x1) x [y0, y1) on the plane n . p + d = 0, grown by
// `margin_px` and clipped to size; empty when a corner has no right pixel.
cv::Rect RightRegionOfLeftTile(const StereoRig& rig, double fold,
                               const Eigen::Vector3d& n, double d, int x0,
                               int y0, int x1, int y1, int margin_px,
                               const cv::Size& size) {
  Eigen::AlignedBox2d box;
  for (const Eigen::Vector2d& corner :
       {Eigen::Vector2d(x0, y0), Eigen::Vector2d(x1, y0),
        Eigen::Vector2d(x0, y1), Eigen::Vector2d(x1, y1)}) {
    const std::optional<Eigen::Vector2d> uv =
        RightPixelOnPlane(rig, fold, n, d, corner);
    if (!uv || !uv->allFinite()) return {};
    box.extend(*uv);
  }
  const cv::Rect grown(
      static_cast<int>(std::floor(box.min().x())) - margin_px,
      static_cast<int>(std::floor(box.min().y())) - margin_px,
      static_cast<int>(std::ceil(box.max().x() - box.min().x())) +
          2 * margin_px + 1,
      static_cast<int>(std::ceil(box.max().y() - box.min().y())) +
          2 * margin_px + 1);
  return grown & cv::Rect(0, 0, size.width, size.height);
}

// How far (px) a tile's right region reaches beyond the initial plane's
// warp of its corners: the plane's moves during the fit and the bicubic
// support.
constexpr int kTileSlackPx = 16;

// Per tile of the left image (PhotometricImages::tiles) that holds a mask
// pixel: A at the tile's centre on the initial plane, and the region of
// the right image its pixels see, blurred with that tile's footprint
// kernel from `right` (presmoothed nowhere). A tile whose A or kernel
// cannot be had keeps an empty image (the isotropic right image).
void PrepareFootprintTiles(const StereoRig& rig, const cv::Mat& right,
                           const PlaneMeasurement& initial,
                           const PhotometricPlaneOptions& options,
                           PhotometricImages* images) {
  const Eigen::Vector3d n = initial.normal_in_left.normalized();
  const double d = -n.dot(initial.centroid_in_left);
  const double fold = FoldRadius(rig.left);
  const cv::Size size = images->left.size();
  if (options.footprint_tile_px == 0) {
    // One A, at the centroid, for the whole image.
    images->tile_px = 0;
    images->tiles.assign(1, RightTile{});
    const std::optional<Eigen::Vector2d> centre =
        rig.left.Project(initial.centroid_in_left);
    if (!centre) return;
    const std::optional<Eigen::Matrix2d> a =
        WarpJacobianAt(rig, fold, n, d, *centre);
    if (!a) return;
    if (const std::optional<Eigen::Matrix2d> c = FootprintBlur(*a, options)) {
      AnisotropicBlur(*c, right, &images->tiles[0].image);
    }
    return;
  }
  const int t = options.footprint_tile_px;
  images->tile_px = t;
  images->tiles_per_row = (size.width + t - 1) / t;
  const int rows = (size.height + t - 1) / t;
  images->tiles.assign(images->tiles_per_row * rows, RightTile{});
  for (int ty = 0; ty < rows; ++ty) {
    for (int tx = 0; tx < images->tiles_per_row; ++tx) {
      const int x0 = tx * t, y0 = ty * t;
      const int x1 = std::min(x0 + t, size.width);
      const int y1 = std::min(y0 + t, size.height);
      if (cv::countNonZero(images->mask(cv::Rect(x0, y0, x1 - x0, y1 - y0))) ==
          0) {
        continue;
      }
      const std::optional<Eigen::Matrix2d> a = WarpJacobianAt(
          rig, fold, n, d, Eigen::Vector2d(0.5 * (x0 + x1), 0.5 * (y0 + y1)));
      if (!a) continue;
      const std::optional<Eigen::Matrix2d> c = FootprintBlur(*a, options);
      if (!c) continue;
      const cv::Rect region =
          RightRegionOfLeftTile(rig, fold, n, d, x0, y0, x1, y1,
                                BlurHalfWidth(*c) + kTileSlackPx, size);
      if (region.empty()) continue;
      RightTile& tile = images->tiles[ty * images->tiles_per_row + tx];
      AnisotropicBlur(*c, right(region), &tile.image);
      tile.origin = region.tl();
    }
  }
}

PhotometricImages PreparePhotometricImages(
    const StereoRig& rig, const cv::Mat& left_image, const cv::Mat& right_image,
    const cv::Mat& pixel_mask, const PlaneMeasurement& initial,
    const PhotometricPlaneOptions& options) {
  PhotometricImages images;
  images.raw_left = FloatGrey(left_image, rig.left, "left_image");
  images.left = images.raw_left;  // the presmoothing writes a new buffer
  images.right = FloatGrey(right_image, rig.right, "right_image");
  CHECK(pixel_mask.type() == CV_8UC1 && pixel_mask.size() == images.left.size())
      << "pixel_mask must be CV_8UC1 of the left image's size";
  if (options.presmooth_sigma_px > 0) {
    images.left = cv::Mat();
    cv::GaussianBlur(images.raw_left, images.left, cv::Size(),
                     options.presmooth_sigma_px);
  }
  const cv::Mat filled =
      options.fill_holes ? FillMaskHoles(pixel_mask) : pixel_mask;
  if (options.erode_px > 0) {
    const int k = 2 * options.erode_px + 1;
    cv::erode(filled, images.mask,
              cv::getStructuringElement(cv::MORPH_RECT, cv::Size(k, k)));
  } else {
    images.mask = filled;
  }
  if (options.presmooth_sigma_px > 0) {
    // The right image: the left footprint mapped through the warp, less
    // the right pixel's own native blur, per tile; isotropic where that
    // cannot be had.
    if (options.match_footprints) {
      PrepareFootprintTiles(rig, images.right, initial, options, &images);
    }
    cv::GaussianBlur(images.right, images.right, cv::Size(),
                     options.presmooth_sigma_px);
  }
  if (options.jacobian_from_left && options.jacobian_smoothing_px > 0) {
    cv::GaussianBlur(images.left, images.smooth, cv::Size(),
                     options.jacobian_smoothing_px);
  } else {
    images.smooth = images.left;
  }
  return images;
}

// The mean of `image` over the square ring at Chebyshev distance `radius`
// about (u, v), indices clamped to the image.
double RingMean(const cv::Mat& image, int u, int v, int radius) {
  const auto at = [&](int x, int y) {
    return static_cast<double>(image.at<float>(
        std::clamp(y, 0, image.rows - 1), std::clamp(x, 0, image.cols - 1)));
  };
  double sum = 0.0;
  for (int d = -radius; d < radius; ++d) {
    sum += at(u + d, v - radius) + at(u + radius, v + d) +
           at(u - d, v + radius) + at(u - radius, v - d);
  }
  return sum / (8.0 * radius);
}

// The brightness instrument's kernel on the raw left image: centre_weight
// on the pixel plus (1 - centre_weight) on the mean of its ring at
// Chebyshev distance ring_px, with the centre's weight chosen so that the
// kernel is orthogonal to the presmoothing's (its output uncorrelated with
// the presmoothed pixel's noise when the raw noise is white) at a DC gain
// of 1: w0 c + w_ring (1 - c) = 0, w0 the presmoothing kernel's centre and
// w_ring its mean over the ring (OpenCV's discrete kernel, as
// cv::GaussianBlur takes it).
struct InstrumentKernel {
  int ring_px = 1;
  double centre_weight = 0.0;
};

InstrumentKernel BrightnessInstrumentKernel(
    const PhotometricPlaneOptions& options) {
  InstrumentKernel kernel;
  kernel.ring_px = options.brightness_instrument_ring_px;
  const double sigma = options.presmooth_sigma_px;
  if (!(sigma > 0) || kernel.ring_px <= 0) return kernel;
  const int taps = cvRound(sigma * 8 + 1) | 1;  // OpenCV's for float images
  const cv::Mat g = cv::getGaussianKernel(taps, sigma, CV_64F);
  const int c = taps / 2;
  const auto w = [&](int du, int dv) {
    const int a = std::abs(du), b = std::abs(dv);
    return a > c || b > c ? 0.0 : g.at<double>(c + a) * g.at<double>(c + b);
  };
  const int r = kernel.ring_px;
  double ring = 0.0;
  for (int d = -r; d < r; ++d) {
    ring += w(d, -r) + w(r, d) + w(-d, r) + w(-r, -d);
  }
  ring /= 8.0 * r;
  const double w0 = w(0, 0);
  kernel.centre_weight = -ring / (w0 - ring);
  return kernel;
}

// The wall pixel at (u, v), its ray xy (undistorted normalised).
WallPixel MakeWallPixel(const StereoRig& rig, const PhotometricImages& images,
                        int u, int v, const Eigen::Vector2d& xy,
                        const InstrumentKernel& instrument) {
  const cv::Mat& left = images.left;
  const cv::Mat& smooth = images.smooth;
  WallPixel pixel;
  pixel.intensity = left.at<float>(v, u);
  pixel.ray = Eigen::Vector3d(xy.x(), xy.y(), 1.0);
  pixel.left_px = Eigen::Vector2d(u, v);
  // Central differences of the symmetric blur: the pixel's own value has
  // weight zero, and the antisymmetric difference is uncorrelated with
  // the pixel's presmoothed noise, so the gradient is independent of its
  // residual's noise.
  pixel.left_gradient =
      0.5 *
      Eigen::Vector2d(smooth.at<float>(v, u + 1) - smooth.at<float>(v, u - 1),
                      smooth.at<float>(v + 1, u) - smooth.at<float>(v - 1, u));
  // The brightness instrument (BrightnessInstrumentKernel): a symmetric
  // mean of the presmoothed image is correlated with the pixel's
  // presmoothed noise, so it is taken on the raw image with a kernel
  // orthogonal to the presmoothing's.
  pixel.left_ring_mean = static_cast<float>(
      instrument.ring_px > 0
          ? instrument.centre_weight * images.raw_left.at<float>(v, u) +
                (1.0 - instrument.centre_weight) *
                    RingMean(images.raw_left, u, v, instrument.ring_px)
          : RingMean(left, u, v, 1));
  pixel.ray_per_px.setZero();
  pixel.ray_per_px.topRows<2>() =
      PixelPerNormalised(rig.left, xy.x(), xy.y()).inverse();
  return pixel;
}

// The wall's left pixels (every pixel_stride-th of the mask, outside the
// discs, that the left lens unprojects) and their rays, fixed through the
// iterations.
std::vector<WallPixel> CollectWallPixels(
    const StereoRig& rig, const PhotometricImages& images,
    const std::vector<ImageDisc>& excluded,
    const PhotometricPlaneOptions& options) {
  const cv::Mat& mask = images.mask;
  const double fold = FoldRadius(rig.left);
  const InstrumentKernel instrument = BrightnessInstrumentKernel(options);
  std::vector<WallPixel> pixels;
  for (int v = 1; v + 1 < mask.rows; v += options.pixel_stride) {
    const uint8_t* mrow = mask.ptr<uint8_t>(v);
    for (int u = 1; u + 1 < mask.cols; u += options.pixel_stride) {
      if (mrow[u] == 0) continue;
      bool in_disc = false;
      for (const ImageDisc& disc : excluded) {
        const double r = disc.radius_px + options.disc_margin_px;
        if ((Eigen::Vector2d(u, v) - disc.centre_px).squaredNorm() < r * r) {
          in_disc = true;
          break;
        }
      }
      if (in_disc) continue;
      const std::optional<Eigen::Vector2d> xy =
          rig.left.Unproject(Eigen::Vector2d(u, v), fold);
      if (!xy) continue;
      pixels.push_back(MakeWallPixel(rig, images, u, v, *xy, instrument));
      WallPixel& pixel = pixels.back();
      pixel.tile = images.TileOf(u, v);
      pixel.gain_basis = GainFieldBasis(pixel.left_px, rig.left);
      pixel.radius2_left = NormalisedRadius2(pixel.left_px, rig.left);
    }
  }
  return pixels;
}

// The state of one photometric plane fit, carried between its steps: the
// plane (unit normal n, and s, the distance of `centre` to it), the
// brightness model I_left(x) = G(x, y) I_right(y) + bias at the right
// pixel y of left pixel x, with the gain G = (gain + sum_k gain_field_k
// phi_k(x)) W(x) / W(y), W = 1 + b1 r^2 + b2 r^4 at each image's
// NormalisedRadius2 (W = 1 without the vignetting ratio), and, after
// Evaluate(), each wall pixel's residual e_i = I_left - (G I_right + bias)
// and Jacobian rows in (a1, a2, s, gain, bias, [b1, b2,] gain_field...),
// a1 and a2 the normal's angles about PlaneTangentBasis(n).
struct PhotometricFit {
  PhotometricFit(const StereoRig& rig, const cv::Mat& right,
                 const std::vector<RightTile>& tiles,
                 const std::vector<WallPixel>& pixels,
                 const PlaneMeasurement& initial,
                 const PhotometricPlaneOptions& options)
      : rig(rig),
        right(right),
        tiles(tiles),
        pixels(pixels),
        options(options),
        rotation_rl(rig.right_from_left.rotation.toRotationMatrix()),
        translation_rl(rig.right_from_left.translation),
        num_vignetting_terms(options.estimate_gain_bias &&
                                     options.vignetting_ratio
                                 ? kVignettingTerms
                                 : 0),
        num_gain_terms(GainFieldTerms(options)),
        num_params(options.estimate_gain_bias
                       ? 5 + num_vignetting_terms + num_gain_terms
                       : 3),
        n_pixels(static_cast<int>(pixels.size())),
        n(initial.normal_in_left.normalized()),
        centre(initial.centroid_in_left),
        s(n.dot(centre) + initial.offset_m),
        e(n_pixels),
        jac(n_pixels),
        est(n_pixels),
        shift_per_m(n_pixels),
        valid(n_pixels),
        point(n_pixels) {}

  // One pass: residuals, Jacobian rows and the per-pixel shift dy/dlambda
  // (px/m) for the convergence test; t1, t2 become n's tangent basis.
  void Evaluate();
  // The robust sigma of the residuals within the current threshold (MAD)
  // and from it the next threshold, inlier_sigmas robust sigmas; false
  // when fewer than 10 residuals are left.
  bool RobustScale();
  bool Inlier(int i) const { return valid[i] && std::abs(e[i]) < threshold; }
  // Adds a Newton step in the first num_params coordinates.
  void Apply(const Eigen::VectorXd& step);
  // The largest pixel shift of that step over a subsample of the pixels:
  // the angles move points by |t.(c - X)|.
  double MaxShiftPx(const Eigen::VectorXd& step) const;

  const StereoRig& rig;
  const cv::Mat& right;  // where a pixel has no tile
  const std::vector<RightTile>& tiles;
  const std::vector<WallPixel>& pixels;
  const PhotometricPlaneOptions& options;
  const Eigen::Matrix3d rotation_rl;
  const Eigen::Vector3d translation_rl;
  const int num_vignetting_terms;
  const int num_gain_terms;
  const int num_params;
  const int n_pixels;

  Eigen::Vector3d n, centre;
  double s;
  double gain = 1.0, bias = 0.0;
  Eigen::Matrix<double, kMaxGainFieldTerms, 1> gain_field =
      Eigen::Matrix<double, kMaxGainFieldTerms, 1>::Zero();
  Eigen::Vector2d vignetting = Eigen::Vector2d::Zero();  // b1, b2
  Eigen::Vector3d t1, t2;
  // jac: the exact Jacobian of e (the right image's interpolated gradient);
  // est: the rows of the estimating equation sum est_i e_i = 0, noise-free
  // with respect to e_i when jacobian_from_left (else est = jac: plain
  // Gauss-Newton).
  std::vector<double> e;
  std::vector<PhotometricRow> jac, est;
  std::vector<double> shift_per_m;
  std::vector<uint8_t> valid;
  std::vector<Eigen::Vector3d> point;  // the pixel's point on the plane
  double scale = 0.0, threshold = std::numeric_limits<double>::infinity();
  std::vector<double> abs_e;  // RobustScale's buffer
};

void PhotometricFit::Evaluate() {
  PlaneTangentBasis(n, &t1, &t2);
  const double d = s - n.dot(centre);
  for (int i = 0; i < n_pixels; ++i) {
    valid[i] = 0;
    const Eigen::Vector3d& ray = pixels[i].ray;
    const double nr = n.dot(ray);
    if (!(std::abs(nr) > 1e-12)) continue;
    const double lambda = -d / nr;
    if (!(lambda > 0)) continue;
    const Eigen::Vector3d x_left = lambda * ray;
    Eigen::Vector2d uv;
    Eigen::Matrix<double, 2, 3> dproj;
    if (!ProjectWithJacobian(rig.right, rotation_rl * x_left + translation_rl,
                             &uv, &dproj)) {
      continue;
    }
    double ir, gx, gy;
    const int tile = pixels[i].tile;
    if (tile < 0 ? !Bicubic(right, uv.x(), uv.y(), &ir, &gx, &gy)
                 : !Bicubic(tiles[tile].image, uv.x() - tiles[tile].origin.x,
                            uv.y() - tiles[tile].origin.y, &ir, &gx, &gy)) {
      continue;
    }
    const Eigen::Vector2d duv_dlambda = dproj * (rotation_rl * ray);
    // lambda = (n(a).c - s) / (n(a).r): d lambda / d a_k = t_k.(c - X) /
    // (n.r), d lambda / d s = -1 / (n.r).
    const Eigen::Vector3d c_minus_x = centre - x_left;
    const Eigen::Vector3d dlambda(t1.dot(c_minus_x) / nr,
                                  t2.dot(c_minus_x) / nr, -1.0 / nr);
    const Eigen::Matrix<double, kMaxGainFieldTerms, 1>& phi =
        pixels[i].gain_basis;
    // The field's unused coefficients stay 0, and so do b1, b2 without the
    // vignetting ratio.
    const double field_gain = gain + gain_field.dot(phi);
    const double r2_left = pixels[i].radius2_left;
    const double r2_right = NormalisedRadius2(uv, rig.right);
    const Eigen::Vector2d powers_left(r2_left, r2_left * r2_left);
    const Eigen::Vector2d powers_right(r2_right, r2_right * r2_right);
    const double w_left = 1.0 + vignetting.dot(powers_left);
    const double w_right = 1.0 + vignetting.dot(powers_right);
    const double ratio = w_left / w_right;
    const double local_gain = field_gain * ratio;
    // d ratio / d (b1, b2)
    const Eigen::Vector2d dratio =
        (powers_left * w_right - powers_right * w_left) / (w_right * w_right);
    const int field_start = 5 + num_vignetting_terms;
    const auto rows = [&](double grad_x, double grad_y, double intensity,
                          PhotometricRow* j) {
      const double di_dlambda =
          grad_x * duv_dlambda.x() + grad_y * duv_dlambda.y();
      j->setZero();
      j->head<3>() = -local_gain * di_dlambda * dlambda;
      (*j)(3) = -intensity * ratio;
      (*j)(4) = -1.0;
      for (int k = 0; k < num_vignetting_terms; ++k)
        (*j)(5 + k) = -intensity * field_gain * dratio(k);
      for (int k = 0; k < num_gain_terms; ++k)
        (*j)(field_start + k) = -intensity * ratio * phi(k);
    };
    rows(gx, gy, ir, &jac[i]);
    if (options.jacobian_from_left) {
      // grad_y I_right = grad_x I_left A^-1 / gain, A = dy/dx the warp's
      // Jacobian: d X / d ray = lambda (I - ray n^T / (n . ray)).
      const Eigen::Matrix3d dx_dray =
          lambda * (Eigen::Matrix3d::Identity() - ray * n.transpose() / nr);
      const Eigen::Matrix2d warp =
          dproj * rotation_rl * dx_dray * pixels[i].ray_per_px;
      const Eigen::Vector2d g =
          warp.transpose().lu().solve(pixels[i].left_gradient) / local_gain;
      rows(g.x(), g.y(), (pixels[i].left_ring_mean - bias) / local_gain,
           &est[i]);
    } else {
      est[i] = jac[i];
    }
    e[i] = pixels[i].intensity - (local_gain * ir + bias);
    shift_per_m[i] = duv_dlambda.norm();
    point[i] = x_left;
    valid[i] = 1;
  }
}

bool PhotometricFit::RobustScale() {
  abs_e.clear();
  for (int i = 0; i < n_pixels; ++i) {
    if (Inlier(i)) abs_e.push_back(std::abs(e[i]));
  }
  if (abs_e.size() < 10) return false;
  scale = std::max(1.4826 * MedianInPlace(&abs_e), 1e-6);
  threshold = options.inlier_sigmas * scale;
  return true;
}

void PhotometricFit::Apply(const Eigen::VectorXd& step) {
  n = (n + step(0) * t1 + step(1) * t2).normalized();
  s += step(2);
  if (options.estimate_gain_bias) {
    gain += step(3);
    bias += step(4);
    for (int k = 0; k < num_vignetting_terms; ++k) vignetting(k) += step(5 + k);
    for (int k = 0; k < num_gain_terms; ++k)
      gain_field(k) += step(5 + num_vignetting_terms + k);
  }
}

double PhotometricFit::MaxShiftPx(const Eigen::VectorXd& step) const {
  double max_shift_px = 0.0;
  for (int i = 0; i < n_pixels; i += 97) {
    if (!valid[i]) continue;
    const double nr = std::abs(n.dot(pixels[i].ray));
    const double dl =
        (std::abs(step(0) * t1.dot(centre - point[i])) +
         std::abs(step(1) * t2.dot(centre - point[i])) + std::abs(step(2))) /
        std::max(nr, 1e-12);
    max_shift_px = std::max(max_shift_px, dl * shift_per_m[i]);
  }
  return max_shift_px;
}

// Newton on the estimating equation, Huber-weighted over the inliers:
// sum w est_i (e_i + jac_i . step) = 0. False when singular or not finite.
bool NewtonStep(const PhotometricFit& fit, Eigen::VectorXd* step) {
  using Square =
      Eigen::Matrix<double, kMaxPhotometricParams, kMaxPhotometricParams>;
  Square h = Square::Zero();
  PhotometricRow g = PhotometricRow::Zero();
  for (int i = 0; i < fit.n_pixels; ++i) {
    if (!fit.Inlier(i)) continue;
    const double w =
        HuberWeight(std::abs(fit.e[i]) / fit.scale, fit.options.huber_k);
    h.noalias() += w * fit.est[i] * fit.jac[i].transpose();
    g.noalias() += w * fit.est[i] * fit.e[i];
  }
  const int num_params = fit.num_params;
  const Eigen::MatrixXd hp = h.topLeftCorner(num_params, num_params);
  const Eigen::FullPivLU<Eigen::MatrixXd> step_lu(hp);
  if (step_lu.rank() < num_params) return false;
  *step = -step_lu.solve(g.head(num_params));
  return step->allFinite();
}

// The iterations, until a step moves no pixel by convergence_px; returns
// how many ran.
int IteratePhotometric(PhotometricFit* fit, bool* converged) {
  int iteration = 0;
  *converged = false;
  for (; iteration < fit->options.max_iterations && !*converged; ++iteration) {
    fit->Evaluate();
    if (!fit->RobustScale()) break;
    Eigen::VectorXd step;
    if (!NewtonStep(*fit, &step)) break;
    fit->Apply(step);
    *converged = fit->MaxShiftPx(step) < fit->options.convergence_px;
  }
  return iteration;
}

// Moves the centre to the inliers' mean point on the plane (the plane
// stays); false, leaving it, when fewer than min_pixels inliers remain.
bool RecentreOnInliers(PhotometricFit* fit, int* count) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  *count = 0;
  for (int i = 0; i < fit->n_pixels; ++i) {
    if (fit->Inlier(i)) {
      sum += fit->point[i];
      ++*count;
    }
  }
  if (*count < fit->options.min_pixels) return false;
  const double d_final = fit->s - fit->n.dot(fit->centre);
  fit->centre = sum / *count;
  fit->s = fit->n.dot(fit->centre) + d_final;  // ~0: points on the plane
  return true;
}

// The inliers on the left pixel grid, for the residuals' autocovariance:
// the inlier index at each pixel (-1 elsewhere) and its neighbours at grid
// lags (du, dv), in pixel_stride steps.
struct InlierGrid {
  InlierGrid(const PhotometricFit& fit, const cv::Size& size)
      : fit(fit), index(size, CV_32SC1, cv::Scalar(-1)) {
    for (int i = 0; i < fit.n_pixels; ++i) {
      if (fit.Inlier(i)) {
        index.at<int>(static_cast<int>(fit.pixels[i].left_px.y()),
                      static_cast<int>(fit.pixels[i].left_px.x())) = i;
      }
    }
  }
  // The inlier at lag (du, dv) from inlier i, or -1.
  int Neighbour(int i, int du, int dv) const {
    const int step = fit.options.pixel_stride;
    const int u = static_cast<int>(fit.pixels[i].left_px.x()) + du * step;
    const int v = static_cast<int>(fit.pixels[i].left_px.y()) + dv * step;
    if (u < 0 || v < 0 || u >= index.cols || v >= index.rows) return -1;
    return index.at<int>(v, u);
  }

  const PhotometricFit& fit;
  cv::Mat index;
};

// C(lag), the residuals' autocovariance over lags up to `radius` grid
// steps, estimated from the residuals themselves; row-major over
// (dv, du) in [-radius, radius]^2.
std::vector<double> ResidualAutocovariance(const PhotometricFit& fit,
                                           const InlierGrid& grid, int radius) {
  const int side = 2 * radius + 1;
  std::vector<double> autocov(side * side, 0.0);
  std::vector<int> pairs(side * side, 0);
  for (int i = 0; i < fit.n_pixels; ++i) {
    if (!fit.Inlier(i)) continue;
    for (int dv = -radius; dv <= radius; ++dv) {
      for (int du = -radius; du <= radius; ++du) {
        const int j = grid.Neighbour(i, du, dv);
        if (j < 0) continue;
        autocov[(dv + radius) * side + du + radius] += fit.e[i] * fit.e[j];
        ++pairs[(dv + radius) * side + du + radius];
      }
    }
  }
  for (int k = 0; k < side * side; ++k) {
    autocov[k] = pairs[k] > 0 ? autocov[k] / pairs[k] : 0.0;
  }
  return autocov;
}

// The estimating equation's rows projected on the plane's parameters:
// q_i = P est_i with P the first 3 rows of A^-1 (A the equation's
// derivative), so that the plane's covariance is sum_i sum_j q_i q_j^T
// cov(e_i, e_j) and the gain field's parameters cost nothing in it.
std::vector<Eigen::Vector3d> PlaneRows(const PhotometricFit& fit,
                                       const Eigen::MatrixXd& plane_rows) {
  std::vector<Eigen::Vector3d> q(fit.n_pixels, Eigen::Vector3d::Zero());
  for (int i = 0; i < fit.n_pixels; ++i) {
    if (fit.Inlier(i)) q[i] = plane_rows * fit.est[i].head(fit.num_params);
  }
  return q;
}

// The plane's sandwich for correlated residuals: sum_i sum_lag q_i
// q_(i+lag)^T C(lag).
Eigen::Matrix3d CorrelatedPlaneCovariance(const PhotometricFit& fit,
                                          const InlierGrid& grid,
                                          const std::vector<Eigen::Vector3d>& q,
                                          const std::vector<double>& autocov,
                                          int radius) {
  const int side = 2 * radius + 1;
  Eigen::Matrix3d sandwich = Eigen::Matrix3d::Zero();
  for (int i = 0; i < fit.n_pixels; ++i) {
    if (!fit.Inlier(i)) continue;
    Eigen::Vector3d weighted_neighbours = Eigen::Vector3d::Zero();
    for (int dv = -radius; dv <= radius; ++dv) {
      for (int du = -radius; du <= radius; ++du) {
        const int j = grid.Neighbour(i, du, dv);
        if (j < 0) continue;
        weighted_neighbours +=
            autocov[(dv + radius) * side + du + radius] * q[j];
      }
    }
    sandwich.noalias() += q[i] * weighted_neighbours.transpose();
  }
  return 0.5 * (sandwich + sandwich.transpose());
}

// The plane's covariance from the final pass, and how it came about.
struct PhotometricCovariance {
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();  // (a1, a2, s)
  // The residual correlation's effect on the offset's variance (1: the
  // pixels treated as independent).
  double hac_factor = 1.0;
  double sum_e2 = 0.0;  // over the inliers
  int inliers = 0;
};

// Residuals of neighbouring pixels are correlated (the right image's
// bicubic taps overlap, and its interpolation error follows the texture):
// the sandwich over the correlated residuals replaces the independent
// covariance in *out, unless it is not positive definite.
void AddResidualCorrelation(const PhotometricFit& fit,
                            const cv::Size& mask_size,
                            const std::vector<Eigen::Vector3d>& q,
                            const std::string& name,
                            PhotometricCovariance* out) {
  const int radius = fit.options.correlation_radius_px;
  const InlierGrid grid(fit, mask_size);
  const std::vector<double> autocov = ResidualAutocovariance(fit, grid, radius);
  const Eigen::Matrix3d sandwich =
      CorrelatedPlaneCovariance(fit, grid, q, autocov, radius);
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> check =
      SymmetricEigen<Eigen::Matrix3d>(sandwich);
  if (check.eigenvalues().minCoeff() > 0) {
    out->hac_factor = sandwich(2, 2) / out->covariance(2, 2);  // reported only
    out->covariance = sandwich;
  } else {
    LOG(WARNING) << "plane '" << name
                 << "': residual autocovariance not positive; pixels "
                    "treated as independent";
  }
}

// A = sum est_i jac_i^T (the estimating equation's derivative); the
// plane's covariance is the top-left block of A^-1 B A^-T with B = sum
// est_i est_i^T sigma_e^2 for independent residuals, then with their
// correlation over up to correlation_radius_px grid steps
// (AddResidualCorrelation). False when the equations are singular.
bool EstimatingEquationCovariance(const PhotometricFit& fit,
                                  const cv::Size& mask_size,
                                  const std::string& name,
                                  PhotometricCovariance* out) {
  const int num_params = fit.num_params;
  Eigen::MatrixXd h = Eigen::MatrixXd::Zero(num_params, num_params);
  for (int i = 0; i < fit.n_pixels; ++i) {
    if (!fit.Inlier(i)) continue;
    h.noalias() +=
        fit.est[i].head(num_params) * fit.jac[i].head(num_params).transpose();
    out->sum_e2 += fit.e[i] * fit.e[i];
    ++out->inliers;
  }
  const Eigen::FullPivLU<Eigen::MatrixXd> lu(h);
  if (lu.rank() < num_params || out->inliers <= num_params) return false;
  const double sigma_e2 = out->sum_e2 / (out->inliers - num_params);
  const std::vector<Eigen::Vector3d> q =
      PlaneRows(fit, lu.inverse().topRows(3));
  Eigen::Matrix3d independent = Eigen::Matrix3d::Zero();
  for (int i = 0; i < fit.n_pixels; ++i) {
    if (fit.Inlier(i)) independent.noalias() += q[i] * q[i].transpose();
  }
  out->covariance = independent * sigma_e2;
  if (fit.options.correlation_radius_px > 0) {
    AddResidualCorrelation(fit, mask_size, q, name, out);
  }
  return true;
}

// The measurement: the plane at its decorrelated centre (where the offset
// is uncorrelated with the angles: s' = s + a . delta), the covariance
// times the extra patch factor, the support and the fit's figures.
PlaneMeasurement SummarisePhotometric(const PhotometricFit& fit,
                                      const PhotometricCovariance& result,
                                      const std::string& name, bool converged,
                                      int iterations) {
  const PhotometricPlaneOptions& options = fit.options;
  const double stride = options.pixel_stride;
  const double correlation_factor =
      std::max(1.0, options.correlation_patch_px *
                        options.correlation_patch_px / (stride * stride));
  Eigen::Matrix3d plane_covariance = result.covariance * correlation_factor;
  const Eigen::Vector3d decorrelated =
      DecorrelatedCentre(plane_covariance, fit.t1, fit.t2, fit.centre);
  Eigen::Matrix3d shift = Eigen::Matrix3d::Identity();
  shift(2, 0) = fit.t1.dot(decorrelated - fit.centre);
  shift(2, 1) = fit.t2.dot(decorrelated - fit.centre);
  plane_covariance = shift * plane_covariance * shift.transpose();

  PlaneMeasurement m;
  m.name = name;
  m.ok = true;
  m.message = converged
                  ? "ok"
                  : "ok (not converged in " +
                        std::to_string(options.max_iterations) + " iterations)";
  m.method = PlaneMethod::kPhotometric;
  m.normal_in_left = fit.n;
  m.offset_m = fit.s - fit.n.dot(fit.centre);
  m.centroid_in_left = decorrelated;
  m.tangent_1 = fit.t1;
  m.tangent_2 = fit.t2;
  m.covariance = plane_covariance;
  m.num_candidates = fit.n_pixels;
  m.num_inliers = result.inliers;
  std::vector<Eigen::Vector2d> used;
  double sum_r2 = 0.0;
  for (int i = 0; i < fit.n_pixels; ++i) {
    if (!fit.Inlier(i)) continue;
    used.push_back(fit.pixels[i].left_px);
    const double r = fit.n.dot(fit.point[i]) + m.offset_m;
    sum_r2 += r * r;
  }
  m.support_left_px = SupportPixels(used);
  // ~0: the points lie on the plane.
  m.rms_m = std::sqrt(sum_r2 / result.inliers);
  m.variance_factor = 1.0;  // sigma_e is estimated from the residuals
  m.correlation_factor = result.hac_factor * correlation_factor;
  m.covariance_inflation = m.correlation_factor;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> angles =
      SymmetricEigen<Eigen::Matrix2d>(m.covariance.topLeftCorner<2, 2>());
  m.angle_sigma_rad = std::sqrt(std::max(0.0, angles.eigenvalues()(1)));
  m.offset_sigma_m = std::sqrt(m.covariance(2, 2));
  m.photometric_rms = std::sqrt(result.sum_e2 / result.inliers);
  m.gain = fit.gain;
  m.bias = fit.bias;
  m.gain_field.assign(fit.gain_field.data(),
                      fit.gain_field.data() + fit.num_gain_terms);
  if (fit.num_vignetting_terms > 0) m.vignetting_ratio = fit.vignetting;
  m.iterations = iterations;
  return m;
}

}  // namespace

// The plane-induced warp of the wall's left pixels into the right image,
// fitted in steps: prepare the images, collect the wall pixels, iterate
// Newton on the estimating equation, recentre on the inliers, then the
// covariance and the measurement.
PlaneMeasurement RefinePlanePhotometric(
    const StereoRig& rig, const cv::Mat& left_image, const cv::Mat& right_image,
    const PlaneMeasurement& initial, const cv::Mat& pixel_mask,
    const std::vector<ImageDisc>& excluded,
    const PhotometricPlaneOptions& options) {
  std::string why;
  CHECK(options.Check(&why)) << why;
  CHECK(initial.ok) << "plane '" << initial.name << "': " << initial.message;
  const PhotometricImages images = PreparePhotometricImages(
      rig, left_image, right_image, pixel_mask, initial, options);
  const std::vector<WallPixel> pixels =
      CollectWallPixels(rig, images, excluded, options);
  const int n_pixels = static_cast<int>(pixels.size());
  if (n_pixels < options.min_pixels) {
    return Failed(initial.name, "only " + std::to_string(n_pixels) +
                                    " wall pixels for the photometric fit");
  }
  PhotometricFit fit(rig, images.right, images.tiles, pixels, initial, options);
  bool converged = false;
  const int iterations = IteratePhotometric(&fit, &converged);

  // Final pass: centre at the inliers' mean point on the plane, the
  // covariance over the inliers there.
  fit.Evaluate();
  if (!fit.RobustScale()) {
    return Failed(initial.name, "photometric fit: no valid pixels left");
  }
  int count = 0;
  if (!RecentreOnInliers(&fit, &count)) {
    return Failed(initial.name, "photometric fit: only " +
                                    std::to_string(count) + " inlier pixels");
  }
  fit.Evaluate();
  PhotometricCovariance covariance;
  if (!EstimatingEquationCovariance(fit, images.mask.size(), initial.name,
                                    &covariance)) {
    return Failed(initial.name,
                  "photometric fit: singular normal equations (no texture?)");
  }
  return SummarisePhotometric(fit, covariance, initial.name, converged,
                              iterations);
}

std::vector<std::string> PlaneRigSensitivity::Names() {
  static const char* kIntrinsics[9] = {"fx", "fy", "cx", "cy", "k1",
                                       "k2", "p1", "p2", "k3"};
  std::vector<std::string> names;
  for (const char* cam : {"left_", "right_"}) {
    for (const char* p : kIntrinsics) names.push_back(std::string(cam) + p);
  }
  for (const char* p : {"rx", "ry", "rz", "tx", "ty", "tz"}) {
    names.push_back(std::string("right_from_left_") + p);
  }
  return names;
}

StereoRig PerturbedStereoRig(
    const StereoRig& rig,
    const Eigen::Matrix<double, kStereoCalibrationSize, 1>& q) {
  StereoRig out = rig;
  for (int i = 0; i < 9; ++i) {
    out.left.params[i] += q(i);
    out.right.params[i] += q(9 + i);
  }
  const Eigen::Vector3d r = q.segment<3>(18);
  const double angle = r.norm();
  const Eigen::Quaterniond dr =
      angle > 0 ? Eigen::Quaterniond(Eigen::AngleAxisd(angle, r / angle))
                : Eigen::Quaterniond::Identity();
  out.right_from_left = Rigid3d(dr * rig.right_from_left.rotation,
                                rig.right_from_left.translation + q.tail<3>());
  return out;
}

PlaneRigSensitivity PlaneSensitivityToStereoCalibration(
    const StereoRig& rig, const PlaneMeasurement& measured) {
  using Vector24 = Eigen::Matrix<double, kStereoCalibrationSize, 1>;
  PlaneRigSensitivity out;
  if (!measured.ok || measured.support_left_px.size() < 3) {
    out.message = "no support pixels";
    return out;
  }
  const Eigen::Vector3d n0 = measured.normal_in_left;
  const Eigen::Vector3d& c = measured.centroid_in_left;
  const double s0 = n0.dot(c) + measured.offset_m;
  Eigen::Vector3d t1, t2;
  PlaneTangentBasis(n0, &t1, &t2);
  const std::vector<Eigen::Vector2d>& support = measured.support_left_px;
  // Right pixels of the support pixels for plane (a1, a2, s) and rig
  // perturbation q.
  const auto right_pixels = [&](const Eigen::Vector3d& theta, const Vector24& q,
                                Eigen::VectorXd* px) {
    const StereoRig r = PerturbedStereoRig(rig, q);
    const double fold = FoldRadius(r.left);
    const Eigen::Vector3d n = (n0 + theta(0) * t1 + theta(1) * t2).normalized();
    const double d = s0 + theta(2) - n.dot(c);
    px->resize(2 * support.size());
    for (size_t i = 0; i < support.size(); ++i) {
      const std::optional<Eigen::Vector2d> uv =
          RightPixelOnPlane(r, fold, n, d, support[i]);
      if (!uv) return false;
      px->segment<2>(2 * i) = *uv;
    }
    return true;
  };
  const int rows = 2 * static_cast<int>(support.size());
  Eigen::MatrixXd j_plane(rows, 3), j_rig(rows, kStereoCalibrationSize);
  Eigen::VectorXd plus, minus;
  const Vector24 q0 = Vector24::Zero();
  // Steps: 1e-6 rad and m for the plane and the extrinsic, 1e-4 px for
  // focal lengths and principal points, 1e-7 for distortion.
  for (int k = 0; k < 3; ++k) {
    Eigen::Vector3d step = Eigen::Vector3d::Zero();
    step(k) = 1e-6;
    if (!right_pixels(step, q0, &plus) || !right_pixels(-step, q0, &minus)) {
      out.message = "a support pixel does not project into the right camera";
      return out;
    }
    j_plane.col(k) = (plus - minus) / (2 * step(k));
  }
  for (int k = 0; k < kStereoCalibrationSize; ++k) {
    const int within = k < 18 ? k % 9 : -1;
    Vector24 step = q0;
    step(k) = within < 0 ? 1e-6 : (within < 4 ? 1e-4 : 1e-7);
    if (!right_pixels(Eigen::Vector3d::Zero(), step, &plus) ||
        !right_pixels(Eigen::Vector3d::Zero(), -step, &minus)) {
      out.message = "a support pixel does not project into the right camera";
      return out;
    }
    j_rig.col(k) = (plus - minus) / (2 * step(k));
  }
  const Eigen::Matrix3d normal = j_plane.transpose() * j_plane;
  const Eigen::LDLT<Eigen::Matrix3d> ldlt(normal);
  if (ldlt.info() != Eigen::Success || !(normal.determinant() > 0)) {
    out.message = "degenerate support";
    return out;
  }
  // The matches y_i stay; the plane moves to keep them:
  // delta theta = -(Jp^T Jp)^-1 Jp^T Jq delta q.
  out.jacobian = -ldlt.solve(j_plane.transpose() * j_rig);
  out.ok = true;
  out.message = "ok";
  return out;
}

Eigen::MatrixXd JointPlaneCovariance(
    const std::vector<PlaneMeasurement>& measured,
    const std::vector<PlaneRigSensitivity>& sensitivities,
    const Eigen::MatrixXd& calibration_covariance) {
  CHECK_EQ(measured.size(), sensitivities.size());
  CHECK(calibration_covariance.rows() == kStereoCalibrationSize &&
        calibration_covariance.cols() == kStereoCalibrationSize);
  const int n = static_cast<int>(measured.size());
  Eigen::MatrixXd out = Eigen::MatrixXd::Zero(3 * n, 3 * n);
  for (int i = 0; i < n; ++i) {
    out.block<3, 3>(3 * i, 3 * i) = measured[i].covariance;
    for (int j = 0; j < n; ++j) {
      out.block<3, 3>(3 * i, 3 * j) += sensitivities[i].jacobian *
                                       calibration_covariance *
                                       sensitivities[j].jacobian.transpose();
    }
  }
  return out;
}

cv::Mat FillMaskHoles(const cv::Mat& mask) {
  cv::Mat background = mask == 0, labels, stats, centroids;
  const int count =
      cv::connectedComponentsWithStats(background, labels, stats, centroids, 4);
  std::vector<uint8_t> fill(count, 0);
  for (int k = 1; k < count; ++k) {
    const int x = stats.at<int>(k, cv::CC_STAT_LEFT);
    const int y = stats.at<int>(k, cv::CC_STAT_TOP);
    const int w = stats.at<int>(k, cv::CC_STAT_WIDTH);
    const int h = stats.at<int>(k, cv::CC_STAT_HEIGHT);
    const bool on_border =
        x == 0 || y == 0 || x + w == mask.cols || y + h == mask.rows;
    fill[k] = !on_border;
  }
  cv::Mat out = mask.clone();
  for (int v = 0; v < out.rows; ++v) {
    const int* row = labels.ptr<int>(v);
    uint8_t* o = out.ptr<uint8_t>(v);
    for (int u = 0; u < out.cols; ++u) {
      if (fill[row[u]]) o[u] = 255;
    }
  }
  return out;
}

cv::Mat SplitAtCreases(const StereoRig& rig,
                       const std::vector<PlaneMeasurement>& planes, int k) {
  const PlaneMeasurement& own = planes[k];
  cv::Mat mask = own.inlier_mask_left.clone();
  std::vector<cv::Point> pixels;
  cv::findNonZero(mask, pixels);
  if (pixels.empty()) return mask;
  const double fold = FoldRadius(rig.left);
  std::vector<Eigen::Vector3d> rays(pixels.size());
  std::vector<uint8_t> has_ray(pixels.size(), 0);
  for (size_t i = 0; i < pixels.size(); ++i) {
    const std::optional<Eigen::Vector2d> xy =
        rig.left.Unproject(Eigen::Vector2d(pixels[i].x, pixels[i].y), fold);
    if (!xy) continue;
    rays[i] = Eigen::Vector3d(xy->x(), xy->y(), 1.0);
    has_ray[i] = 1;
  }
  const Eigen::Vector3d n_k = own.normal_in_left.normalized();
  const double d_k = own.offset_m / own.normal_in_left.norm();
  for (size_t j = 0; j < planes.size(); ++j) {
    if (static_cast<int>(j) == k || !planes[j].ok) continue;
    const Eigen::Vector3d n_j = planes[j].normal_in_left.normalized();
    const double d_j = planes[j].offset_m / planes[j].normal_in_left.norm();
    // +1: the ray meets k first, -1: j first, 0: no conflict.
    std::vector<int8_t> order(pixels.size(), 0);
    int first = 0, last = 0;
    for (size_t i = 0; i < pixels.size(); ++i) {
      if (!has_ray[i]) continue;
      const double depth_k = -d_k / n_k.dot(rays[i]);
      const double depth_j = -d_j / n_j.dot(rays[i]);
      if (!(depth_k > 0) || !(depth_j > 0)) continue;
      order[i] = depth_k < depth_j ? 1 : -1;
      (order[i] > 0 ? first : last) += 1;
    }
    const int8_t keep = first >= last ? 1 : -1;
    for (size_t i = 0; i < pixels.size(); ++i) {
      if (order[i] != 0 && order[i] != keep) {
        mask.at<uint8_t>(pixels[i]) = 0;
      }
    }
  }
  return mask;
}

StereoPlanesResult MeasureStereoPlanes(const StereoRig& rig,
                                       const cv::Mat& left_image,
                                       const cv::Mat& right_image,
                                       const std::vector<PlanePrior>& priors,
                                       const std::vector<ImageDisc>& excluded,
                                       const StereoPlanesOptions& options) {
  std::string why;
  CHECK(options.Check(&why)) << why;
  StereoPlanesResult result;
  result.cloud =
      ComputeStereoPoints(rig, left_image, right_image, options.dense);
  result.stereo_planes =
      MeasurePlanes(result.cloud, priors, excluded, options.fit);
  for (size_t k = 0; k < result.stereo_planes.size(); ++k) {
    const PlaneMeasurement& m = result.stereo_planes[k];
    if (!options.refine || !m.ok) {
      result.planes.push_back(m);
      continue;
    }
    const cv::Mat mask =
        options.split_at_creases
            ? SplitAtCreases(rig, result.stereo_planes, static_cast<int>(k))
            : m.inlier_mask_left;
    result.planes.push_back(RefinePlanePhotometric(
        rig, left_image, right_image, m, mask, excluded, options.photometric));
  }
  return result;
}

}  // namespace mmcal
