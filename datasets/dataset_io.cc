// dataset.yaml, the directory layout check and ball_distances.yaml
// (dataset_io.h, docs/dataset-format.md "Directory layout").
#include "datasets/dataset_io.h"

#include <unistd.h>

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

// Checks the `format` and `format_version` fields of a document; returns
// the version, one of min_version .. version.
int CheckFormat(const YamlMapReader& doc, const std::string& format,
                int version, int min_version = -1) {
  if (min_version < 0) min_version = version;
  const std::string format_expected = "'" + format + "'";
  const std::string got = doc.Get<std::string>("format", format_expected);
  if (got != format) doc.Fail("format", format_expected, "'" + got + "'");
  std::string version_expected = "format version " + StreamText(version, 17);
  if (min_version != version) {
    version_expected = "format version " + StreamText(min_version, 17) +
                       " to " + StreamText(version, 17);
  }
  const int found = doc.Get<int>("format_version", version_expected);
  if (found < min_version || found > version) {
    doc.Fail("format_version", version_expected,
             doc.Node("format_version").Scalar());
  }
  return found;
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

// provenance: (dataset.yaml, format version 2).
void EmitProvenance(YAML::Emitter& out, const DatasetProvenance& p) {
  out << YAML::Key << "provenance" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "tool" << YAML::Value << p.tool;
  out << YAML::Key << "bags" << YAML::Value << YAML::BeginSeq;
  for (const ProvenanceBag& bag : p.bags) {
    out << YAML::Flow << YAML::BeginMap;
    out << YAML::Key << "path" << YAML::Value << bag.path;
    out << YAML::Key << "format" << YAML::Value << bag.format;
    out << YAML::Key << "bytes" << YAML::Value << bag.bytes;
    out << YAML::EndMap;
  }
  out << YAML::EndSeq;
  out << YAML::Key << "bags_start_ns" << YAML::Value << p.bags_start_ns;
  out << YAML::Key << "sweep_time_origin_ns" << YAML::Value
      << p.sweep_time_origin_ns;
  out << YAML::Key << "time_source" << YAML::Value << p.time_source;
  out << YAML::Key << "topics" << YAML::Value << YAML::BeginMap;
  for (const auto& [role, topic] : p.topics) {
    out << YAML::Key << role << YAML::Value << topic;
  }
  out << YAML::EndMap;
  out << YAML::Key << "servo" << YAML::Value << YAML::BeginMap;
  for (const auto& [key, value] : p.servo) {
    out << YAML::Key << key << YAML::Value << value;
  }
  out << YAML::EndMap;
  out << YAML::Key << "windows_s" << YAML::Value << YAML::BeginMap;
  for (const auto& [name, window] : p.windows_s) {
    out << YAML::Key << name << YAML::Value << YAML::Flow << YAML::BeginSeq
        << window.first << window.second << YAML::EndSeq;
  }
  out << YAML::EndMap;
  out << YAML::Key << "scene_time_s" << YAML::Value << p.scene_time_s;
  out << YAML::Key << "counts" << YAML::Value << YAML::BeginMap;
  for (const auto& [name, count] : p.counts) {
    CHECK_GE(count, 0) << name;
    out << YAML::Key << name << YAML::Value << count;
  }
  out << YAML::EndMap;
  out << YAML::EndMap;
}

// Every key of `map` with its scalar value read by `read`.
template <typename Read>
void ForEachScalar(const YamlMapReader& map, const std::string& expected,
                   Read read) {
  for (const auto& item : map.node()) {
    const std::string key = item.first.as<std::string>();
    if (!item.second.IsScalar()) {
      map.Fail(key, expected, YamlDescribe(item.second));
    }
    read(key);
  }
}

DatasetProvenance ReadProvenance(const YamlMapReader& doc) {
  doc.RejectUnknownKeys({"tool", "bags", "bags_start_ns",
                         "sweep_time_origin_ns", "time_source", "topics",
                         "servo", "windows_s", "scene_time_s", "counts"});
  DatasetProvenance p;
  p.tool = doc.Get<std::string>("tool", "the program that made the dataset");
  for (const YamlMapReader& bag :
       doc.MapList("bags", /*required=*/true, "a list of the bags read",
                   "a map {path, format, bytes}")) {
    bag.RejectUnknownKeys({"path", "format", "bytes"});
    ProvenanceBag b;
    b.path = bag.Get<std::string>("path", "the bag's path");
    b.format = bag.Get<std::string>("format", "the bag's format");
    b.bytes = bag.Get<uint64_t>("bytes", "the bag's size in bytes");
    p.bags.push_back(b);
  }
  p.bags_start_ns = doc.Get<int64_t>(
      "bags_start_ns", "the bags' first receive time, ns since the epoch");
  p.sweep_time_origin_ns = doc.Get<int64_t>(
      "sweep_time_origin_ns",
      "the time the sweep's timestamps count from, ns since the epoch");
  p.time_source = doc.Get<std::string>("time_source", "'header' or 'receive'");
  if (p.time_source != "header" && p.time_source != "receive") {
    doc.Fail("time_source", "'header' or 'receive'", "'" + p.time_source + "'");
  }
  const YamlMapReader topics = doc.Map("topics", "a map of role: topic");
  ForEachScalar(topics, "a topic name", [&](const std::string& role) {
    p.topics[role] = topics.Get<std::string>(role, "a topic name");
  });
  const YamlMapReader servo = doc.Map("servo", "a map of the servo settings");
  ForEachScalar(servo, "a value", [&](const std::string& key) {
    p.servo[key] = servo.Get<std::string>(key, "a value");
  });
  const YamlMapReader windows =
      doc.Map("windows_s", "a map of name: [start_s, end_s]");
  for (const auto& item : windows.node()) {
    const std::string name = item.first.as<std::string>();
    const std::vector<double> w = windows.GetDoubles(
        name, 2, 2, "[start_s, end_s], seconds after bags_start_ns");
    p.windows_s[name] = {w[0], w[1]};
  }
  p.scene_time_s = doc.Get<double>(
      "scene_time_s", "the scene pair's time, seconds after bags_start_ns");
  const YamlMapReader counts = doc.Map("counts", "a map of name: count");
  const std::string count_expected = "a non-negative integer count";
  ForEachScalar(counts, count_expected, [&](const std::string& name) {
    const int64_t n = counts.Get<int64_t>(name, count_expected);
    if (n < 0) counts.Fail(name, count_expected, StreamText(n, 17));
    p.counts[name] = n;
  });
  return p;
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
  out << YAML::Key << "format_version" << YAML::Value
      << (info.provenance ? kDatasetFormatVersion
                          : kDatasetFormatVersionWithoutProvenance);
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
  if (info.provenance) EmitProvenance(out, *info.provenance);
  out << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

DatasetInfo ReadDatasetInfo(const std::string& path) {
  const YAML::Node root = LoadYamlFile(path, "dataset file");
  const YamlMapReader doc(path, root, "",
                          "a map of dataset fields (format, format_version, "
                          "synthetic, contents)");
  const int version = CheckFormat(doc, kDatasetFormat, kDatasetFormatVersion,
                                  kDatasetFormatVersionWithoutProvenance);
  if (version >= 2) {
    doc.RejectUnknownKeys({"format", "format_version", "synthetic", "seed",
                           "sources", "contents", "provenance"});
  } else {
    doc.RejectUnknownKeys({"format", "format_version", "synthetic", "seed",
                           "sources", "contents"});
  }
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
  if (doc.Has("provenance")) {
    info.provenance = ReadProvenance(doc.Map(
        "provenance", "a map of where the capture came from (mmcal import)"));
  }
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

namespace {

enum class OutState { kAbsent, kEmpty, kDataset };

// What is at `out` now; throws when it may not be replaced.
OutState InspectOutput(const fs::path& out) {
  std::error_code ec;
  const fs::file_status status = fs::status(out, ec);
  if (status.type() == fs::file_type::not_found) return OutState::kAbsent;
  if (ec) {
    throw InputError(out.string() +
                     ": cannot use as output directory: " + ec.message());
  }
  if (!fs::is_directory(status)) {
    throw InputError(out.string() +
                     ": cannot use as output directory: it exists and is not "
                     "a directory");
  }
  if (fs::is_empty(out, ec)) return OutState::kEmpty;
  if (fs::is_regular_file(out / kDatasetFile, ec)) return OutState::kDataset;
  throw InputError(out.string() +
                   ": cannot use as output directory: it holds files and no "
                   "dataset.yaml, so it is not a dataset to replace (choose "
                   "an empty or new directory)");
}

}  // namespace

void RequireDatasetOutputDirectory(const std::string& out) {
  InspectOutput(out);
}

std::string MakeDatasetStagingDirectory(const std::string& out) {
  const fs::path out_path(out);
  if (!out_path.parent_path().empty()) {
    EnsureDirectory(out_path.parent_path().string());
  }
  const std::string staging = out + ".tmp." + std::to_string(::getpid());
  std::error_code ec;
  fs::remove_all(staging, ec);
  EnsureDirectory(staging);
  return staging;
}

void MoveDatasetIntoPlace(const std::string& staging_dir,
                          const std::string& out_dir) {
  const fs::path staging(staging_dir), out(out_dir);
  const OutState state = InspectOutput(out);
  std::error_code ec;
  if (state != OutState::kDataset) {
    // rename(2) replaces an empty directory.
    fs::rename(staging, out, ec);
    if (ec) {
      throw InputError(out.string() +
                       ": cannot move the dataset into place "
                       "from '" +
                       staging.string() + "': " + ec.message());
    }
    return;
  }
  const fs::path old = out.string() + ".old." + std::to_string(::getpid());
  fs::remove_all(old, ec);
  fs::rename(out, old, ec);
  if (ec) {
    throw InputError(out.string() +
                     ": cannot move the previous dataset "
                     "aside: " +
                     ec.message());
  }
  fs::rename(staging, out, ec);
  if (ec) {
    std::error_code back;
    fs::rename(old, out, back);
    throw InputError(out.string() +
                     ": cannot move the dataset into place "
                     "from '" +
                     staging.string() + "': " + ec.message());
  }
  fs::remove_all(old, ec);  // best effort: the new dataset is in place
}

}  // namespace mmcal
