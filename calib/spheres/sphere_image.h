// Spheres in camera images: the image of a ball's centre, exactly, and with
// a known radius its 3D position in the camera frame; stereo matching and
// triangulation of the centres (docs/sphere-detection-image.md).
//
// A sphere of radius r centred at C (camera frame, metres) is seen along the
// cone of rays tangent to it: unit rays x at the half-angle theta from the
// axis a = C / |C|, sin(theta) = r / |C|. In normalised undistorted
// coordinates x~ = (x, y, 1) that cone is the conic
//     x~^T (w w^T - I) x~ = 0,   w = a / cos(theta),  |w| > 1,
// so three numbers w describe a sphere's image: its direction w / |w|, its
// half-angle acos(1 / |w|), and with a known radius its centre
//     C = r w / sqrt(w.w - 1).
// The centre of the image ellipse is NOT the image of C (they differ for an
// off-axis sphere, by ~f tan(alpha) theta^2 for a small one), and a
// distorted outline is not a conic at all: the detector undistorts the edge
// points first (CameraIntrinsics::Unproject), fits the conic in
// undistorted pixels (K x~), recovers w from it and refines w on the edge
// points. The image point of the centre is Project(w) with the lens.
//
// Pipeline (DetectSpheres): cue mask (colour box in HSV and/or contrast
// against the local background) -> connected regions -> circle RANSAC on
// each region's outer contour (size and roundness filters) -> sub-pixel edge
// points (maximum of the colour gradient along rays from the candidate
// centre) -> RANSAC over 5-point conic fits -> least-squares ellipse
// (algebraic with Hartley normalisation, then Sampson distance in image
// pixels) -> sphere cone w (eigen-decomposition, then Sampson refinement of
// the 3 parameters) -> a second pass of edge points along the normals of the
// fitted outline -> refit. Residuals are Sampson distances measured in the
// DISTORTED image (the chain rule through the lens's Jacobian), so the RMS
// and the sigmas are in the pixels of the image.
//
// Pixels: centres at integer coordinates, (0, 0) the centre of the top-left
// pixel (docs/conventions.md). Frames: the camera frame of the intrinsics
// given (x right, y down, z forward); for stereo, `left` and `right` with
// right_from_left. Units: pixels, metres, radians.
#pragma once

#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/StdVector>
#include <opencv2/core.hpp>

#include "calib/camera/camera_model.h"
#include "calib/camera/stereo_rig.h"

namespace mmcal {

// --- Cue ---------------------------------------------------------------------

// What a sphere looks like: a box in HSV and/or a contrast against its
// surroundings; a pixel is in the cue's mask when it passes every enabled
// test. Hue in degrees [0, 360] (a box with hue_min_deg > hue_max_deg wraps
// through 0, e.g. 340..20 for red); saturation and value in [0, 1] as
// OpenCV's HSV conversion defines them (V = max(R, G, B), S = (V - min) / V),
// computed from the 8-bit image in steps of 360/256 deg and 1/255.
struct SphereCue {
  std::string name = "sphere";  // reported with each detection
  double hue_min_deg = 0.0;     // lower hue bound, degrees
  double hue_max_deg = 360.0;   // upper hue bound, degrees
  double saturation_min = 0.0;  // [0, 1]
  double saturation_max = 1.0;  // [0, 1]
  double value_min = 0.0;       // [0, 1]
  double value_max = 1.0;       // [0, 1]
  // Contrast: +1 the sphere is brighter than its surroundings, -1 darker, 0
  // no contrast test. The surroundings' value is the mean V over a square
  // window of contrast_window_px (0: 4 * max_radius_px, at most the image).
  int contrast_polarity = 0;
  double min_contrast = 0.1;  // |V - V_surroundings| at least this, [0, 1]
  int contrast_window_px = 0;
  // Gaussian blur of the image before the HSV conversion, px (0: none). The
  // saturation of a dark surface is noisy (sigma_S ~ sqrt(2) noise / V): a
  // blur of 1.5 px cuts that noise ~5 times, so a white ball's S stays
  // apart from a grey-beige wall's.
  double blur_sigma_px = 0.0;
  bool Check(std::string* why) const;
};

// The cues of ping-pong balls in indoor light: "orange" (hue 10-45 deg,
// S >= 0.75: more saturated than wood or cardboard, whose S stays below
// ~0.7) and "white" (S <= 0.07, V >= 0.2: the ball's albedo is grey to 2 %,
// plaster, beige paint and wood have S >= 0.09), each on the image blurred
// by 1.5 px. Documented with the lab's figures in
// docs/sphere-detection-image.md.
std::vector<SphereCue> PingPongBallCues();

// --- Options -----------------------------------------------------------------

struct SphereImageOptions {
  // Cues tried one after the other (each detection names its cue); a sphere
  // found by two cues is reported once, by the better fit.
  std::vector<SphereCue> cues = {SphereCue{}};
  // The tone curves the image may carry: a gamma g says the file holds
  // 255 (x / 255)^(1 / g) of the linear level x (1: linear light, the lab's
  // renderer without camera realism; 2.2: the sRGB-like encoding of a
  // camera's output, datasets/camera_realism.h). The cues' boxes (surface
  // chromaticities), the edge models (a blurred edge mixes linear light) and
  // min_edge_strength are in linear levels, so the image is linearised
  // first (an 8-bit look-up table, 255 (v / 255)^g). With several, the image
  // is detected under each and the encoding giving the most detections is
  // kept (ties: the earlier), SphereDetectionResult::image_gamma.
  std::vector<double> image_gammas = {1.0};
  double min_radius_px = 4.0;    // apparent radius bounds of a sphere, px
  double max_radius_px = 400.0;  // (the ellipse's semi-axes)
  // Known sphere radius, metres (0: unknown; then only the direction and the
  // half-angle are returned).
  double radius_m = 0.0;

