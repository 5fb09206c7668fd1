// Board poses a person would hold (board_poses.h).
#include "datasets/board_poses.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <optional>
#include <random>
#include <string>
#include <utility>

#include <Eigen/Geometry>
#include <glog/logging.h>

#include "calib/core/input_error.h"

namespace mmcal {
namespace {

constexpr double kDeg = M_PI / 180.0;
// Samples along each edge of the printed area checked against the image
// border (the lens bends the edges, so the four corners are not enough).
constexpr int kEdgeSamples = 16;
// Draws of a pose's tilt, roll and cell position before giving up.
constexpr int kMaxTriesPerPose = 400;
// After this many failed draws at the pose's own distance, the next
// kTriesMovingNearer draws move it to min_distance_m (a far board may not
// fit in the room), the rest stay there.
constexpr int kTriesAtOwnDistance = 20;
constexpr int kTriesMovingNearer = 200;
// Steps of the search from the cell's anchor towards the image centre.
constexpr int kAnchorSteps = 16;
// Bisections of the slide along each image axis towards the anchor.
constexpr int kSlideBisections = 6;

std::string Fixed(double v, int digits) {
  char text[64];
  std::snprintf(text, sizeof(text), "%.*f", digits, v);
  return text;
}

// The printed area's outline in the board frame: kEdgeSamples points per
// edge, corners included.
std::vector<Eigen::Vector3d> OutlinePointsInBoard(const TargetSpec& target) {
  const BoardPrintedArea area = PrintedAreaOf(target);
  const Eigen::Vector2d lo = area.min_in_board_m, hi = area.max_in_board_m;
  std::vector<Eigen::Vector3d> out;
  for (int k = 0; k < kEdgeSamples; ++k) {
    const double t = double(k) / kEdgeSamples;
    const double x = lo.x() + t * (hi.x() - lo.x());
    const double y = lo.y() + t * (hi.y() - lo.y());
    out.emplace_back(x, lo.y(), 0.0);
    out.emplace_back(hi.x() - (x - lo.x()), hi.y(), 0.0);
    out.emplace_back(lo.x(), hi.y() - (y - lo.y()), 0.0);
    out.emplace_back(hi.x(), y, 0.0);
  }
  return out;
}

Eigen::Vector3d BoardCentreInBoard(const TargetSpec& target) {
  const BoardPrintedArea area = PrintedAreaOf(target);
  const Eigen::Vector2d c = 0.5 * (area.min_in_board_m + area.max_in_board_m);
  return Eigen::Vector3d(c.x(), c.y(), 0.0);
}

// How far uv lies outside the image shrunk by margin_px (0 when inside).
double OutsideBy(const CameraIntrinsics& camera, const Eigen::Vector2d& uv,
                 double margin_px) {
  const double lo = margin_px;
  const double hi_u = camera.width - 1 - margin_px;
  const double hi_v = camera.height - 1 - margin_px;
  return std::max(
      {0.0, lo - uv.x(), uv.x() - hi_u, lo - uv.y(), uv.y() - hi_v});
}

// A permutation of 0..n-1 (Fisher-Yates on `uniform`, the same on every
// standard library, unlike std::shuffle).
std::vector<int> Permutation(int n, const std::function<double()>& uniform) {
  std::vector<int> p(n);
  for (int i = 0; i < n; ++i) p[i] = i;
  for (int i = n - 1; i > 0; --i) {
    const int j = std::min(i, static_cast<int>(uniform() * (i + 1)));
    std::swap(p[i], p[j]);
  }
  return p;
}

// The image cells of the board centres: a grid of about the image's aspect
// with at least `count` cells, its outer ring first (so the image's corners
// and edges are always among them), then the inner cells; one per pose.
struct Cell {
  int col = 0, row = 0, cols = 1, rows = 1;
  bool outer = false;  // on the grid's outer ring
};
std::vector<Cell> CellsForPoses(int count, int width, int height) {
  const int rows =
      std::max(1, static_cast<int>(std::lround(
                      std::sqrt(double(count) * height / std::max(1, width)))));
  const int cols = (count + rows - 1) / rows;
  std::vector<Cell> outer, inner;
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) {
      const bool edge = r == 0 || c == 0 || r == rows - 1 || c == cols - 1;
      (edge ? outer : inner).push_back({c, r, cols, rows, edge});
    }
  }
  outer.insert(outer.end(), inner.begin(), inner.end());
  outer.resize(count);
  return outer;
}

