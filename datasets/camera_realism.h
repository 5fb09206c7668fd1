// Camera realism for the synthetic lab's renderers (board_renderer.h,
// scene_renderer.h): what a real camera does to the ideal, area-sampled
// image between the lens and the file, and the printed board's departures
// from the nominal target (docs/dataset-format.md, "Camera realism").
//
// The renderers compute the ideal image first: for each pixel (and
// channel) the mean over its area of the light the scene sends, in linear
// grey levels (255 = a white print under the full light; the present
// images' scale). With every effect off (CameraRealism's defaults) they
// then add their Gaussian noise and round, exactly as they always did, so
// the images are the same bytes as before. With any effect on,
// FinishImage applies, in the order light meets them:
//  1. vignetting: the level times V (cos^4 of the pixel ray's angle to the
//     optical axis, or 1 + a1 r^2 + a2 r^4 + a3 r^6 with r the distance
//     from the principal point over its largest value at a pixel centre);
//  2. blur: a Gaussian point-spread function per pixel, of variance
//     sigma_lens(r)^2 + (c / 4)^2: the lens's sigma, growing from
//     blur_sigma_centre_px at the principal point to blur_sigma_corner_px
//     at the farthest pixel as r^2, and the thin-lens circle of confusion
//     c (px) of what the pixel sees, a disk of diameter c taken as the
//     Gaussian of the same second moment (a disk of radius R has R^2 / 4
//     per axis). Applied as two separable gather passes, each pixel with
//     its own sigma (exact where sigma is constant; an approximation
//     across depth edges);
//  3. sensor noise: either the renderer's Gaussian (noise_sigma grey
//     levels, today's model) or photon noise: the level is a mean of
//     level / gain_dn_per_e electrons, drawn Poisson (exactly below
//     kPoissonExactMaxE electrons, N(mu, mu) above: skewness under 0.032),
//     clipped at full_well_e, plus N(0, read_noise_e^2), times
//     gain_dn_per_e; the variance in grey levels is then
//     gain * level + (gain * read_noise_e)^2 (+ 1/12 from the rounding);
//  4. tone curve: 255 (x / 255)^(1 / gamma) of the level clamped to
//     [0, 255];
//  5. quantisation to 8 bits (round half away from zero, clamp);
//  6. JPEG: encoded at jpeg_quality and decoded (OpenCV, libjpeg), as the
//     MYNT EYE D1000's MJPG output mode would.
// The noise of row v is drawn from a generator seeded by (seed, v), so the
// bytes do not depend on the thread count.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "calib/camera/camera_model.h"
#include "calib/camera/target.h"

namespace mmcal {

enum class SensorNoiseModel { kGaussian, kPhoton };
enum class VignettingModel { kNone, kCos4, kPolynomial };

// The largest blur sigma (lens and defocus together) FinishImage applies,
// pixels; larger sigmas are clamped to it.
inline constexpr double kMaxBlurSigmaPx = 16.0;
// Photon counts below this mean are drawn Poisson, above it N(mu, mu).
inline constexpr double kPoissonExactMaxE = 1000.0;

struct CameraRealism {
  // Lens blur: Gaussian sigma at the principal point and at the pixel
  // farthest from it, pixels, in [0, 8]; sigma(r) = centre + (corner -
  // centre) r^2. 0 and 0: no lens blur.
  double blur_sigma_centre_px = 0.0;
  double blur_sigma_corner_px = 0.0;
  // Defocus (thin lens): off, or a lens focused at focus_distance_m
  // ([0.05, 1000] m) with f-number f_number ([0.5, 32]) on pixels of
  // pixel_pitch_um ([0.5, 50] um); the focal length is fx * pixel pitch.
  bool defocus = false;
  double focus_distance_m = 1.5;
  double f_number = 2.0;
  double pixel_pitch_um = 3.75;
  // Sensor noise: kGaussian (the renderer's noise_sigma) or kPhoton.
  SensorNoiseModel sensor_noise = SensorNoiseModel::kGaussian;
  double full_well_e = 24500.0;            // [100, 1e7] electrons
  double gain_dn_per_e = 255.0 / 24500.0;  // [1e-5, 10] grey levels / e
  double read_noise_e = 5.0;               // [0, 1000] electrons
  // Vignetting: none, cos^4 of the ray angle, or the radial polynomial
  // 1 + a1 r^2 + a2 r^4 + a3 r^6, which must stay in (0, 2] on r in [0, 1].
  VignettingModel vignetting = VignettingModel::kNone;
  std::array<double, 3> vignetting_coefficients = {0.0, 0.0, 0.0};
  // Tone curve exponent, [0.2, 5]; 1: linear.
  double gamma = 1.0;
  // JPEG quality in [1, 100]; 0: no JPEG round trip.
  int jpeg_quality = 0;

