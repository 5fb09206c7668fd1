// The room corner's wall planes measured by the stereo camera, in the LEFT
// camera frame (docs/stereo-planes.md): dense stereo of one
// scene pair, then a robust plane fit to the stereo points near each plane
// prior, with the measurement's covariance for the extrinsic solver's plane
// correspondence residual (residuals/plane_correspondence.h).
//
// Dense stereo (ComputeStereoPoints). The pair is rectified with the
// calibrated rig, distortion included (cv::stereoRectify with
// CALIB_ZERO_DISPARITY; alpha 0 gives the rectification of
// ComputeStereoRectification in calib/camera/camera_io.h), matched by
// cv::StereoSGBM (1/16 px disparities) and every valid rectified pixel
// (u, v) with disparity d is reprojected by Q to p_in_rect =
// (u - cx', v - cy', f') * B / d, then p_in_left = R1^T p_in_rect
// (R1 = rect_left_from_left). Units: metres, pixels.
//
// Sigma model. A disparity error e ~ N(0, disparity_sigma_px^2) moves the
// point along its left ray: dp/dd = -p / d, so the point's covariance is
// rank one, sigma_d^2 (p / d)(p / d)^T; its depth sigma is Z sigma_d / d
// (= Z^2 sigma_d / (f' B)) and its sigma across a plane n . p + offset = 0
// is |n . p| sigma_d / d = |offset| sigma_d / d (StereoPoint::
// SigmaAcross). Disparities of neighbouring pixels share most of their
// matching window and SGBM's smoothness terms, so their errors are not
// independent; the plane covariance counts one independent sample per
// `correlation_patch_px` squared pixels (see PlaneFitOptions), and is
// inflated further by the fit's variance factor when the residuals are
// larger than the stated sigmas. docs/stereo-planes.md has the derivation
// and the figures measured on the synthetic lab.
//
// Plane fit (MeasurePlane / MeasurePlanes). For each prior (a plane in the
// left frame, e.g. the lidar's wall mapped through an initial extrinsic)
// the candidates are the stereo points within band_m of it, optionally
// inside a box and an image mask and outside given image discs (the balls).
// RANSAC (three points, inliers within ransac_sigmas of their own sigma
// across the hypothesis) finds the wall among them; iteratively reweighted
// least squares with Huber weights on the whitened residuals, scaled by
// their MAD, refines it; points beyond inlier_sigmas robust sigmas are
// dropped (balls, the table, the neighbouring wall near the corner), and a
// final weighted total-least-squares fit on the inliers gives the
// measurement.
#pragma once

#include <cmath>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <opencv2/core.hpp>

#include "calib/camera/stereo_rig.h"