// The anchor of a cell in the left image: a random point of the cell, on
// the image border for the outer cells' outer sides.
Eigen::Vector2d CellAnchor(const Cell& cell, int width, int height,
                           const std::function<double()>& uniform) {
  const auto coordinate = [&](int i, int n, double size) {
    if (n > 1 && i == 0) return 0.0;
    if (n > 1 && i == n - 1) return size - 1;
    return (i + uniform()) / n * size;
  };
  return Eigen::Vector2d(coordinate(cell.col, cell.cols, width),
                         coordinate(cell.row, cell.rows, height));
}

class HeldPoseMaker {
 public:
  HeldPoseMaker(const Scene& scene, const TargetSpec& target,
                const StereoRig& stereo, const Rigid3d& world_from_left,
                const BoardPoseGenerator& generator)
      : scene_(scene),
        target_(target),
        stereo_(stereo),
        world_from_left_(world_from_left),
        gen_(generator),
        centre_in_board_(BoardCentreInBoard(target)),
        rng_(generator.seed) {}

  std::vector<Rigid3d> Make() {
    const int n = gen_.count;
    const std::function<double()> uniform = [this] { return Uniform(); };
    const std::vector<Cell> cells =
        CellsForPoses(n, stereo_.left.width, stereo_.left.height);
    // The outer cells take the far distances (a small board reaches the
    // image's corners), the inner ones the near distances, each group in a
    // random order; the poses visit the cells in a random order.
    const int outer = static_cast<int>(
        std::count_if(cells.begin(), cells.end(),
                      [](const Cell& cell) { return cell.outer; }));
    std::vector<int> stratum_of_cell(n);
    const std::vector<int> outer_order = Permutation(outer, uniform);
    const std::vector<int> inner_order = Permutation(n - outer, uniform);
    for (int k = 0; k < outer; ++k) stratum_of_cell[k] = n - 1 - outer_order[k];
    for (int k = outer; k < n; ++k) stratum_of_cell[k] = inner_order[k - outer];
    const std::vector<int> cell_of_pose = Permutation(n, uniform);
    std::vector<Rigid3d> out;
    for (int v = 0; v < n; ++v) {
      const int stratum = stratum_of_cell[cell_of_pose[v]];
      const double t = n > 1 ? double(stratum) / (n - 1) : 0.5;
      const double distance_m =
          gen_.min_distance_m + t * (gen_.max_distance_m - gen_.min_distance_m);
      out.push_back(Place(v, cells[cell_of_pose[v]], distance_m));
    }
    return out;
  }

 private:
  double Uniform() { return std::uniform_real_distribution<double>()(rng_); }