  // Mask clean-up: opening then closing with discs of these radii, px (0:
  // none).
  int mask_open_px = 1;
  int mask_close_px = 2;
  // Candidates: circles fitted by RANSAC to the outer contour of each mask
  // region. The contour must follow the circle over min_arc_fraction of its
  // circumference (within contour_tolerance_px) and the mask must fill
  // min_fill of its disc. Up to max_circles_per_region circles a region.
  double contour_tolerance_px = 1.5;
  double min_arc_fraction = 0.4;
  double min_fill = 0.5;
  int max_circles_per_region = 2;
  int max_candidates = 64;  // strongest candidates kept, all cues together

  // Edge points: maximum along a ray of the gradient magnitude over the
  // colour channels (Di Zenzo) of the image blurred by a Gaussian of
  // edge_smoothing_sigma_px, sampled every edge_sample_step_px and refined
  // by a parabola through the peak. Pass 1 casts rays from the candidate's
  // centre over [1 - f, 1 + f] times its radius (f = edge_search_fraction);
  // later passes search +-edge_refine_band_px along the normals of the
  // fitted outline.
  double edge_smoothing_sigma_px = 1.0;
  double edge_sample_step_px = 0.25;
  double edge_search_fraction = 0.35;
  double edge_refine_band_px = 3.0;
  int refine_passes = 2;           // passes after the first
  double ray_spacing_px = 1.0;     // arc length between neighbouring rays
  int min_rays = 48;               // rays a sphere at least ...
  int max_rays = 2048;             // ... and at most
  double min_edge_strength = 4.0;  // grey levels / px; weaker peaks dropped
  bool colour_edges = true;        // false: the gradient of the grey image only
  // A colour image whose chroma is coarser than its luma (ChromaDetailRatio
  // below coarse_chroma_ratio: a JPEG's 4:2:0 chroma) has its edges
  // located on the gradient of the grey image, the colour test kept and no
  // unmixing (both would place the edge by the chroma's coarse, block-
  // phased profile: 0.66 px centre errors at JPEG 90 on the lab, docs/
  // sphere-detection-image.md, "Camera realism"). 1/3: a third of what
  // independent noise per channel gives (0.93), 2.6 times what 4:2:0 keeps
  // (~0.12); 0: never.
  double coarse_chroma_ratio = 1.0 / 3.0;
  // Colour test of each edge point: the mean colour over
  // [gap, gap + span] px inside the point along the ray must have the
  // cue's chromaticity (its hue and saturation boxes, any value) and the
  // mean over the same span outside must not; on a ray whose strongest peak
  // fails, the next strongest of at least min_edge_strength is tried. A
  // shaded limb against a shadow has little intensity contrast, and there
  // the strongest gradient is the shading's edge inside the ball or the
  // shadow's edge beside it, both one-sided: on the 40 mm balls of
  // configs/scenes/lab_wide.yaml, 1.0-1.6 px centre errors without the test
  // (docs/sphere-detection-image.md). The gap clears the edge's blur (the
  // lens's and the pixel's, ~0.3 px on the lab, up to ~1 px on a real
  // camera: optics_blur_sigma_px, if larger, is used instead, doubled);
  // the span averages the sensor noise. Used only on a colour image with a
  // cue that constrains hue or saturation; a candidate whose fit fails with
  // the test (a ball against surroundings of its own colour) is fitted
  // again without it (SphereImageFit::edge_model).
  bool edge_colour_check = true;
  double edge_colour_gap_px = 1.0;
  double edge_colour_span_px = 2.0;
  // Unmixing (with the colour test on): each colour-checked point is then
  // placed where the background's share of the smoothed colour crosses a
  // half: c(s) = alpha a + beta b along the ray, a the mean colour over
  // 2-4 px inside (beyond 2 blur sigmas + 0.5 px), b over as much outside,
  // solved per sample by least squares; beta is the blurred indicator of
  // the background whatever the ball's shading (shading only scales a).
  // A Lambertian limb lit from the camera's side darkens as sqrt(2 d / R)
  // over its last pixels and moves the gradient's peak inside by up to a
  // pixel; on drawn balls lit from near the camera (DetectSpheres.
  // UnmixingRemovesTheLimbDarkeningBias) centre errors of up to 0.87 px
  // and depth errors of up to 0.75 m fall to 0.09 px and 0.05 m.
  // A ray whose two colours are too alike (the sine of their angle in RGB
  // below edge_unmixing_min_sin: the unmixing would amplify the noise
  // 1 / sine times) gives no point; a ball whose unmixed fit is not usable
  // (a white ball on a light wall) is fitted on the colour-checked peaks.
  bool edge_unmixing = true;
  double edge_unmixing_min_sin = 0.05;
  // Move each edge point outward by sigma^2 / (2 R), the inward shift of the
  // gradient maximum of a blurred disc of radius R (sigma^2 =
  // edge_smoothing_sigma_px^2 + optics_blur_sigma_px^2 + 1/12 for the pixel
  // footprint). Matters for small spheres: 0.06 px on a 10 px ball.
  bool curvature_correction = true;
  double optics_blur_sigma_px = 0.0;  // lens/sensor blur, if known
  // Shading correction: a shaded ball is no step edge. With slopes s_in and
  // s_out of the intensity on either side of a jump J (per channel, along
  // the ray), the maximum of the blurred gradient sits at
  //     x* = sigma^2 sum_c J_c (s_out,c - s_in,c) / sum_c J_c^2
  // from the true edge (a lit limb whose brightness rises towards the edge
  // pushes it outward: ~0.1 px on the lab's 9 px balls, and the centre
  // ~0.05 px towards the light). s_in, s_out and J are solved per ray from
  // the smoothed derivative at +-3 sigma and its integral between, and the
  // point moved back by x* (clamped to +-max_shading_shift_px).
  bool shading_correction = true;
  double max_shading_shift_px = 0.5;
  // Model error added in quadrature to the centre's image point, px (one
  // sigma per axis, isotropic): what the edge model leaves (texture behind
  // the ball, the renderer's or lens's sampling), measured on the lab
  // (docs/sphere-detection-image.md). Enters w_covariance as an angular
  // floor about the cone's axis, so every derived covariance carries it.
  double centre_floor_sigma_px = 0.0;