namespace mmcal {

// The tangent basis (t1, t2) of a unit normal n in which a plane
// measurement's two normal angles are expressed: t1 = unit(a x n) with a
// the coordinate axis least aligned with n (ties go to the lower axis
// index), t2 = n x t1, so (t1, t2, n) is right-handed. A perturbed normal
// reads n' = unit(n + a1 t1 + a2 t2) for angles a1, a2 (rad). The residual
// of residuals/plane_correspondence.h uses this same function.
inline void PlaneTangentBasis(const Eigen::Vector3d& n, Eigen::Vector3d* t1,
                              Eigen::Vector3d* t2) {
  const Eigen::Vector3d a = n.cwiseAbs();
  int axis = 0;
  if (a.y() < a[axis]) axis = 1;
  if (a.z() < a[axis]) axis = 2;
  *t1 = Eigen::Vector3d::Unit(axis).cross(n).normalized();
  *t2 = n.cross(*t1);
}

enum class SgbmMode { kSgbm, kHh, kSgbm3Way, kHh4 };  // cv::StereoSGBM::MODE_*

// Dense stereo. Defaults for the 1280 x 720 MYNT EYE D1000 pair (120 mm
// baseline) and walls 1-4 m away: at f' ~ 750 px the disparity is ~90 px
// at 1 m and ~22 px at 4 m.
struct StereoDenseOptions {
  // cv::stereoRectify's free scaling: 0 keeps only valid pixels (the
  // rectification of calib/camera/camera_io.h), 1 keeps every source pixel.
  double rectify_alpha = 0.0;
  int min_disparity_px = 8;      // smallest disparity searched (~11 m)
  int num_disparities_px = 112;  // search range, a multiple of 16 (to ~0.75 m)
  int block_size_px = 5;         // SGBM matching window, odd, >= 1
  // SGBM smoothness penalties per channel and window pixel: P1 =
  // p1_per_px * block_size^2, P2 = p2_per_px * block_size^2 (OpenCV's
  // suggested 8 and 32); P2 > P1.
  int p1_per_px = 8;
  int p2_per_px = 32;
  int uniqueness_ratio_percent = 10;  // best cost beats the second by this
  int speckle_window_px = 100;  // blobs of fewer pixels are removed (0: off)
  int speckle_range_px = 2;     // disparity step that splits a blob
  int disp12_max_diff_px = 1;   // left-right check (-1: off)
  int pre_filter_cap = 63;      // SGBM's x-derivative clip
  SgbmMode mode = SgbmMode::kSgbm;
  // 1-sigma of a matched disparity (px), for the points' sigmas.
  double disparity_sigma_px = 0.3;
  int point_stride_px = 1;     // keep every k-th rectified pixel in u and v
  bool keep_disparity = true;  // keep the disparity image in the result
  bool Check(std::string* why) const;
};

// One stereo point.
struct StereoPoint {
  Eigen::Vector3d p_in_left = Eigen::Vector3d::Zero();  // metres
  Eigen::Vector2f left_px = Eigen::Vector2f::Zero();  // unrectified left pixel
  Eigen::Vector2f rect_px = Eigen::Vector2f::Zero();  // rectified pixel
  float disparity_px = 0.0f;
  float depth_sigma_m = 0.0f;  // sigma of Z in the rectified frame
  // Sigma across a plane of unit normal n (left frame) through the point:
  // |n . p| sigma_d / d.
  double SigmaAcross(const Eigen::Vector3d& n, double sigma_d_px) const {
    return std::abs(n.dot(p_in_left)) * sigma_d_px / disparity_px;
  }
};

struct StereoPointCloud {
  std::vector<StereoPoint> points;
  double disparity_sigma_px = 0.0;  // as in the options
  double rectified_focal_px = 0.0;  // f' of P1
  double baseline_m = 0.0;          // B = -P2(0,3) / f'
  int point_stride_px = 1;
  // p_in_rect = rect_left_from_left * p_in_left (R1).
  Eigen::Matrix3d rect_left_from_left = Eigen::Matrix3d::Identity();
  Eigen::Matrix<double, 3, 4> projection_left =
      Eigen::Matrix<double, 3, 4>::Zero();                       // P1
  Eigen::Matrix4d disparity_to_depth = Eigen::Matrix4d::Zero();  // Q
  cv::Mat disparity_px;  // CV_32F, rectified left grid, NaN where invalid
  cv::Size image_size;   // of the left (and right) images
  int num_valid_px = 0;  // rectified pixels with a disparity
};

// Rectifies, matches and reprojects one pair (8-bit, 1 or 3 channels, BGR,
// each of its camera's size). Throws InputError for an empty image, one of
// another size than its camera, or an unsupported type; CHECK-fails on
// options that fail Check().
StereoPointCloud ComputeStereoPoints(const StereoRig& rig,
                                     const cv::Mat& left_image,
                                     const cv::Mat& right_image,
                                     const StereoDenseOptions& options = {});

// A disc of the left (unrectified) image whose points are not used.
struct ImageDisc {
  Eigen::Vector2d centre_px = Eigen::Vector2d::Zero();
  double radius_px = 0.0;
};

// Where to look for one plane: n . p + offset = 0 in the left frame.
struct PlanePrior {
  std::string name;  // for messages ("east wall")
  // The measured normal is oriented like this one (normalised on use).
  Eigen::Vector3d normal_in_left = Eigen::Vector3d::UnitZ();
  double offset_m = 0.0;
  double band_m = 0.15;  // candidates lie within this of the prior plane
  // Optional: candidates inside this box (left frame, metres).
  std::optional<Eigen::AlignedBox3d> box_in_left;
  // Optional: CV_8UC1 of the left image's size, non-zero where usable.
  cv::Mat mask;
};

struct PlaneFitOptions {
  int ransac_iterations = 300;
  // RANSAC hypotheses are scored on at most this many random candidates.
  int ransac_sample_points = 4000;
  double ransac_sigmas = 3.0;  // RANSAC inlier: |r| < this * point sigma
  // Hypotheses tilted more than this from the prior are not considered.
  double max_angle_to_prior_deg = 10.0;
  int irls_iterations = 15;    // Huber reweighting rounds
  double huber_k = 1.345;      // Huber threshold, robust sigmas
  double inlier_sigmas = 3.0;  // final inliers: |r| < this * robust sigma
  int min_inliers = 200;       // fewer: the measurement is not ok
  // Errors of stereo points closer than this (rectified px) are treated as
  // one: the covariance counts N * stride^2 / patch^2 independent points
  // (when that is below N). Default: the SGBM window of 5 px (measured on
  // the lab: docs/stereo-planes.md).
  double correlation_patch_px = 5.0;
  // Inflate the covariance by the fit's variance factor when it exceeds 1.
  bool inflate_by_variance_factor = true;
  // Systematic floors added in quadrature to the covariance (each normal
  // angle, and the offset): SGBM's smoothness terms pull a slanted wall's
  // disparities towards fronto-parallel, an error no point count averages
  // away (measured on the lab's corner walls: 0.07-0.23 deg and 0.03-0.27
  // mm, against noise-only sigmas of 0.01-0.02 deg and 0.05-0.08 mm,
  // docs/stereo-planes.md). 0 for synthetic disparities without that bias.
  double systematic_angle_sigma_rad = 0.25 * M_PI / 180.0;
  double systematic_offset_sigma_m = 0.0005;
  // MeasurePlanes: a point closer (in metres) to another plane's first-pass
  // fit than to this one's is not a candidate of this one (the corner).
  bool exclusive_assignment = true;
  double disc_margin_px = 3.0;  // added to every excluded disc's radius
  uint64_t seed = 1;
  bool Check(std::string* why) const;
};

constexpr int kMaxSupportPixels = 2000;

enum class PlaneMethod {
  kStereoPoints,  // weighted TLS on SGBM points (MeasurePlane)
  kPhotometric,   // plane-induced warp of the images (RefinePlanePhotometric)
};

// One plane measured by the stereo camera, left frame.
struct PlaneMeasurement {
  std::string name;
  bool ok = false;      // false: see message, other fields unset
  std::string message;  // "ok" or why not
  PlaneMethod method = PlaneMethod::kStereoPoints;
  // Unit normal, oriented like the prior's; the plane is
  // normal . p + offset_m = 0 and passes through the centroid.
  Eigen::Vector3d normal_in_left = Eigen::Vector3d::UnitZ();
  double offset_m = 0.0;
  // The inliers' weighted centroid (weights 1 / sigma_across^2), where the
  // offset is uncorrelated with the normal.
  Eigen::Vector3d centroid_in_left = Eigen::Vector3d::Zero();
  // Covariance of (a1, a2, s): the normal's angles about
  // PlaneTangentBasis(normal_in_left) (rad) and the plane's offset along
  // the normal at the centroid (m), final (correlation, inflation and, for
  // kStereoPoints, the systematic floors included). It does not include
  // the stereo calibration's uncertainty (PlaneSensitivityToStereo-
  // Calibration, JointPlaneCovariance).
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Identity();
  Eigen::Vector3d tangent_1 = Eigen::Vector3d::UnitX();  // the basis used
  Eigen::Vector3d tangent_2 = Eigen::Vector3d::UnitY();
  int num_candidates = 0;  // points in the band, box, mask, outside discs
  int num_inliers = 0;
  double rms_m = 0.0;  // RMS distance of the inliers to the plane
  // sum (r / sigma)^2 / (N - 3) over the inliers with the stated sigmas.
  double variance_factor = 0.0;
  double correlation_factor = 1.0;    // (patch / stride)^2, at least 1
  double covariance_inflation = 1.0;  // total factor applied
  double angle_sigma_rad = 0.0;  // sqrt of the larger eigenvalue of the 2x2
  double offset_sigma_m = 0.0;   // sqrt(covariance(2, 2))
  // MeasurePlane: the inliers' region in the left (unrectified) image,
  // CV_8UC1: the inliers' pixels, closed over the gaps of the cloud's
  // point stride (a square of half-width point_stride_px).
  cv::Mat inlier_mask_left;
  // Up to kMaxSupportPixels left pixels of the inliers, spread over the
  // plane (a regular subsample), for PlaneSensitivityToStereoCalibration.
  std::vector<Eigen::Vector2d> support_left_px;
  // kPhotometric: RMS of the inlier intensity residuals (grey levels, in
  // 0..255 units, of the presmoothed images), the brightness model I_left =
  // G I_right + bias (PhotometricPlaneOptions: gain_field_degree,
  // vignetting_ratio), and the Gauss-Newton iterations run.
  double photometric_rms = 0.0;
  double gain = 1.0, bias = 0.0;  // gain g0, at the left image's centre
  // The gain field's other coefficients g_k (PhotometricPlaneOptions::
  // gain_field_degree; empty at degree 0).
  std::vector<double> gain_field;
  // The fitted vignetting ratio's (b1, b2) (zero when not fitted).
  Eigen::Vector2d vignetting_ratio = Eigen::Vector2d::Zero();
  int iterations = 0;
};

// Measures one plane from the cloud's points. Discs exclude image regions
// (left, unrectified pixels). Expected failures (too few candidates or
// inliers, a degenerate spread) come back as ok = false with the reason.
PlaneMeasurement MeasurePlane(const StereoPointCloud& cloud,
                              const PlanePrior& prior,
                              const std::vector<ImageDisc>& excluded = {},
                              const PlaneFitOptions& options = {});

// Several planes at once, one measurement per prior in order; with
// exclusive_assignment each point goes to at most the nearest plane of a
// first pass before the second.
std::vector<PlaneMeasurement> MeasurePlanes(
    const StereoPointCloud& cloud, const std::vector<PlanePrior>& priors,
    const std::vector<ImageDisc>& excluded = {},
    const PlaneFitOptions& options = {});

// The weighted total-least-squares fit and its covariance, on given points
// with given sigmas across the plane (the core of MeasurePlane, exposed for
// tests and other callers). `orientation` orients the normal. Returns ok =
// false for fewer than 3 points or a degenerate (collinear) spread.
// `correlation_factor` multiplies the covariance; the variance factor
// inflates it when options say so.
PlaneMeasurement FitPlaneWeighted(const std::vector<Eigen::Vector3d>& points,
                                  const std::vector<double>& sigmas_m,
                                  const Eigen::Vector3d& orientation,
                                  double correlation_factor,
                                  bool inflate_by_variance_factor);

// Photometric refinement of a plane. SGBM's smoothness terms favour
// fronto-parallel disparities, so a strongly slanted wall's SGBM points are
// tilted towards the camera (0.1-0.2 deg on the lab's walls, measured:
// docs/stereo-planes.md). This stage fits the plane to the images
// themselves: each left pixel x of the wall is cast along its ray (the
// calibrated lens, distortion included) to the plane, projected into the
// right image through the calibrated lens, and compared,
//   e(x) = I_left(x) - (G(x, y) I_right(y) + bias),  y = pi_right(X(x; plane)),
// a Lambertian wall looking the same to both cameras up to the brightness
// model G (a gain, the cameras' vignetting ratio and an affine gain field:
// gain_field_degree, vignetting_ratio below). Gauss-Newton over the
// plane's (a1, a2, s) (as in PlaneMeasurement::covariance) and, optionally,
// the brightness model and bias, with Huber weights scaled by the residuals'
// MAD and the residuals beyond inlier_sigmas dropped (occlusions, balls,
// shadows edges); the plane's covariance is the estimating equation's
// sandwich A^-1 B A^-T, B over the inlier residuals and their
// autocovariance (correlation_radius_px), times the correlation factor.
struct PhotometricPlaneOptions {
  int max_iterations = 30;
  double huber_k = 1.345;      // Huber threshold, robust sigmas
  double inlier_sigmas = 3.0;  // |e| beyond this many robust sigmas: dropped
  bool estimate_gain_bias = true;  // else gain 1, bias 0
  // The gain as a polynomial of this degree (0, 1 or 2) over the left
  // image, g(x) = g0 + sum_k g_k phi_k(x) with phi = (u', v', u'^2, u'v',
  // v'^2), u' = (u - w/2) / (w/2), v' = (v - h/2) / (w/2) (w, h the left
  // image's size): what the vignetting ratio below does not take, the
  // brightness ratio of the pair varying over the wall because the two
  // cameras differ (an exposure gradient, one lens darker). A constant
  // gain leaves such a variation to the plane, which turns it
  // (docs/stereo-planes.md, "The brightness model"). Degree 2 together with
  // the vignetting ratio is nearly collinear with it on a small wall (the
  // fit wanders); degree 2 alone takes most of a common vignetting too.
  // Used only with estimate_gain_bias.
  int gain_field_degree = 1;
  // The two cameras' vignetting as one radial falloff W(r) = 1 + b1 r^2 +
  // b2 r^4 about each camera's principal point (r over the image's half
  // diagonal), in the images' encoding (a tone curve maps a polynomial
  // falloff to another, to 0.2 % for the lab's 0.7 at gamma 2.2): the gain
  // above is multiplied by W(x) / W(y), x the left pixel and y its right
  // pixel. The ratio is what a stereo module's identical lenses give; the
  // field takes what differs. Used only with estimate_gain_bias.
  bool vignetting_ratio = true;
  // Gauss-Newton's image gradient: from the left image mapped through the
  // warp (true), or the exact gradient of the interpolated right image
  // (false). The right image's noise enters its interpolated gradient and
  // value together, which biases the estimating equation (0.02 deg on the
  // unit test's plane); the left gradient is independent of the residual's
  // noise, so the fixed point is unbiased.
  bool jacobian_from_left = true;
  // Gaussian sigma (px) of the left image whose gradient forms the
  // estimating equation (noise in it costs precision, not accuracy; the
  // lab's ambient-lit wall has gradients near the noise level). 0: none.
  double jacobian_smoothing_px = 1.0;
  // The brightness terms' (gain, bias, vignetting, gain field) instrument
  // in the estimating equation: an estimate of the pixel's intensity whose
  // noise is uncorrelated with the pixel's presmoothed noise, which the
  // residual carries. A mean of the presmoothed image's neighbours shares
  // most of it (0.6-0.8 at 1 px for presmooth_sigma_px 1), which biases
  // the gain, most on a dark, low-contrast wall, and the gain's error
  // turns the plane wherever the wall's brightness has a trend. So the
  // estimate is taken on the raw left image: c I(x) + (1 - c) (the mean of
  // the ring at this Chebyshev distance, px), c chosen so that the kernel
  // is orthogonal to the presmoothing kernel (c = -0.95 at 1 px for
  // presmooth_sigma_px 1): uncorrelated for white sensor noise. Noise
  // correlated between neighbouring raw pixels (a demosaiced colour
  // sensor) needs a ring beyond that correlation. 0: the 8 neighbours of
  // the presmoothed image (before 2026-12-25; docs/stereo-planes.md, "The
  // brightness instrument").
  int brightness_instrument_ring_px = 1;
  int pixel_stride = 1;  // use every k-th left pixel in u and v
  // Gaussian low-pass of both images before matching (px, 0: none).
  double presmooth_sigma_px = 1.0;
  // The same patch of wall in both images: a left pixel's footprint (its
  // native blur and the presmoothing, sigma^2 = native^2 + presmooth^2, in
  // left px) covers A sigma^2 A^T in right px, A the warp's Jacobian (right
  // px per left px) at the initial plane's centroid; the two views'
  // foreshortening differs, so A is not a rotation on a slanted wall. With
  // match_footprints the right image is low-passed by the anisotropic
  // Gaussian A sigma^2 A^T - native^2 I instead of the isotropic
  // presmoothing (when that is positive definite; else isotropic). The
  // native blur: a pixel's box (1 / sqrt(12) px) unless the lens's blur is
  // known.
  bool match_footprints = true;
  double native_blur_sigma_px = 0.28867513459481287;
  // A changes across a wall (the incidence and the distance do), so it is
  // taken per square tile of the left image this many px wide, at the
  // tile's centre, and each tile's pixels are matched against the right
  // image blurred with that tile's kernel. 0: one A, at the initial
  // plane's centroid, for the whole wall.
  int footprint_tile_px = 64;
  // Fill the pixel mask's holes (the regions it encloses that do not reach
  // the image's border) before the erosion. The SGBM points that the
  // matcher invalidates or the plane fit rejects for their noise leave
  // such holes, and pixels chosen by the noise of the very images the fit
  // compares bias it (measured: docs/stereo-planes.md, "The pixels'
  // selection"). A foreign object the fill takes in has residuals the
  // robust weights drop; the balls' discs stay excluded.
  bool fill_holes = true;
  // The pixel mask is eroded by this much (px) so that pixels near the
  // wall's outline (SGBM fattening, other surfaces) are not used.
  int erode_px = 3;
  // The covariance is the sandwich H^-1 B H^-1 over the residuals'
  // autocovariance up to this many grid steps (bicubic sampling of the
  // right image correlates neighbours up to ~3 px); 0: independent pixels.
  int correlation_radius_px = 4;
  // An extra factor on top: residuals of left pixels closer than this are
  // treated as one (covariance times patch^2 / stride^2 when above 1).
  double correlation_patch_px = 1.0;
  // Converged when the step moves no pixel by more than this.
  double convergence_px = 1e-4;
  double disc_margin_px = 3.0;  // added to every excluded disc's radius
  int min_pixels = 1000;        // fewer inlier pixels: not ok
  bool Check(std::string* why) const;
};

// Refines `initial` (a MeasurePlane result, ok) on the left pixels where
// pixel_mask (CV_8UC1, the left image's size) is non-zero and outside the
// discs. Images as for ComputeStereoPoints (InputError likewise). The result
// keeps the initial centroid's role: centroid_in_left is the mean of the
// inlier pixels' points on the refined plane. ok = false with the reason
// when too few pixels remain or the normal equations are singular.
PlaneMeasurement RefinePlanePhotometric(
    const StereoRig& rig, const cv::Mat& left_image, const cv::Mat& right_image,
    const PlaneMeasurement& initial, const cv::Mat& pixel_mask,
    const std::vector<ImageDisc>& excluded = {},
    const PhotometricPlaneOptions& options = {});

// How a plane measurement moves with the stereo calibration. The images fix
// which right pixel each left pixel of the wall matches; were the stereo
// calibration off by delta, the plane reproducing those matches best (least
// squares in the right image over the measurement's support pixels, the
// left rays recast with the perturbed left lens) would differ by G delta in
// (a1, a2, s). The 24 calibration coordinates, in this order:
//   0-8   left  [fx fy cx cy k1 k2 p1 p2 k3] (px, dimensionless)
//   9-17  right [fx fy cx cy k1 k2 p1 p2 k3]
//   18-23 right_from_left (rx ry rz tx ty tz): R_true = Exp(r) R,
//         t_true = t + (tx ty tz), rad and m, the tangent of
//         solvers/covariance.h.
// G is 3x24, by central differences. The calibration's covariance Sigma
// (24x24, zero rows for fixed coordinates) then adds G Sigma G^T to the
// measurement's covariance, and G_i Sigma G_j^T correlates two planes of one
// pair (JointPlaneCovariance). This is no small term: the wall normals'
// sensitivity to the stereo rotation is amplified by distance / baseline
// (~10 in the lab), see docs/stereo-planes.md.
constexpr int kStereoCalibrationSize = 24;
struct PlaneRigSensitivity {
  bool ok = false;
  std::string message;
  Eigen::Matrix<double, 3, kStereoCalibrationSize> jacobian =
      Eigen::Matrix<double, 3, kStereoCalibrationSize>::Zero();
  // "left_fx" ... "right_k3", "right_from_left_rx" ... "_tz", as in the
  // stereo calibration's covariance report.
  static std::vector<std::string> Names();
};
PlaneRigSensitivity PlaneSensitivityToStereoCalibration(
    const StereoRig& rig, const PlaneMeasurement& measured);

// `rig` moved by the 24 calibration coordinates q above (intrinsics added,
// right_from_left's rotation Exp(q.segment<3>(18)) R, translation t +
// q.tail<3>()).
StereoRig PerturbedStereoRig(
    const StereoRig& rig,
    const Eigen::Matrix<double, kStereoCalibrationSize, 1>& q);

// The 3N x 3N covariance of N plane measurements of one pair, blocks in
// the order given: C_i on the diagonal plus G_i Sigma G_j^T for every
// (i, j). `calibration_covariance` is 24x24 in the order above. CHECKs the
// sizes.
Eigen::MatrixXd JointPlaneCovariance(
    const std::vector<PlaneMeasurement>& measured,
    const std::vector<PlaneRigSensitivity>& sensitivities,
    const Eigen::MatrixXd& calibration_covariance);

// The whole measurement: ComputeStereoPoints, MeasurePlanes, then (when
// refine is set) RefinePlanePhotometric of every ok plane on its SGBM
// inlier mask. `planes` holds the final measurements, one per prior;
// `stereo_planes` the SGBM-point fits they started from.
struct StereoPlanesOptions {
  StereoDenseOptions dense;
  PlaneFitOptions fit;
  bool refine = true;
  // The photometric fit of a plane leaves out the pixels of its SGBM region
  // whose ray meets another measured plane on the other side: at a room's
  // corner the visible wall is the one a ray meets first (at an outside
  // edge, last; which of the two is read from the region's own pixels).
  // SGBM's smoothing carries a wall's region a few pixels across the
  // crease, where the other wall's residuals are small enough to pass.
  bool split_at_creases = true;
  PhotometricPlaneOptions photometric;
  bool Check(std::string* why) const;
};

struct StereoPlanesResult {
  StereoPointCloud cloud;
  std::vector<PlaneMeasurement> stereo_planes;  // SGBM points
  std::vector<PlaneMeasurement> planes;         // final
};

// `mask` (CV_8UC1) with its holes set to 255: the 4-connected zero regions
// that do not reach the image's border (PhotometricPlaneOptions::fill_holes).
cv::Mat FillMaskHoles(const cv::Mat& mask);

// planes[k].inlier_mask_left less the pixels on the other side of its
// crease with each other ok plane (StereoPlanesOptions::split_at_creases):
// along a left pixel's ray a plane n . p + d = 0 lies at depth
// -d / (n . ray); plane k's pixels mostly meet k before j (a room's corner)
// or mostly after (an outside edge), and the minority is dropped. Pixels
// whose ray meets j behind the camera, or not at all, stay.
cv::Mat SplitAtCreases(const StereoRig& rig,
                       const std::vector<PlaneMeasurement>& planes, int k);

StereoPlanesResult MeasureStereoPlanes(
    const StereoRig& rig, const cv::Mat& left_image, const cv::Mat& right_image,
    const std::vector<PlanePrior>& priors,
    const std::vector<ImageDisc>& excluded = {},
    const StereoPlanesOptions& options = {});

}  // namespace mmcal
