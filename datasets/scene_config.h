// The scene file of the synthetic lab (docs/dataset-format.md, "Scene
// file"): the materials and primitives of datasets/scene.h, where the rig
// stands (world_from_cloud) and the poses of the calibration board, read
// and written as YAML, and the geometric sanity check of a scene.
//
// Two kinds of checks. LoadSceneConfig rejects a file with a missing,
// wrong-typed, out-of-range or unknown field, an unknown material name or a
// non-unit axis by an InputError naming the file, the key path
// (`spheres[3].radius_m`), what was expected and the line. Then
// ValidateSceneGeometry looks for geometry that cannot exist or would
// mislead the simulation (a ball sunk into a wall, overlapping boxes, a
// camera inside a box or behind a wall); LoadSceneConfig turns its findings,
// all of them, into one InputError, so such a scene is reported, never
// rendered.
//
// Conventions the check relies on (all in the world frame, metres):
// - A rectangle is one-sided: its front is the side its normal
//   n = u_axis x v_axis points to. Walls, floor and ceiling face into the
//   room; no sensor may see a rectangle's back, and nothing may sit behind
//   one it touches.
// - Solids (boxes, spheres, cylinders) may touch (a ball on its wall, a box
//   on the table) but not interpenetrate by more than the contact tolerance
//   (1 mm). A ball of radius r touches its supporting surface when its
//   centre is at distance r from it; it is accepted when that distance is
//   >= r - 1 mm, and every ball must touch some surface (within 1 mm).
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "calib/camera/target.h"
#include "calib/core/rigid.h"
#include "datasets/rig_config.h"
#include "datasets/scene.h"

namespace mmcal {

// Seeded board poses a person would hold in front of the rig, made by
// MakeHeldBoardPoses (datasets/board_poses.h): count poses whose board
// centres lie min_distance_m to max_distance_m from the left camera (one
// stratum of that range a pose, moved nearer when a far board does not fit
// in the room) and are spread over a grid of image cells (the outer cells'
// boards pushed against the image border, for the lens distortion); each
// board is tilted up to max_tilt_deg from the line of sight (in both
// cameras) and rolled by up to max_roll_deg about its normal; a pose is
// kept only when its printed area lies at least margin_px inside both
// images and meets nothing of the room (ValidateBoardPoses).
struct BoardPoseGenerator {
  int count = 25;
  double min_distance_m = 0.6;
  double max_distance_m = 2.0;
  double max_tilt_deg = 40.0;
  double max_roll_deg = 20.0;
  double margin_px = 4.0;
  uint64_t seed = 1;
  // count >= 1, 0 < min_distance_m <= max_distance_m, max_tilt_deg in
  // [0, 80], max_roll_deg in [0, 180], margin_px in [0, 100].
  bool Check(std::string* why = nullptr) const;
};

// Where the calibration board is shown: either explicit world_from_board
// poses or a generator; `target_path` is the target file
// (calib/camera/target.h) the board is printed from. The board captures for the
// stereo calibration are a session of their own (the rig in place, the board
// held in front of it, rendered alone on a plain background by
// board_renderer.h), so the poses are given in the world frame but not checked
// against the scene's solids; ValidateBoardPoses does that for a renderer that
// composes them. The generator's poses are inside the room all the same
// (a person holds the board there); explicit poses are taken as given.
struct BoardPoses {
  std::string
      target_path;  // as resolved when loaded (absolute or cwd-relative)
  TargetSpec target;
  std::vector<Rigid3d> world_from_board;  // explicit poses, or empty
  std::optional<BoardPoseGenerator> generator;
};

struct SceneConfig {
  Scene scene;
  // p_in_world = world_from_cloud * p_in_cloud: where the rig's cloud
  // (= servo) frame stands in the room.
  Rigid3d world_from_cloud;
  // Absent when the file has no `boards` block.
  std::optional<BoardPoses> boards;
};

// Reads a scene file and checks its geometry with the sensors it knows of
// (the servo axis origin at world_from_cloud). The overload with a rig also
// checks the rig's cameras and scanner (SensorCentresInWorld). Throws
// InputError for any field problem (see above) and, listing every finding,
// when ValidateSceneGeometry finds any. Board poses are not checked against
// the scene (see BoardPoses).
SceneConfig LoadSceneConfig(const std::string& path);
SceneConfig LoadSceneConfig(const std::string& path, const RigConfig& rig);
// LoadSceneConfig(path).scene.
Scene LoadScene(const std::string& path);

// Writes `config` in the format LoadSceneConfig reads (atomically, 17
// significant digits); the board target is written relative to the new
// file's directory. Throws InputError when the file cannot be written;
// CHECK-fails on a scene whose material names are empty or not unique or
// whose primitives name a material that does not exist.
void SaveScene(const SceneConfig& config, const std::string& path);

struct SceneGeometryOptions {
  // Solids may interpenetrate by this much (and a ball may float this far
  // off its surface) before it is a finding.
  double contact_tolerance_m = 1e-3;
  // Names of the sensor positions in messages, parallel to them; "sensor i"
  // where missing.
  std::vector<std::string> sensor_names;
  // Name of a primitive in messages; "spheres[3]" etc. when empty.
  std::function<std::string(PrimitiveKind, int)> primitive_name;
};

// Every geometric problem of `scene`, one human-readable sentence each
// (empty when the scene is sound):
// - bad values: a material index out of range, a non-positive or non-finite
//   size, an axis that is not unit or (rectangles) not orthogonal;
// - a sphere sunk into a rectangle, box, cylinder or another sphere by more
//   than the tolerance (its centre closer to the surface than r - tol), its
//   centre inside a box or cylinder, or behind a rectangle it touches; a
//   sphere that touches no surface (all farther than r + tol);
// - two boxes, a box and a rectangle, or a cylinder and a box, rectangle or
//   cylinder that interpenetrate by more than the tolerance (boxes and
//   rectangles exactly by separating axes; cylinders by points sampled on
//   their surface, 1 cm apart or finer);
// - a solid whose centre is outside the room (it sees a rectangle's back);
// - a sensor inside a box, sphere or cylinder, or outside the room: some
//   ray from it (256 directions) meets a rectangle's back first.
std::vector<std::string> ValidateSceneGeometry(
    const Scene& scene,
    const std::vector<Eigen::Vector3d>& sensor_positions_in_world,
    const SceneGeometryOptions& options = SceneGeometryOptions());

// Problems of board poses in `scene`, one sentence each ("board pose 3 ...
// passes 12.0 mm through rectangles[2]"): the board's printed area (the
// corner grid plus the white margin board_renderer prints, two squares of a
// chessboard or one tag pitch of an AprilGrid) meeting a rectangle, box,
// sphere or cylinder deeper than the tolerance, or its centre outside the
// room. The generator (BoardPoseGenerator) keeps only poses without
// findings; the loader does not check explicit poses, as the board captures
// are a session of their own (see BoardPoses).
std::vector<std::string> ValidateBoardPoses(
    const Scene& scene, const TargetSpec& target,
    const std::vector<Rigid3d>& world_from_board,
    const SceneGeometryOptions& options = SceneGeometryOptions());

// The board poses of `config` in the world: the explicit list, or the
// generator's poses in front of the rig's left camera (world_from_left =
// world_from_cloud * Inverse(left_from_cloud)), inside config.scene. Empty
// without boards. Throws InputError when the generator cannot place a pose
// (MakeHeldBoardPoses).
std::vector<Rigid3d> BoardPosesInWorld(const SceneConfig& config,
                                       const RigConfig& rig);

}  // namespace mmcal
