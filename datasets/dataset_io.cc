// dataset.yaml, the directory layout check and ball_distances.yaml
// (dataset_io.h, docs/dataset-format.md "Directory layout").
#include "datasets/dataset_io.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <utility>

#include <glog/logging.h>
#include <yaml-cpp/yaml.h>

#include "calib/core/atomic_file.h"
#include "calib/core/input_error.h"
#include "calib/core/io_counters.h"
#include "calib/core/text.h"
#include "calib/io/yaml_util.h"

namespace mmcal {
namespace {

namespace fs = std::filesystem;

// Checks the `format` and `format_version` fields of a document.
void CheckFormat(const YamlMapReader& doc, const std::string& format,
                 int version) {
  const std::string format_expected = "'" + format + "'";
  const std::string got = doc.Get<std::string>("format", format_expected);
  if (got != format) doc.Fail("format", format_expected, "'" + got + "'");
  const std::string version_expected =
      "format version " + StreamText(version, 17);
  if (doc.Get<int>("format_version", version_expected) != version) {
    doc.Fail("format_version", version_expected,
             doc.Node("format_version").Scalar());
  }
}

std::string Join(const std::string& dir, const std::string& relative) {
  return (fs::path(dir) / relative).string();
}

// Throws unless `path` is a regular file: the message names the file, the
// dataset.yaml field that declares it and what it should be.
void RequireFile(const std::string& path, const std::string& field,
                 const std::string& what) {
  std::error_code ec;
  const fs::file_status status = fs::status(path, ec);
  if (status.type() == fs::file_type::not_found) {
    throw InputError(path, field, what, "no such file");
  }
  if (ec) {  // a symlink loop, a name too long: the system's reason
    throw InputError(path, field, what, ec.message());
  }
  if (!fs::is_regular_file(status)) {
    throw InputError(path, field, what, "not a regular file");
  }
}

}  // namespace

std::string BoardImageName(int index) {
  char name[32];
  std::snprintf(name, sizeof(name), "board_%03d.png", index);
  return name;
}

std::string FileHashFnv1a64(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path + ": cannot open file to hash");
  uint64_t h = 0xcbf29ce484222325ULL;
  char buffer[65536];
  while (in) {
    in.read(buffer, sizeof(buffer));
    for (std::streamsize i = 0; i < in.gcount(); ++i) {
      h ^= static_cast<unsigned char>(buffer[i]);
      h *= 0x100000001b3ULL;
    }
  }
  if (in.bad()) throw InputError(path + ": cannot read file to hash");
  char text[32];
  std::snprintf(text, sizeof(text), "fnv1a64:%016llx",
                static_cast<unsigned long long>(h));
  return text;
}