  // Ellipse RANSAC over 5-point conic fits, then refinement.
  double inlier_threshold_px = 1.0;      // RANSAC and first refinement
  double min_inlier_threshold_px = 0.3;  // the final k-sigma gate is clamped
  double inlier_k_sigma = 3.0;  // final gate: k * robust sigma of residuals
  int ransac_iterations = 500;  // at most (adaptive, 99.9 % confidence)
  uint64_t seed = 1;            // RANSAC's generator
  // A fit is accepted when its inliers are at least min_inliers, at least
  // min_inlier_fraction of the edge points, cover min_arc_coverage of the
  // outline's angle (36 sectors) and have an RMS of at most max_rms_px.
  int min_inliers = 16;
  double min_inlier_fraction = 0.4;
  double min_arc_coverage = 0.5;
  double max_rms_px = 1.0;
  bool Check(std::string* why) const;
};

// Options for ping-pong balls of `radius_m` 0.25 to 4 m from a ~750 px
// camera: PingPongBallCues(), the image linear or encoded with gamma 2.2
// (image_gammas {1, 2.2}), apparent radii 4-60 px, and a centre floor of
// 0.03 px (the model error left on the synthetic lab's 9 px balls after the
// shading correction, docs/sphere-detection-image.md).
SphereImageOptions PingPongBallOptions(double radius_m = 0.02);

// --- Results -----------------------------------------------------------------

// An ellipse: centre, semi-axes (major >= minor) and the major axis's angle
// from +u towards +v, radians in (-pi/2, pi/2].
struct Ellipse2d {
  Eigen::Vector2d centre_px = Eigen::Vector2d::Zero();
  double semi_major_px = 0.0;
  double semi_minor_px = 0.0;
  double angle_rad = 0.0;
  // The conic matrix C (x^T C x = 0 for x = (u, v, 1)), scaled so that
  // x^T C x = -1 at the centre.
  Eigen::Matrix3d Conic() const;
};

// How a fit's edge points were placed (SphereImageFit::edge_model):
// kGreyColourChecked, the colour-checked peaks of the grey image's gradient
// (an image of coarse chroma, SphereImageOptions::coarse_chroma_ratio).
enum class SphereEdgeModel {
  kIntensity,
  kColourChecked,
  kUnmixed,
  kGreyColourChecked
};
const char* SphereEdgeModelName(SphereEdgeModel model);

// The fit of one sphere's outline (FitSphereImage).
struct SphereImageFit {
  bool usable = false;
  std::string message;  // why not usable, or a note
  // The 5-dof ellipse in UNDISTORTED pixels (K times the normalised
  // coordinates; equal to image pixels for a camera without distortion),
  // fitted to the inliers, and its RMS Sampson distance in image pixels.
  Ellipse2d ellipse_undistorted;
  double ellipse_rms_px = 0.0;
  // The ellipse's centre taken into the image through the lens: what a
  // naive detector would report as the sphere's centre.
  Eigen::Vector2d ellipse_centre_px = Eigen::Vector2d::Zero();
  // The sphere cone: w = direction / cos(half_angle), and its covariance
  // from the residuals (sigma0^2 (J^T J)^-1, sigma0 from the residuals).
  Eigen::Vector3d w = Eigen::Vector3d::UnitZ();
  Eigen::Matrix3d w_covariance = Eigen::Matrix3d::Zero();
  Eigen::Vector3d direction_in_cam = Eigen::Vector3d::UnitZ();  // unit
  double half_angle_rad = 0.0;
  double half_angle_sigma_rad = 0.0;
  double cone_rms_px = 0.0;  // RMS Sampson distance of the cone fit, px
  // Eigenvalue spread of the fitted conic's 2 equal eigenvalues in
  // normalised coordinates (0 for a perfect sphere image): how far the
  // 5-dof ellipse is from the image of any sphere.
  double cone_asymmetry = 0.0;
  // The image of the sphere's centre (distorted image, px) and its
  // covariance (px^2), first order from w_covariance.
  Eigen::Vector2d centre_px = Eigen::Vector2d::Zero();
  Eigen::Matrix2d centre_covariance_px2 = Eigen::Matrix2d::Zero();
  // With a known radius: the centre in the camera frame (m) and its
  // covariance (m^2).
  std::optional<Eigen::Vector3d> centre_in_cam;
  Eigen::Matrix3d centre_covariance_m2 = Eigen::Matrix3d::Zero();
  // The edge points (image px), whether each is an inlier of the final fit,
  // and its signed residual (px, outside positive).
  std::vector<Eigen::Vector2d> edge_points_px;
  std::vector<bool> inlier;
  std::vector<double> residual_px;
  int num_inliers = 0;
  double arc_coverage = 0.0;  // share of 36 sectors around the centre
  // Which edge points the fit used (SphereImageOptions::edge_unmixing,
  // edge_colour_check): unmixed, colour-checked peaks, or intensity peaks
  // alone (the colour test off, or the fit fell back to them).
  SphereEdgeModel edge_model = SphereEdgeModel::kIntensity;