  // True when every field is in range; otherwise false and, if why is not
  // null, *why names the field and its range.
  bool Check(std::string* why) const;
  // Whether any effect is on (FinishImage has work to do).
  bool Active() const;
  // Whether every field equals the default's (nothing to record in a file).
  bool IsDefault() const;
  bool NeedsDepth() const { return defocus; }
  bool NeedsRayAngles() const { return vignetting == VignettingModel::kCos4; }

  // The lens's Gaussian sigma at normalised radius r in [0, 1], pixels.
  double LensSigmaPx(double r) const;
  // The thin-lens circle of confusion of a point at depth_m (camera z,
  // metres; +inf: at infinity) through a lens of focal length fx_px
  // pixels: c = (f / N) * f / (s_f - f) * |s - s_f| / s, in pixels. 0 when
  // defocus is off.
  double CircleOfConfusionPx(double depth_m, double fx_px) const;
  // The polynomial or cos^4 vignetting factor (1 for kNone): r is the
  // normalised radius, ray_tan2 = x^2 + y^2 of the pixel's normalised ray.
  double VignettingFactor(double r, double ray_tan2) const;
};

// The renderer's noiseless image and what the effects need of each pixel.
struct IdealImage {
  int width = 0, height = 0, channels = 1;
  // Linear grey levels, row-major, channels interleaved (BGR for colour).
  std::vector<double> level;
  // x^2 + y^2 of the normalised ray through each pixel centre (NaN: none);
  // filled only when the realism NeedsRayAngles().
  std::vector<float> ray_tan2;
  // Camera z (metres) of what each pixel sees, +inf: nothing; filled only
  // when the realism NeedsDepth().
  std::vector<float> depth_m;
};

// The 8-bit image (CV_8UC1 or CV_8UC3) of `ideal` through `realism` (the
// steps above); gaussian_noise_sigma (grey levels) is used when the sensor
// model is kGaussian. CHECK-fails on a realism that fails Check() or an
// ideal image whose buffers do not match its size.
cv::Mat FinishImage(const IdealImage& ideal, const CameraIntrinsics& camera,
                    const CameraRealism& realism, double gaussian_noise_sigma,
                    uint64_t seed, int threads);

// The printed board: its deflection normal to the board plane (mrcal's
// board warp, `calobject_warp`: a paraboloid over the inner-corner grid)
// and a print scale error. A printed point of nominal board coordinates
// (x, y) (metres, target.h) lies at ((1 + scale_error) x,
// (1 + scale_error) y, warp_x_m (1 - xr^2) + warp_y_m (1 - yr^2)), xr and
// yr in [-1, 1] across the nominal inner-corner grid (its centre 0), so the
// board's centre is deflected by warp_x_m + warp_y_m along board +z and
// its inner-corner edges by 0. The in-plane coordinates are those of the
// flat print (mrcal's model; the arc length the sag adds is second order).
//
// The print's local position error (position_jitter_m): the pattern's point
// of nominal coordinates q is printed at q + d(q), d bilinear between the
// nodes of a square lattice of pitch target.square_size_m (chessboard) or
// the tag pitch (AprilGrid) from the board origin, so a chessboard's corners
// are nodes; at each node both components of d are independent N(0,
// position_jitter_m^2) clamped at +-kPrintJitterClampSigmas sigma (which
// moves sigma by < 0.1 % and bounds |d| per axis, a bound the renderer uses
// to skip the inversion away from the pattern's edges), drawn from
// (jitter_seed, node) alone: the same board
// in every view and every dataset of one jitter_seed. No model of the
// calibration absorbs it (the board warp, the scale error and the lens
// model are smooth); it stands for a printer's dot placement and the
// paper's local stretch.
inline constexpr double kPrintJitterClampSigmas = 4.0;

struct BoardPrint {
  double warp_x_m = 0.0;           // [-0.05, 0.05] m
  double warp_y_m = 0.0;           // [-0.05, 0.05] m
  double scale_error = 0.0;        // printed / nominal size - 1, [-0.05, 0.05]
  double position_jitter_m = 0.0;  // per-axis sigma at the nodes, [0, 0.002] m
  uint32_t jitter_seed = 1;
  // A twist: + twist_m xr yr along board +z ([-0.05, 0.05] m), 0 at the
  // grid's centre lines.
  double twist_m = 0.0;
  // A hand-held board flexes between views: each view's print adds
  // N(0, flex_sigma_m^2) to warp_x_m, warp_y_m and twist_m
  // (ViewBoardPrint); [0, 0.01] m. The calibration's board warp is one for
  // all views, so the flex stays in the residuals.
  double flex_sigma_m = 0.0;