  // Pose v at its distance, its cell and random tilt and roll, redrawn
  // until it passes every check of board_poses.h. Each draw takes the first
  // position from the cell's anchor towards the image centre that both
  // cameras see whole (so the outer cells' boards end against the border);
  // when that position meets the room, the next draws move the board
  // nearer, and only the last ones (at min_distance_m) give up the border
  // for positions nearer the centre.
  Rigid3d Place(int v, const Cell& cell, double distance_m) {
    const CameraIntrinsics& left = stereo_.left;
    const Eigen::Vector2d centre_px(0.5 * (left.width - 1),
                                    0.5 * (left.height - 1));
    for (int attempt = 0; attempt < kMaxTriesPerPose; ++attempt) {
      const double f = std::clamp(
          double(attempt - kTriesAtOwnDistance) / kTriesMovingNearer, 0.0, 1.0);
      const double d = distance_m - f * (distance_m - gen_.min_distance_m);
      const Eigen::Vector2d anchor = CellAnchor(cell, left.width, left.height,
                                                [this] { return Uniform(); });
      Draw draw;
      // Tilt: sqrt keeps the normals uniform over the cone's solid angle.
      draw.tilt_rad = gen_.max_tilt_deg * kDeg * std::sqrt(Uniform());
      draw.tilt_azimuth_rad = 2 * M_PI * Uniform();
      draw.roll_rad = (2 * Uniform() - 1) * gen_.max_roll_deg * kDeg;
      const bool fall_back =
          attempt >= kTriesAtOwnDistance + kTriesMovingNearer;
      for (int step = 0; step <= kAnchorSteps; ++step) {
        const double lambda = 1.0 - double(step) / kAnchorSteps;
        const Eigen::Vector2d uv = centre_px + lambda * (anchor - centre_px);
        const std::optional<Rigid3d> left_from_board = PoseAt(uv, d, draw);
        if (!left_from_board || !InView(*left_from_board)) continue;
        // Slid into the anchor's corner or along its edge when that stays
        // in view and in the room, else where the line search stopped.
        const Rigid3d slid =
            PoseAt(Slide(uv, anchor, d, draw), d, draw).value();
        if (InRoom(slid)) return world_from_left_ * slid;
        if (InRoom(*left_from_board)) {
          return world_from_left_ * *left_from_board;
        }
        if (!fall_back) break;
      }
    }
    throw InputError(
        "the board pose generator could not place board pose " +
        std::to_string(v) + " (" + Fixed(distance_m, 2) +
        " m from the left camera) in view of both cameras, at most " +
        Fixed(gen_.max_tilt_deg, 1) + " deg from their lines of sight, " +
        Fixed(gen_.margin_px, 1) + " px inside both images and clear of " +
        "the room in " + std::to_string(kMaxTriesPerPose) +
        " draws (shorten distance_m or lower max_tilt_deg)");
  }

  struct Draw {
    double tilt_rad = 0, tilt_azimuth_rad = 0, roll_rad = 0;
  };

  // uv (whose board both cameras see whole) moved towards the anchor along
  // u, then along v, as far as both cameras still see the board whole
  // (bisection to 1/64 of the way): the line search stops at the first
  // border the board meets, this takes it into the corner.
  Eigen::Vector2d Slide(Eigen::Vector2d uv, const Eigen::Vector2d& anchor,
                        double distance_m, const Draw& draw) const {
    for (int axis = 0; axis < 2; ++axis) {
      const double gap = anchor[axis] - uv[axis];
      double lo = 0, hi = 1;
      for (int k = 0; k < kSlideBisections; ++k) {
        const double mid = 0.5 * (lo + hi);
        Eigen::Vector2d moved = uv;
        moved[axis] += mid * gap;
        const std::optional<Rigid3d> pose = PoseAt(moved, distance_m, draw);
        (pose && InView(*pose) ? lo : hi) = mid;
      }
      uv[axis] += lo * gap;
    }
    return uv;
  }

  // The board centred on the ray of the left pixel uv at distance_m, facing
  // the camera, then tilted and rolled by `draw`.
  std::optional<Rigid3d> PoseAt(const Eigen::Vector2d& uv, double distance_m,
                                const Draw& draw) const {
    const auto ray = stereo_.left.Unproject(uv);
    if (!ray) return std::nullopt;
    const Eigen::Vector3d dir =
        Eigen::Vector3d(ray->x(), ray->y(), 1.0).normalized();
    const Eigen::Quaterniond rotation =
        (Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), dir) *
         Eigen::AngleAxisd(
             draw.tilt_rad,
             Eigen::Vector3d(std::cos(draw.tilt_azimuth_rad),
                             std::sin(draw.tilt_azimuth_rad), 0)) *
         Eigen::AngleAxisd(draw.roll_rad, Eigen::Vector3d::UnitZ()))
            .normalized();
    return Rigid3d(rotation, distance_m * dir - rotation * centre_in_board_);
  }

  bool InView(const Rigid3d& left_from_board) const {
    for (int side = 0; side < 2; ++side) {
      const Rigid3d cam_from_board =
          side ? stereo_.right_from_left * left_from_board : left_from_board;
      if (!BoardViewProblem(target_, side ? stereo_.right : stereo_.left,
                            cam_from_board, gen_.margin_px, gen_.max_tilt_deg)
               .empty()) {
        return false;
      }
    }
    return true;
  }

  bool InRoom(const Rigid3d& left_from_board) const {
    return ValidateBoardPoses(scene_, target_,
                              {world_from_left_ * left_from_board})
        .empty();
  }

  const Scene& scene_;
  const TargetSpec& target_;
  const StereoRig& stereo_;
  const Rigid3d world_from_left_;
  const BoardPoseGenerator gen_;
  const Eigen::Vector3d centre_in_board_;
  std::mt19937_64 rng_;
};

}  // namespace

