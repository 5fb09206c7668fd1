// Pinhole camera with Brown-Conrady distortion (OpenCV "plumb_bob" order).
//
// Intrinsics block, 9 doubles: [fx fy cx cy k1 k2 p1 p2 k3] (pixels for the
// first four, dimensionless for the rest). For a point p_in_cam = (X, Y, Z),
// Z > 0, normalised coordinates x = X/Z, y = Y/Z, r^2 = x^2 + y^2:
//   radial = 1 + k1 r^2 + k2 r^4 + k3 r^6
//   xd = x radial + 2 p1 x y + p2 (r^2 + 2 x^2)
//   yd = y radial + p1 (r^2 + 2 y^2) + 2 p2 x y
//   u = fx xd + cx,  v = fy yd + cy
// This is the paper's eq. 1 written in OpenCV's convention (the paper's text
// swaps p1 and p2 between the lines; OpenCV's order is the one every consumer
// of our files expects). Pixel centres sit at integer coordinates: (0, 0) is
// the centre of the top-left pixel (docs/conventions.md).
//
// The model is a struct of static templates so every residual can be
// templated on the camera model and differentiated by Ceres; a new lens model
// is one more struct with the same members.
#pragma once

#include <array>
#include <optional>
#include <string>

#include <Eigen/Core>

namespace mmcal {

struct BrownConradyModel {
  static constexpr int kNumParams = 9;
  static constexpr const char* kName = "pinhole-brown-conrady";
  enum Index { kFx = 0, kFy, kCx, kCy, kK1, kK2, kP1, kP2, kK3 };

  // Normalised undistorted (x, y) -> normalised distorted (xd, yd).
  template <typename T>
  static void Distort(const T* params, const T& x, const T& y, T* xd, T* yd) {
    const T r2 = x * x + y * y;
    const T radial =
        T(1) + r2 * (params[kK1] + r2 * (params[kK2] + r2 * params[kK3]));
    const T p1 = params[kP1];
    const T p2 = params[kP2];
    *xd = x * radial + T(2) * p1 * x * y + p2 * (r2 + T(2) * x * x);
    *yd = y * radial + p1 * (r2 + T(2) * y * y) + T(2) * p2 * x * y;
  }

  // Camera-frame point -> pixel. Returns false (and leaves uv untouched) for
  // points at or behind the camera plane.
  template <typename T>
  static bool Project(const T* params, const T* p_in_cam, T* uv) {
    if (!(p_in_cam[2] > T(0))) return false;
    const T x = p_in_cam[0] / p_in_cam[2];
    const T y = p_in_cam[1] / p_in_cam[2];
    T xd, yd;
    Distort(params, x, y, &xd, &yd);
    uv[0] = params[kFx] * xd + params[kCx];
    uv[1] = params[kFy] * yd + params[kCy];
    return true;
  }
};

// A calibrated (or nominal) camera: model parameters and the image size.
struct CameraIntrinsics {
  int width = 0;
  int height = 0;
  std::array<double, BrownConradyModel::kNumParams> params{};  // see above

  double fx() const { return params[0]; }
  double fy() const { return params[1]; }
  double cx() const { return params[2]; }
  double cy() const { return params[3]; }
  Eigen::Matrix3d K() const;
  // OpenCV distortion vector [k1 k2 p1 p2 k3].
  std::array<double, 5> Distortion() const;

  // Pixel of a camera-frame point; nullopt behind the camera.
  std::optional<Eigen::Vector2d> Project(const Eigen::Vector3d& p_in_cam) const;

  // Normalised undistorted coordinates (x, y) of the ray through a pixel, by
  // Newton iteration on the distortion map. nullopt where the lens is not
  // invertible: the pixel lies beyond the radius at which the distortion
  // folds back (see Monotonicity) or the iteration did not converge.
  std::optional<Eigen::Vector2d> Unproject(const Eigen::Vector2d& uv) const;
  // The same with the lens's FoldRadius(*this) computed beforehand, for
  // callers that unproject many pixels (finding the fold takes ~400
  // polynomial evaluations). `fold_radius` must be FoldRadius(*this).
  std::optional<Eigen::Vector2d> Unproject(const Eigen::Vector2d& uv,
                                           double fold_radius) const;
};

// Undistorted normalised radius at which the radial map r (1 + k1 r^2 +
// k2 r^4 + k3 r^6) stops increasing (its first maximum), searched up to
// r = 5; +inf when it increases over that whole range.
double FoldRadius(const CameraIntrinsics& camera);

// Where a lens stops being one-to-one. The radial map r -> r (1 + k1 r^2 +
// k2 r^4 + k3 r^6) is increasing up to fold_radius (undistorted, normalised)
// where it peaks at fold_radius_distorted; past it two rays share one pixel
// and the far one maps nowhere. `monotonic_over_image` is true when every
// pixel of the image lies inside the fold and the full 2D distortion map
// (tangential terms included) has a positive Jacobian determinant along rays
// from the principal point to the image border.
struct LensMonotonicity {
  bool monotonic_over_image = false;
  double fold_radius = 0.0;                 // +inf when the map never folds
  double fold_radius_distorted = 0.0;       // +inf likewise
  double max_image_radius_distorted = 0.0;  // farthest image corner
  std::string message;                      // human-readable finding
};

LensMonotonicity CheckMonotonicity(const CameraIntrinsics& camera);

// Throws InputError(file, field, "a lens whose distortion is invertible
// over the whole image ...", "a lens that folds back: ...") unless
// CheckMonotonicity finds the lens one-to-one over its image: what the
// readers of a calibration file (stereo.yaml, an OpenCV stereo YAML) apply
// to each camera, as the rig file's reader does (datasets/rig_config.cc).
void RequireMonotonicLens(const CameraIntrinsics& camera,
                          const std::string& file, const std::string& field);

}  // namespace mmcal
