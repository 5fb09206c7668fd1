// Calibration-target description: the board's geometry, the id of every
// corner and its position in the board frame, and the YAML file that
// describes a target (docs/targets.md).
//
// Board frames and corner ids (metres, z = 0 on the printed face):
//
// Chessboard (OpenCV's layout). rows x cols INNER corners, square edge s.
//   corner id = row * cols + col,  p_in_board = (col * s, row * s, 0).
//   x runs along a row of `cols` corners (OpenCV's patternSize is
//   (cols, rows)), y along the `rows` direction; seen from the printed side
//   with corner 0 top-left, x points right and y down (z into the board).
//   Colour: the square bounded by corners 0, 1, cols and cols + 1 is black,
//   and so is the outer square diagonally outside corner 0 (OpenCV's
//   pattern.png). A board whose rows + cols is even looks the same after a
//   180 degree turn; see target_detector.h for how ids are then assigned.
//
// AprilGrid (Kalibr's layout). rows x cols tag36h11 tags, tag edge s (the
// black square, not counting the white border), gap g = tag_spacing * s
// between neighbouring black squares, pitch = s + g.
//   tag id = row * cols + col; tag 0's origin corner is the board origin.
//   The tag's origin corner sits at (col * pitch, row * pitch, 0).
//   corner id = 4 * tag_id + k, with k = 0..3 at
//     k=0: origin + (0, 0)   k=1: origin + (s, 0)
//     k=2: origin + (s, s)   k=3: origin + (0, s)
//   Seen from the printed side with the tags upright, x points right and y
//   UP (z out of the board towards the viewer), tag 0 is the bottom-left tag
//   and k = 0..3 runs bottom-left, bottom-right, top-right, top-left: the
//   order in which Kalibr stores a tag's corners. Kalibr's own point index
//   interleaves the tags' corners in a (2 rows) x (2 cols) grid; it maps to
//   ours as kalibr = (2 row + (k >= 2)) * 2 cols + 2 col + (k == 1 || k == 2).
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/StdVector>

namespace YAML {
class Emitter;
}

namespace mmcal {

enum class TargetType { kChessboard, kAprilGrid };

// "chessboard" or "aprilgrid", the spelling used in target YAML files.
const char* TargetTypeName(TargetType type);

struct TargetSpec {
  TargetType type = TargetType::kChessboard;
  // chessboard: rows/cols = INNER corners (OpenCV's patternSize is (cols,
  // rows)); aprilgrid: rows/cols = number of tags (Kalibr's aprilgrid layout).
  int rows = 0;
  int cols = 0;
  double square_size_m = 0.0;  // chessboard: square edge
  double tag_size_m = 0.0;     // aprilgrid: black tag edge
  double tag_spacing = 0.0;    // aprilgrid: gap between tags / tag_size
  std::string tag_family = "tag36h11";  // aprilgrid: only tag36h11
  // The 1-sigma of the printed size over the nominal one (relative, in
  // [0, 0.05]): the calibration cannot see a print's scale error (a board
  // 0.1 % large at a 0.1 % larger distance looks the same), which scales the
  // baseline, so its uncertainty is added to the baseline's
  // (docs/targets.md, "The print's scale"). 0.002 by default: a print at
  // 100 % on an office printer, unmeasured; measure the printed grid with a
  // steel rule and give what the reading supports.
  double scale_sigma = 0.002;

  // A chessboard of rows x cols inner corners and an AprilGrid of rows x cols
  // tags, as built in code (tests, simulators); files use LoadTargetSpec.
  static TargetSpec Chessboard(int rows, int cols, double square_size_m) {
    TargetSpec t;
    t.type = TargetType::kChessboard;
    t.rows = rows;
    t.cols = cols;
    t.square_size_m = square_size_m;
    return t;
  }
  static TargetSpec AprilGrid(int rows, int cols, double tag_size_m,
                              double tag_spacing) {
    TargetSpec t;
    t.type = TargetType::kAprilGrid;
    t.rows = rows;
    t.cols = cols;
    t.tag_size_m = tag_size_m;
    t.tag_spacing = tag_spacing;
    return t;
  }

  // rows * cols (chessboard) or 4 * rows * cols (aprilgrid).
  int NumCorners() const;
  // Number of tags (aprilgrid), 0 for a chessboard.
  int NumTags() const;
  // Index = corner id; z = 0; metres, in the board frame (see above).
  std::vector<Eigen::Vector3d> CornerPointsInBoard() const;
  // True when the values describe a usable target; otherwise false and, if
  // why is not null, *why names the offending field and the valid range.
  bool Check(std::string* why) const;
};

// Reads a target YAML file (format in docs/targets.md). Throws InputError
// naming the file, and the field where one is at fault, when the file is
// missing or unreadable, a field is missing, has the wrong type or is out of
// range.
TargetSpec LoadTargetSpec(const std::string& path);

// The shape of a printed board's deflection out of its plane (mrcal's board
// warp, `calobject_warp`): over the bounding box of the board's corners
// (CornerPointsInBoard), whose centre is (x0, y0) and half-sides (hx, hy),
// the point of nominal coordinates (x, y) lies off the plane, along board
// +z, by warp_x (1 - xr^2) + warp_y (1 - yr^2) with xr = (x - x0) / hx,
// yr = (y - y0) / hy: no deflection at the grid's edges, warp_x + warp_y at
// its centre. The renderer's printed board (datasets/camera_realism.h) and
// the stereo calibration's estimate of the warp
// (solvers/stereo_calibration.h) share it.
class BoardWarpShape {
 public:
  // CHECK-fails on an empty corner list.
  explicit BoardWarpShape(const std::vector<Eigen::Vector3d>& corners_in_board);
  // (1 - xr^2, 1 - yr^2) at the nominal point (x, y), metres: the
  // deflection per metre of warp_x and of warp_y.
  Eigen::Vector2d Basis(double x_m, double y_m) const;
  // xr yr: a twist of the board about its centre lines (the renderer's
  // flexed print; the calibration does not estimate it).
  double Twist(double x_m, double y_m) const;
  // (Basis, Twist): the deflection per metre of warp_x, warp_y and twist, the
  // three modes of a flexing board (its render, its simulation and the
  // stereo covariance's board-flex family).
  Eigen::Vector3d FlexModes(double x_m, double y_m) const;

 private:
  double x0_ = 0, y0_ = 0, half_x_ = 1, half_y_ = 1;
};

// Writes `target` in the format LoadTargetSpec reads. Throws InputError when
// the file cannot be written; CHECK-fails on a target that fails Check().
void SaveTargetSpec(const TargetSpec& target, const std::string& path);
// The map SaveTargetSpec writes, inside another YAML document (set the
// emitter's precision to 17 for exact round trips).
void EmitTargetSpec(YAML::Emitter& out, const TargetSpec& target);

}  // namespace mmcal