BoardPrintedArea PrintedAreaOf(const TargetSpec& target) {
  const std::vector<Eigen::Vector3d> corners = target.CornerPointsInBoard();
  Eigen::Vector2d lo = corners.front().head<2>(), hi = lo;
  for (const Eigen::Vector3d& c : corners) {
    lo = lo.cwiseMin(c.head<2>());
    hi = hi.cwiseMax(c.head<2>());
  }
  // Chessboard: one square beyond the inner corners, then one square of
  // white; AprilGrid: one tag (plus its gap) of white around the tags.
  const double margin_m = target.type == TargetType::kChessboard
                              ? 2 * target.square_size_m
                              : target.tag_size_m * (1 + target.tag_spacing);
  return {lo - Eigen::Vector2d::Constant(margin_m),
          hi + Eigen::Vector2d::Constant(margin_m)};
}

double BoardViewAngleDeg(const TargetSpec& target,
                         const Rigid3d& cam_from_board) {
  const Eigen::Vector3d centre = cam_from_board * BoardCentreInBoard(target);
  const Eigen::Vector3d normal =
      cam_from_board.rotation * Eigen::Vector3d::UnitZ();
  const double c = std::abs(normal.dot(centre.normalized()));
  return std::acos(std::min(1.0, c)) / kDeg;
}

std::string BoardViewProblem(const TargetSpec& target,
                             const CameraIntrinsics& camera,
                             const Rigid3d& cam_from_board, double margin_px,
                             double max_view_angle_deg) {
  const Eigen::Vector3d centre = cam_from_board * BoardCentreInBoard(target);
  if (centre.z() <= 0) return "the board is behind the camera";
  const std::vector<Eigen::Vector3d> corners = target.CornerPointsInBoard();
  int outside = 0;
  for (const Eigen::Vector3d& p : corners) {
    const Eigen::Vector3d p_in_cam = cam_from_board * p;
    const auto uv = p_in_cam.z() > 0 ? camera.Project(p_in_cam) : std::nullopt;
    outside += !uv || OutsideBy(camera, *uv, margin_px) > 0;
  }
  if (outside > 0) {
    return std::to_string(outside) + " of " + std::to_string(corners.size()) +
           " corners outside the image" +
           (margin_px > 0
                ? " (or within " + Fixed(margin_px, 1) + " px of its border)"
                : std::string());
  }
  double worst_px = 0;
  for (const Eigen::Vector3d& p : OutlinePointsInBoard(target)) {
    const Eigen::Vector3d p_in_cam = cam_from_board * p;
    const auto uv = p_in_cam.z() > 0 ? camera.Project(p_in_cam) : std::nullopt;
    if (!uv) return "the printed area reaches behind the camera";
    worst_px = std::max(worst_px, OutsideBy(camera, *uv, margin_px));
  }
  if (worst_px > 0) {
    return "the printed area is cut by the image border (" +
           Fixed(worst_px, 1) + " px " +
           (margin_px > 0 ? "beyond " + Fixed(margin_px, 1) + " px from it"
                          : std::string("outside")) +
           ")";
  }
  const double angle_deg = BoardViewAngleDeg(target, cam_from_board);
  if (angle_deg > max_view_angle_deg) {
    return "seen at " + Fixed(angle_deg, 1) +
           " deg from the line of sight (too foreshortened: at most " +
           Fixed(max_view_angle_deg, 1) + ")";
  }
  return "";
}

std::vector<Rigid3d> MakeHeldBoardPoses(const Scene& scene,
                                        const TargetSpec& target,
                                        const StereoRig& stereo,
                                        const Rigid3d& world_from_left,
                                        const BoardPoseGenerator& generator) {
  std::string why;
  CHECK(generator.Check(&why)) << why;
  return HeldPoseMaker(scene, target, stereo, world_from_left, generator)
      .Make();
}

}  // namespace mmcal
