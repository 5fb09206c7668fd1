// The on-disk dataset: one directory layout for real and synthetic
// captures (docs/dataset-format.md, "Directory layout"), its index file
// dataset.yaml, and the tape-measured ball distances.
//
//   DIR/dataset.yaml                      format, version, what is present,
//                                         the scene and rig files used, seed
//   DIR/target.yaml                       the board target
//   (calib/camera/target.h) DIR/boards/left/board_000.png ...
//   stereo-calibration pairs, paired by DIR/boards/right/board_000.png ...
//   index DIR/scene/left.png, scene/right.png   the scene pair
//   DIR/lidar/sweep.sweep                 the sweep (calib/lidar/sweep.h)
//   DIR/ball_distances.yaml               tape-measured ball distances
//   DIR/reference/reference.ply           optional reference cloud
//                                         (datasets/reference_cloud.h)
//   DIR/truth.yaml                        synthetic only (datasets/truth.h)
//
// The file names are fixed; dataset.yaml says which parts are present
// (and how many board pairs), and ReadDatasetLayout checks that each
// declared file exists, naming the missing one and what it should hold.
// Readers throw InputError (file, field, expected); writers are atomic.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "calib/spheres/ball_tape.h"

namespace mmcal {

inline constexpr char kDatasetFormat[] = "mmcal-dataset";
// Version 2 adds the optional `provenance` block of an imported capture
// (DatasetProvenance); a dataset without one is written as version 1, so
// that an older mmcal still reads it. The reader accepts both.
inline constexpr int kDatasetFormatVersion = 2;
inline constexpr int kDatasetFormatVersionWithoutProvenance = 1;
inline constexpr char kBallDistancesFormat[] = "mmcal-ball-distances";
inline constexpr int kBallDistancesFormatVersion = 1;

// The layout's relative paths.
inline constexpr char kDatasetFile[] = "dataset.yaml";
inline constexpr char kDatasetTargetFile[] = "target.yaml";
inline constexpr char kDatasetBoardsLeftDir[] = "boards/left";
inline constexpr char kDatasetBoardsRightDir[] = "boards/right";
inline constexpr char kDatasetSceneLeftImage[] = "scene/left.png";
inline constexpr char kDatasetSceneRightImage[] = "scene/right.png";
inline constexpr char kDatasetSweepFile[] = "lidar/sweep.sweep";
inline constexpr char kDatasetBallDistancesFile[] = "ball_distances.yaml";
inline constexpr char kDatasetReferenceCloudFile[] = "reference/reference.ply";
inline constexpr char kDatasetTruthFile[] = "truth.yaml";

// "board_007.png": the file name of board pair `index` (both sides).
std::string BoardImageName(int index);

// One bag an imported capture was read from.
struct ProvenanceBag {
  std::string path;    // as given to `mmcal import`
  std::string format;  // "ros1", "mcap", "rosbag2-sqlite3" (BagFormatName)
  uint64_t bytes = 0;  // its size (a rosbag2 directory: its files')
};

// Where an imported capture came from (`mmcal import`, pipeline/bag_import.h;
// docs/dataset-format.md, "Provenance"): the bags, the topic of each role,
// how times and servo angles were read, the time windows and what was
// counted. Recorded for the reader; the chain does not use it.
struct DatasetProvenance {
  std::string tool;  // "mmcal import 0.1.0"
  std::vector<ProvenanceBag> bags;
  // Receive time of the bags' first message, ns since the epoch: the
  // windows are seconds after it.
  int64_t bags_start_ns = 0;
  // The sweep file's timestamps are seconds after this, ns since the epoch.
  int64_t sweep_time_origin_ns = 0;
  std::string time_source;  // "header" (the message stamp) or "receive"
  // role ("scan", "servo", "left", ...) -> topic
  std::map<std::string, std::string> topics;
  // The servo's reading and conversion: joint, sign, zero, units,
  // counts_per_turn, stamp_offset_s, as text.
  std::map<std::string, std::string> servo;
  // name ("boards", "scene", "sweep") -> [start, end], seconds after
  // bags_start_ns.
  std::map<std::string, std::pair<double, double>> windows_s;
  // The scene pair's time, seconds after bags_start_ns.
  double scene_time_s = 0.0;
  // What the import counted ("scans_read", "scans_kept", ...), >= 0.
  std::map<std::string, int64_t> counts;
};

// dataset.yaml: what the directory holds and where it came from.
struct DatasetInfo {
  bool synthetic = false;  // made by `mmcal simulate` (then truth is present)
  uint64_t seed = 0;       // synthetic: the simulation seed
  // Synthetic: the scene and rig files used, as given to the simulator, and
  // the FNV-1a 64 hash of their bytes ("fnv1a64:0123456789abcdef"). Empty
  // for a real capture (optional fields).
  std::string scene_file, scene_hash;
  std::string rig_file, rig_hash;
  // The optional parts. The scene pair, the sweep and the ball distances
  // are always required; board pairs may be 0 (target.yaml is then not
  // needed either).
  int board_pairs = 0;
  bool reference_cloud = false;
  bool truth = false;
  // An imported capture's origin (format version 2); absent otherwise.
  std::optional<DatasetProvenance> provenance;
};

// The YAML text of dataset.yaml (format, format_version, synthetic, seed,
// sources, contents, provenance): format version 2 with a provenance block,
// 1 without.
std::string SerializeDatasetInfo(const DatasetInfo& info);
// Parses dataset.yaml (format version 1 or 2; provenance only in 2);
// InputError (file, field, expected) for a missing or unknown field, another
// format or version, or a negative board count or count.
DatasetInfo ReadDatasetInfo(const std::string& path);

// A dataset directory's files as absolute-or-as-given paths (dir joined
// with the layout's names). Absent optional parts are empty strings.
struct Dataset {
  std::string dir;
  DatasetInfo info;
  std::string dataset_file;
  std::string target_file;  // empty when there are no board pairs
  std::vector<std::string> board_left_images, board_right_images;
  std::string scene_left_image, scene_right_image;
  std::string sweep_file;
  std::string ball_distances_file;
  std::string reference_cloud_file;  // empty when absent
  std::string truth_file;            // empty when absent
};

// Reads DIR/dataset.yaml and checks that every required part and every
// optional part it declares is a regular file. A missing one throws an
// InputError naming the file, the part (the field: `scene_pair`,
// `lidar_sweep`, `ball_distances`, or the dataset.yaml field that declares
// it, `contents.board_pairs`, `contents.reference_cloud`, `contents.truth`)
// and what it should be:
//   DIR/lidar/sweep.sweep: field 'lidar_sweep': expected the lidar sweep
//   (a .sweep file, ...), got no such file
// Only presence is checked here; each file's reader validates its contents.
Dataset ReadDatasetLayout(const std::string& dir);

// ball_distances.yaml holds a BallTape (calib/spheres/ball_tape.h).
// The YAML text; CHECK-fails on a measurement the reader would refuse.
std::string SerializeBallDistances(const BallTape& d);
// The most balls a ball_distances.yaml may number: a room corner holds a
// few dozen at most, and the matching's tables grow with num_balls^2.
inline constexpr int kMaxTapeBalls = 1000;
// Parses ball_distances.yaml. Throws InputError naming the file and the
// field (`distances[3].ids`, `distances[3].distance_m`) for another format
// or version, a num_balls outside [1, kMaxTapeBalls], an id that is not an
// integer in [0, num_balls) (a distance naming a ball that does not exist), the
// same ball twice, a pair measured twice, a distance or sigma that is negative,
// zero, NaN or infinite, or an unknown field.
BallTape ReadBallDistances(const std::string& path);
void WriteBallDistances(const std::string& path, const BallTape& d);

// "fnv1a64:<16 hex digits>" of a file's bytes; InputError when unreadable.
std::string FileHashFnv1a64(const std::string& path);

// Writing a whole dataset all or nothing (mmcal simulate, mmcal import):
// everything goes into a staging directory beside the output, which is then
// renamed into place. An existing output is replaced only when it is empty
// or holds a dataset (a dataset.yaml).
//
// Throws InputError naming `out` unless it is absent, an empty directory or
// a dataset directory: checked before any work.
void RequireDatasetOutputDirectory(const std::string& out);
// `<out>.tmp.<pid>`, emptied and created (with out's parents).
std::string MakeDatasetStagingDirectory(const std::string& out);
// Renames `staging` to `out`, replacing an empty directory or a dataset (the
// old one is moved aside, then deleted). Throws InputError when it cannot.
void MoveDatasetIntoPlace(const std::string& staging, const std::string& out);

}  // namespace mmcal