  bool Check(std::string* why) const;
  bool IsDefault() const {
    return warp_x_m == 0.0 && warp_y_m == 0.0 && scale_error == 0.0 &&
           position_jitter_m == 0.0 && jitter_seed == 1 && twist_m == 0.0 &&
           flex_sigma_m == 0.0;
  }
  bool Warped() const {
    return warp_x_m != 0.0 || warp_y_m != 0.0 || twist_m != 0.0;
  }
  bool Jittered() const { return position_jitter_m != 0.0; }
  // No component of the jitter d exceeds this anywhere, metres.
  double JitterBoundM() const {
    return kPrintJitterClampSigmas * position_jitter_m;
  }
};

// The deflection of `print` over `target`'s board: z_in_board(x, y) of the
// nominal point (x, y), metres.
class BoardWarp {
 public:
  BoardWarp(const TargetSpec& target, const BoardPrint& print);
  double ZInBoardM(double x_nominal_m, double y_nominal_m) const;
  // The print's in-plane position error d at the nominal point, metres.
  Eigen::Vector2d JitterM(double x_nominal_m, double y_nominal_m) const;
  // The nominal point q printed at the unscaled in-plane point p: q + d(q)
  // = p, by fixed-point steps (d's slope is position_jitter_m / pitch).
  Eigen::Vector2d NominalOfPrinted(double x_m, double y_m) const;
  // Where the printed point of nominal coordinates (x, y) really is.
  Eigen::Vector3d PointInBoard(double x_nominal_m, double y_nominal_m) const;

 private:
  // Node (i, j)'s jitter.
  Eigen::Vector2d NodeJitterM(int64_t i, int64_t j) const;

  BoardPrint print_;
  BoardWarpShape shape_;
  double pitch_m_ = 1.0;  // the jitter lattice's
};

// The print of board view `view` of a dataset of random seed `seed`: `board`
// with its flex drawn (flex_sigma_m > 0: N(0, flex_sigma_m^2) added to
// warp_x_m, warp_y_m and twist_m from (seed, view) alone, the same print for
// both cameras of the view) and flex_sigma_m 0; `board` itself without flex.
BoardPrint ViewBoardPrint(const BoardPrint& board, uint64_t seed, int view);

// The true positions of the target's inner corners (CornerPointsInBoard's
// order) on the printed board: what the detector's corners are to be
// compared with. Equal to CornerPointsInBoard() for the default print.
std::vector<Eigen::Vector3d> PrintedCornerPointsInBoard(
    const TargetSpec& target, const BoardPrint& print);

}  // namespace mmcal
