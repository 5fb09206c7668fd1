#include "datasets/synthetic_boards.h"

#include <cmath>
#include <random>
#include <sstream>

#include <glog/logging.h>

#include "calib/camera/target.h"

namespace mmcal {

bool SyntheticBoardOptions::Check(std::string* why) const {
  std::ostringstream s;
  if (num_views < 1)
    s << "num_views must be >= 1";
  else if (!(min_distance_m > 0 && max_distance_m >= min_distance_m))
    s << "need 0 < min_distance_m <= max_distance_m";
  else if (!(corner_noise_px >= 0))
    s << "corner_noise_px must be >= 0";
  else if (!(outlier_fraction >= 0 && outlier_fraction <= 1))
    s << "outlier_fraction must be in [0, 1]";
  else if (!(board_flex_m >= 0 && board_flex_m <= 0.01))
    s << "board_flex_m must be in [0, 0.01] m";
  if (why) *why = s.str();
  return s.str().empty();
}

StereoRig PaperStereoRig() {
  StereoRig rig;
  rig.left.width = rig.right.width = 1280;
  rig.left.height = rig.right.height = 720;
  rig.left.params = {755.7, 749.4,  671.3,   279.4, -0.25,
                     0.05,  0.0008, -0.0011, 0.0};
  rig.right.params = {737.0797, 738.1565, 671.3,   279.4, -0.25,
                      0.05,     0.0008,   -0.0011, 0.0};
  rig.right_from_left =
      Rigid3d::FromAngleAxis(Eigen::Vector3d(0.0079, 0.0276, -0.0196),
                             Eigen::Vector3d(-0.119936, -0.0003041, -0.000821));
  return rig;
}

std::vector<Eigen::Vector3d> ChessboardCorners(int rows, int cols,
                                               double square_m) {
  std::vector<Eigen::Vector3d> out;
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c)
      out.emplace_back(c * square_m, r * square_m, 0.0);
  }
  return out;
}

SyntheticBoardData MakeSyntheticBoardViews(
    const StereoRig& truth,
    const std::vector<Eigen::Vector3d>& corners_in_board,
    const SyntheticBoardOptions& options) {
  std::string why;
  CHECK(options.Check(&why)) << why;
  CHECK(!corners_in_board.empty());
  std::mt19937_64 rng(options.seed);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::normal_distribution<double> gauss(0.0, 1.0);
  const double deg = M_PI / 180.0;

  Eigen::Vector3d board_centre = Eigen::Vector3d::Zero();
  for (const auto& p : corners_in_board) board_centre += p;
  board_centre /= corners_in_board.size();

  auto inside = [&](const CameraIntrinsics& cam, const Eigen::Vector3d& p,
                    Eigen::Vector2d* uv) {
    const auto proj = cam.Project(p);
    if (!proj) return false;
    *uv = *proj;
    const double m = options.margin_px;
    return uv->x() >= m && uv->y() >= m && uv->x() <= cam.width - 1 - m &&
           uv->y() <= cam.height - 1 - m;
  };

  const BoardWarpShape flex_shape(corners_in_board);
  SyntheticBoardData data;
  constexpr int kMaxTriesPerView = 10000;
  for (int v = 0; v < options.num_views; ++v) {
    // Stratify the distances so every run spans the whole range.
    const double t =
        options.num_views > 1 ? double(v) / (options.num_views - 1) : 0.5;
    bool accepted = false;
    for (int attempt = 0; attempt < kMaxTriesPerView && !accepted; ++attempt) {
      const double distance =
          options.min_distance_m +
          t * (options.max_distance_m - options.min_distance_m);
      // Direction of the board centre: anywhere within the left camera's view.
      const Eigen::Vector2d uv_centre(uniform(rng) * truth.left.width,
                                      uniform(rng) * truth.left.height);
      const auto ray = truth.left.Unproject(uv_centre);
      if (!ray) continue;
      const Eigen::Vector3d dir =
          Eigen::Vector3d(ray->x(), ray->y(), 1.0).normalized();
      const Eigen::Vector3d centre_in_left = distance * dir;
      // Board faces the camera (board z towards -view direction), then tilts.
      const Eigen::Matrix3d facing =
          Eigen::AngleAxisd((2 * uniform(rng) - 1) * options.max_roll_deg * deg,
                            Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd((2 * uniform(rng) - 1) * options.max_tilt_deg * deg,
                            Eigen::Vector3d::UnitX()) *
          Eigen::AngleAxisd((2 * uniform(rng) - 1) * options.max_tilt_deg * deg,
                            Eigen::Vector3d::UnitY())
              .toRotationMatrix();
      const Eigen::Quaterniond rotation(facing);
      const Rigid3d left_from_board(rotation,
                                    centre_in_left - rotation * board_centre);
      // The view's flexed board (the flex draws do not touch rng).
      std::vector<Eigen::Vector3d> flexed = corners_in_board;
      if (options.board_flex_m > 0.0) {
        std::mt19937_64 flex_rng(options.seed ^
                                 (0x9E3779B97F4A7C15ull * (v + 1)));
        std::normal_distribution<double> flex(0.0, options.board_flex_m);
        const double fx = flex(flex_rng), fy = flex(flex_rng);
        const double ft = flex(flex_rng);
        for (Eigen::Vector3d& p : flexed) {
          const Eigen::Vector3d m = flex_shape.FlexModes(p.x(), p.y());
          p.z() += fx * m.x() + fy * m.y() + ft * m.z();
        }
      }
      StereoView view;
      view.name = "view_" + std::to_string(v);
      int left_seen = 0;
      int right_seen = 0;
      for (size_t id = 0; id < corners_in_board.size(); ++id) {
        const Eigen::Vector3d p_in_left = left_from_board * flexed[id];
        const Eigen::Vector3d p_in_right = truth.right_from_left * p_in_left;
        Eigen::Vector2d uv;
        if (inside(truth.left, p_in_left, &uv)) {
          view.left.Add(id, uv);
          ++left_seen;
        }
        if (inside(truth.right, p_in_right, &uv)) {
          view.right.Add(id, uv);
          ++right_seen;
        }
      }
      if (left_seen < options.min_left_visible * corners_in_board.size() ||
          right_seen < options.min_right_visible * corners_in_board.size()) {
        continue;
      }
      accepted = true;
      data.left_from_board.push_back(left_from_board);
      data.views.push_back(std::move(view));
    }
    CHECK(accepted) << "could not place synthetic board view " << v;
  }
  // Noise, then outliers, in a fixed order so the draws are reproducible.
  for (size_t v = 0; v < data.views.size(); ++v) {
    for (bool right : {false, true}) {
      CornerObservations& obs =
          right ? data.views[v].right : data.views[v].left;
      for (size_t k = 0; k < obs.size(); ++k) {
        obs.pixels[k] +=
            options.corner_noise_px * Eigen::Vector2d(gauss(rng), gauss(rng));
        if (uniform(rng) < options.outlier_fraction) {
          const double angle = 2 * M_PI * uniform(rng);
          const double size =
              options.outlier_min_px +
              uniform(rng) * (options.outlier_max_px - options.outlier_min_px);
          obs.pixels[k] +=
              size * Eigen::Vector2d(std::cos(angle), std::sin(angle));
          data.outliers.push_back(
              {static_cast<int>(v), right, static_cast<int>(k)});
        }
      }
    }
  }
  return data;
}

}  // namespace mmcal