std::string SerializeDatasetInfo(const DatasetInfo& info) {
  CHECK_GE(info.board_pairs, 0);
  YAML::Emitter out;
  out << YAML::BeginMap;
  out << YAML::Key << "format" << YAML::Value << kDatasetFormat;
  out << YAML::Key << "format_version" << YAML::Value << kDatasetFormatVersion;
  out << YAML::Key << "synthetic" << YAML::Value << info.synthetic;
  if (info.synthetic) out << YAML::Key << "seed" << YAML::Value << info.seed;
  const bool sources = !info.scene_file.empty() || !info.rig_file.empty();
  if (sources) {
    out << YAML::Key << "sources" << YAML::Value << YAML::BeginMap;
    for (const auto& [key, value] : {std::pair<const char*, const std::string*>{
                                         "scene_file", &info.scene_file},
                                     {"scene_hash", &info.scene_hash},
                                     {"rig_file", &info.rig_file},
                                     {"rig_hash", &info.rig_hash}}) {
      if (!value->empty()) out << YAML::Key << key << YAML::Value << *value;
    }
    out << YAML::EndMap;
  }
  out << YAML::Key << "contents" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "board_pairs" << YAML::Value << info.board_pairs;
  out << YAML::Key << "reference_cloud" << YAML::Value << info.reference_cloud;
  out << YAML::Key << "truth" << YAML::Value << info.truth;
  out << YAML::EndMap;
  out << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

DatasetInfo ReadDatasetInfo(const std::string& path) {
  const YAML::Node root = LoadYamlFile(path, "dataset file");
  const YamlMapReader doc(path, root, "",
                          "a map of dataset fields (format, format_version, "
                          "synthetic, contents)");
  doc.RejectUnknownKeys(
      {"format", "format_version", "synthetic", "seed", "sources", "contents"});
  CheckFormat(doc, kDatasetFormat, kDatasetFormatVersion);
  DatasetInfo info;
  info.synthetic = doc.Get<bool>("synthetic", "true or false");
  if (doc.Has("seed")) {
    info.seed = doc.Get<uint64_t>("seed", "a non-negative integer seed");
  }
  if (doc.Has("sources")) {
    const YamlMapReader sources = doc.Map("sources", "a map of source files");
    sources.RejectUnknownKeys(
        {"scene_file", "scene_hash", "rig_file", "rig_hash"});
    info.scene_file = sources.GetOr<std::string>("scene_file", "", "a path");
    info.scene_hash = sources.GetOr<std::string>("scene_hash", "", "a hash");
    info.rig_file = sources.GetOr<std::string>("rig_file", "", "a path");
    info.rig_hash = sources.GetOr<std::string>("rig_hash", "", "a hash");
  }
  const YamlMapReader contents =
      doc.Map("contents", "a map with board_pairs, reference_cloud and truth");
  contents.RejectUnknownKeys({"board_pairs", "reference_cloud", "truth"});
  const std::string pairs_expected =
      "a non-negative integer number of board image pairs";
  info.board_pairs = contents.Get<int>("board_pairs", pairs_expected);
  if (info.board_pairs < 0) {
    contents.Fail("board_pairs", pairs_expected,
                  StreamText(info.board_pairs, 17));
  }
  info.reference_cloud = contents.Get<bool>("reference_cloud", "true or false");
  info.truth = contents.Get<bool>("truth", "true or false");
  return info;
}

Dataset ReadDatasetLayout(const std::string& dir) {
  Count(&GlobalIoCounters().dataset_layout_reads);
  std::error_code ec;
  if (!fs::is_directory(fs::status(dir, ec))) {
    throw InputError(dir + ": not a dataset directory (no such directory)");
  }
  Dataset d;
  d.dir = dir;
  d.dataset_file = Join(dir, kDatasetFile);
  RequireFile(d.dataset_file, "dataset.yaml",
              "the dataset index (format: mmcal-dataset; "
              "docs/dataset-format.md, \"Directory layout\")");
  d.info = ReadDatasetInfo(d.dataset_file);

  if (d.info.board_pairs > 0) {
    d.target_file = Join(dir, kDatasetTargetFile);
    RequireFile(d.target_file, "contents.board_pairs",
                "the board target of the " +
                    StreamText(d.info.board_pairs, 17) +
                    " board pairs (a target file, docs/targets.md)");
  }
  for (int i = 0; i < d.info.board_pairs; ++i) {
    const std::string name = BoardImageName(i);
    for (const bool left : {true, false}) {
      const std::string path = Join(
          dir,
          std::string(left ? kDatasetBoardsLeftDir : kDatasetBoardsRightDir) +
              "/" + name);
      RequireFile(path, "contents.board_pairs",
                  std::string("the ") + (left ? "left" : "right") +
                      " image of board pair " + StreamText(i, 17) + " (of " +
                      StreamText(d.info.board_pairs, 17) + " declared)");
      (left ? d.board_left_images : d.board_right_images).push_back(path);
    }
  }
  d.scene_left_image = Join(dir, kDatasetSceneLeftImage);
  RequireFile(d.scene_left_image, "scene_pair",
              "the left camera's image of the scene");
  d.scene_right_image = Join(dir, kDatasetSceneRightImage);
  RequireFile(d.scene_right_image, "scene_pair",
              "the right camera's image of the scene");
  d.sweep_file = Join(dir, kDatasetSweepFile);
  RequireFile(d.sweep_file, "lidar_sweep",
              "the lidar sweep (a .sweep file, docs/dataset-format.md "
              "\"Lidar sweep\")");
  d.ball_distances_file = Join(dir, kDatasetBallDistancesFile);
  RequireFile(d.ball_distances_file, "ball_distances",
              "the tape-measured ball distances (format: "
              "mmcal-ball-distances)");
  if (d.info.reference_cloud) {
    d.reference_cloud_file = Join(dir, kDatasetReferenceCloudFile);
    RequireFile(d.reference_cloud_file, "contents.reference_cloud",
                "the reference cloud (binary little-endian PLY: x y z float, "
                "red green blue uchar)");
  }
  if (d.info.truth) {
    d.truth_file = Join(dir, kDatasetTruthFile);
    RequireFile(d.truth_file, "contents.truth",
                "the true parameters of the synthetic dataset (format: "
                "mmcal-truth)");
  }
  return d;
}

namespace {

// The reason a measurement is refused, or "" when it is fine.
std::string BallDistanceProblem(const TapeDistance& m, int num_balls) {
  if (m.ball_i < 0 || m.ball_i >= num_balls || m.ball_j < 0 ||
      m.ball_j >= num_balls) {
    return "ids out of range";
  }
  if (m.ball_i == m.ball_j) return "one ball twice";
  if (!std::isfinite(m.distance_m) || !(m.distance_m > 0)) return "distance";
  if (!std::isfinite(m.sigma_m) || !(m.sigma_m > 0)) return "sigma";
  return "";
}

}  // namespace

std::string SerializeBallDistances(const BallTape& d) {
  CHECK_GE(d.num_balls, 1);
  YAML::Emitter out;
  out.SetDoublePrecision(17);
  out << YAML::BeginMap;
  out << YAML::Key << "format" << YAML::Value << kBallDistancesFormat;
  out << YAML::Key << "format_version" << YAML::Value
      << kBallDistancesFormatVersion;
  out << YAML::Key << "num_balls" << YAML::Value << d.num_balls;
  out << YAML::Key << "distances" << YAML::Value << YAML::BeginSeq;
  std::set<std::pair<int, int>> seen;
  for (const TapeDistance& m : d.distances) {
    const std::string problem = BallDistanceProblem(m, d.num_balls);
    CHECK(problem.empty()) << problem << " in ball distance " << m.ball_i << "-"
                           << m.ball_j;
    CHECK(seen.insert(std::minmax(m.ball_i, m.ball_j)).second)
        << "pair measured twice";
    out << YAML::Flow << YAML::BeginMap;
    out << YAML::Key << "ids" << YAML::Value << YAML::Flow << YAML::BeginSeq
        << m.ball_i << m.ball_j << YAML::EndSeq;
    out << YAML::Key << "distance_m" << YAML::Value << m.distance_m;
    out << YAML::Key << "sigma_m" << YAML::Value << m.sigma_m;
    out << YAML::EndMap;
  }
  out << YAML::EndSeq << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

BallTape ReadBallDistances(const std::string& path) {
  const YAML::Node root = LoadYamlFile(path, "ball distance file");
  const YamlMapReader doc(path, root, "",
                          "a map with format, format_version, num_balls and "
                          "distances");
  doc.RejectUnknownKeys({"format", "format_version", "num_balls", "distances"});
  CheckFormat(doc, kBallDistancesFormat, kBallDistancesFormatVersion);
  BallTape d;
  const std::string balls_expected = "an integer number of balls in [1, " +
                                     StreamText(kMaxTapeBalls, 17) +
                                     "] (ids 0 .. num_balls - 1)";
  d.num_balls = doc.Get<int>("num_balls", balls_expected);
  if (d.num_balls < 1 || d.num_balls > kMaxTapeBalls) {
    doc.Fail("num_balls", balls_expected, StreamText(d.num_balls, 17));
  }
  const std::string id_expected =
      "two different ball ids in [0, " + StreamText(d.num_balls, 17) +
      ") (num_balls: " + StreamText(d.num_balls, 17) + ")";
  std::set<std::pair<int, int>> seen;
  for (const YamlMapReader& item :
       doc.MapList("distances", /*required=*/true,
                   "a list of measurements {ids, distance_m, sigma_m}",
                   "a measurement map {ids: [a, b], distance_m, sigma_m}")) {
    item.RejectUnknownKeys({"ids", "distance_m", "sigma_m"});
    TapeDistance m;
    const YAML::Node ids = item.Sequence("ids", id_expected);
    if (ids.size() != 2) {
      item.Fail("ids", id_expected, StreamText(ids.size(), 17) + " values");
    }
    int values[2];
    for (int k = 0; k < 2; ++k) {
      const YAML::Node v = ids[k];
      if (!v.IsScalar()) item.Fail("ids", id_expected, YamlDescribe(v));
      try {
        values[k] = v.as<int>();
      } catch (const YAML::Exception&) {
        item.Fail("ids", id_expected, "'" + v.Scalar() + "'");
      }
      if (values[k] < 0 || values[k] >= d.num_balls) {
        item.Fail(
            "ids", id_expected,
            "ball " + StreamText(values[k], 17) + ", which does not exist");
      }
    }
    if (values[0] == values[1]) {
      item.Fail("ids", id_expected,
                "ball " + StreamText(values[0], 17) + " twice");
    }
    m.ball_i = values[0];
    m.ball_j = values[1];
    if (!seen.insert(std::minmax(m.ball_i, m.ball_j)).second) {
      item.Fail("ids", "each pair of balls measured once",
                "balls " + StreamText(m.ball_i, 17) + " and " +
                    StreamText(m.ball_j, 17) + " again");
    }
    const std::string distance_expected =
        "a positive, finite distance in metres between the ball centres";
    m.distance_m = item.Get<double>("distance_m", distance_expected);
    if (!(m.distance_m > 0)) {
      item.Fail("distance_m", distance_expected,
                "'" + item.Node("distance_m").Scalar() + "'");
    }
    const std::string sigma_expected =
        "a positive, finite standard deviation in metres";
    m.sigma_m = item.Get<double>("sigma_m", sigma_expected);
    if (!(m.sigma_m > 0)) {
      item.Fail("sigma_m", sigma_expected,
                "'" + item.Node("sigma_m").Scalar() + "'");
    }
    d.distances.push_back(m);
  }
  return d;
}

void WriteBallDistances(const std::string& path, const BallTape& d) {
  WriteFileAtomically(path, SerializeBallDistances(d));
}

}  // namespace mmcal