  Eigen::Vector2d CentreSigmaPx() const;  // sqrt of the diagonal
  Eigen::Vector3d CentreSigmaM() const;   // sqrt of the diagonal
  // Centre for a given radius (m): r w / sqrt(w.w - 1).
  Eigen::Vector3d CentreForRadius(double radius_m) const;
};

// One detected sphere in an image.
struct SphereDetection {
  int cue = 0;  // index into SphereImageOptions::cues
  std::string cue_name;
  // The candidate the fit started from (centre and radius of the mask's
  // contour circle, px).
  Eigen::Vector2d candidate_centre_px = Eigen::Vector2d::Zero();
  double candidate_radius_px = 0.0;
  SphereImageFit fit;
};

struct SphereDetectionResult {
  std::vector<SphereDetection> detections;
  // One line per candidate that did not become a detection, with the reason.
  std::vector<std::string> rejected;
  int num_candidates = 0;
  // The entry of SphereImageOptions::image_gammas the image was linearised
  // with.
  double image_gamma = 1.0;
  // The image's ChromaDetailRatio, and whether its edges were located on
  // the grey image for it (SphereImageOptions::coarse_chroma_ratio).
  double chroma_detail_ratio = 1.0;
  bool coarse_chroma = false;
};

// --- Functions ---------------------------------------------------------------

// The binary mask (CV_8U, 0 / 255) of one cue on a BGR (CV_8UC3) or grey
// (CV_8U) image, before the clean-up. CHECK-fails on another image type or
// a cue failing Check(). max_radius_px sets the default contrast window.
cv::Mat SphereCueMask(const cv::Mat& image, const SphereCue& cue,
                      double max_radius_px);

// How much pixel-scale detail the chroma of a BGR (CV_8UC3) image carries
// against its luma: the mean |X(u) - (X(u - 1) + X(u + 1)) / 2| over rows
// and columns of Cb and Cr (averaged) over that of Y (ITU-R BT.601 YCbCr).
// Sensor noise independent per channel gives sqrt(0.388 / 0.447) = 0.93;
// chroma subsampled 2x2 and upsampled (a JPEG's 4:2:0, as libjpeg decodes
// it) keeps ~1/8 of it (docs/sphere-detection-image.md, "Camera
// realism"). 1 for a grey image or a colour image without chroma.
double ChromaDetailRatio(const cv::Mat& image);

// Fits a sphere's image to edge points (image px, with outliers): RANSAC
// over 5-point conic fits in undistorted pixels, least-squares ellipse,
// sphere cone, inlier re-selection (inlier_threshold_px, then the k-sigma
// gate), covariance. Uses the fit fields of `options` (thresholds, RANSAC,
// acceptance, radius_m); `usable` false with a message when the points do
// not make a sphere (too few, an ellipse of the wrong size, too few inliers,
// too short an arc, RMS too large). Points the lens cannot unproject are
// dropped (and counted as outliers).
SphereImageFit FitSphereImage(
    const std::vector<Eigen::Vector2d>& edge_points_px,
    const CameraIntrinsics& camera, const SphereImageOptions& options);

// The same with a starting cone w (a previous fit): no RANSAC, the inliers
// are chosen against that cone.
SphereImageFit RefineSphereImage(
    const std::vector<Eigen::Vector2d>& edge_points_px,
    const CameraIntrinsics& camera, const Eigen::Vector3d& w_start,
    const SphereImageOptions& options);

// Finds the spheres of every cue in a BGR (CV_8UC3) or grey (CV_8U) image
// of `camera`. CHECK-fails on options failing Check() or an image whose size
// is not the camera's (callers check user input first).
SphereDetectionResult DetectSpheres(const cv::Mat& image,
                                    const CameraIntrinsics& camera,
                                    const SphereImageOptions& options);

// The sphere cone of a sphere (centre in the camera frame, radius, m):
// w = C / sqrt(|C|^2 - r^2). CHECK-fails when the camera is inside it.
Eigen::Vector3d SphereConeW(const Eigen::Vector3d& centre_in_cam,
                            double radius_m);

// num_points points of the sphere's outline in the image (px, through the
// lens), evenly spaced in angle about the cone's axis; the points behind
// the camera or beyond the lens's fold are left out.
std::vector<Eigen::Vector2d> SphereOutlinePx(const CameraIntrinsics& camera,
                                             const Eigen::Vector3d& w,
                                             int num_points);

// --- Stereo ------------------------------------------------------------------

struct StereoSphereOptions {
  // Largest epipolar distance of a match: the right centre's distance to
  // the left centre's epipolar line and vice versa, averaged, px.
  double max_epipolar_px = 2.0;
  // Only detections of the same cue are matched.
  bool same_cue = true;
  // With a known radius (both fits have centre_in_cam): largest relative
  // difference between the triangulated distance and each camera's
  // single-view distance (it tells apart balls on one epipolar line).
  double max_distance_ratio_error = 0.3;
  double min_depth_m = 0.05;  // triangulated depth in both cameras at least
  bool Check(std::string* why) const;
};

struct StereoSphereMatch {
  int left = -1;             // index into the left detections
  int right = -1;            // index into the right detections
  double epipolar_px = 0.0;  // symmetric epipolar distance of the centres
  // Triangulated centre (midpoint, then Gauss-Newton on the reprojection
  // error in both images), its covariance from both centres' covariances
  // (m^2), and the RMS reprojection error of the two centres (px).
  Eigen::Vector3d centre_in_left = Eigen::Vector3d::Zero();
  Eigen::Matrix3d centre_covariance_m2 = Eigen::Matrix3d::Zero();
  double reprojection_rms_px = 0.0;
};

struct StereoSphereResult {
  std::vector<StereoSphereMatch> matches;
  std::vector<int> unmatched_left;  // detections seen in one image only
  std::vector<int> unmatched_right;
};

// Symmetric epipolar distance (px) of a left and a right image point of a
// calibrated pair: the mean of each point's distance to the other's
// epipolar line, measured in undistorted pixels of its own camera. +inf when
// a point cannot be unprojected.
double EpipolarDistancePx(const StereoRig& rig, const Eigen::Vector2d& left_px,
                          const Eigen::Vector2d& right_px);

// The 3D point (left frame) seen at left_px and right_px, by the midpoint of
// the two rays refined by Gauss-Newton on the reprojection error; its
// covariance from the 2x2 pixel covariances. nullopt when a point cannot be
// unprojected or the rays are (nearly) parallel.
struct TriangulatedPoint {
  Eigen::Vector3d p_in_left = Eigen::Vector3d::Zero();
  Eigen::Matrix3d covariance_m2 = Eigen::Matrix3d::Zero();
  double reprojection_rms_px = 0.0;
};
std::optional<TriangulatedPoint> TriangulateStereo(
    const StereoRig& rig, const Eigen::Vector2d& left_px,
    const Eigen::Vector2d& right_px,
    const Eigen::Matrix2d& left_covariance_px2 = Eigen::Matrix2d::Identity(),
    const Eigen::Matrix2d& right_covariance_px2 = Eigen::Matrix2d::Identity());

// Matches left and right detections (one-to-one, cheapest first: the
// epipolar distance in units of max_epipolar_px, plus the distance
// mismatch when the radius is known) and triangulates each match's centre
// image points. Detections without a partner are listed, not dropped.
StereoSphereResult MatchStereoSpheres(const std::vector<SphereDetection>& left,
                                      const std::vector<SphereDetection>& right,
                                      const StereoRig& rig,
                                      const StereoSphereOptions& options = {});

// --- Overlay -----------------------------------------------------------------

struct SphereOverlayOptions {
  cv::Scalar outline_bgr{0, 255, 0};           // the fitted sphere outline
  cv::Scalar centre_bgr{0, 0, 255};            // image of the sphere centre
  cv::Scalar ellipse_centre_bgr{255, 0, 255};  // the ellipse's centre
  cv::Scalar inlier_bgr{255, 255, 0};          // inlier edge points
  cv::Scalar outlier_bgr{0, 128, 255};         // outlier edge points
  cv::Scalar extra_bgr{255, 0, 0};             // extra points (lidar)
  bool draw_edge_points = false;
  bool draw_labels = true;  // the detection's index and cue name
  int thickness = 1;
  int marker_size_px = 6;
  bool Check(std::string* why) const;
};

// Draws onto `image` (CV_8UC3; a grey image is converted first) the
// outlines, the centre image points, the ellipse centres and optionally the
// edge points of `detections`, and `extra_points_px` (e.g. lidar points on
// the spheres projected into the image). Sub-pixel positions are kept
// (cv::LINE_AA with 4 fractional bits).
void DrawSphereDetections(
    cv::Mat* image, const CameraIntrinsics& camera,
    const std::vector<SphereDetection>& detections,
    const std::vector<Eigen::Vector2d>& extra_points_px = {},
    const SphereOverlayOptions& options = {});

}  // namespace mmcal
