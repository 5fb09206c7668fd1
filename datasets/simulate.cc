// SimulateDataset: the synthetic lab's dataset, step by step, into a
// staging directory that replaces the output at the end (simulate.h).
#include "datasets/simulate.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <random>
#include <sstream>
#include <thread>
#include <vector>

#include <glog/logging.h>
#include <opencv2/imgcodecs.hpp>

#include "calib/camera/target.h"
#include "calib/core/atomic_file.h"
#include "calib/core/input_error.h"
#include "calib/core/parallel.h"
#include "calib/lidar/sweep.h"
#include "datasets/board_poses.h"
#include "datasets/dataset_io.h"
#include "datasets/rig_config.h"
#include "datasets/scene_config.h"
#include "datasets/truth.h"

namespace mmcal {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

// Random streams: each has its own seed derived from the master seed.
enum Stream : uint64_t {
  kBoardStream = 1,
  kSceneStream = 2,
  kLidarStream = 3,
  kReferenceStream = 4,
  kTapeStream = 5,
  kBoardFlexStream = 6,
};

uint64_t StreamSeed(uint64_t seed, Stream stream, uint64_t index = 0) {
  return SplitMix64(SplitMix64(SplitMix64(seed) ^ stream) ^ index);
}

uint32_t StreamSeed32(uint64_t seed, Stream stream, uint64_t index = 0) {
  return static_cast<uint32_t>(StreamSeed(seed, stream, index) >> 32);
}

double Seconds(Clock::time_point since) {
  return std::chrono::duration<double>(Clock::now() - since).count();
}

std::string Megabytes(int64_t bytes) {
  char text[32];
  std::snprintf(text, sizeof(text), "%.1f MB", bytes / 1e6);
  return text;
}

// Encodes and writes one PNG; returns its size in bytes.
int64_t WritePng(const std::string& path, const cv::Mat& image) {
  std::vector<uchar> bytes;
  if (!cv::imencode(".png", image, bytes)) {
    throw InputError(path + ": cannot encode the PNG image");
  }
  WriteFileAtomically(path, std::string(bytes.begin(), bytes.end()));
  return static_cast<int64_t>(bytes.size());
}

int64_t DirectoryBytes(const fs::path& dir) {
  int64_t total = 0;
  for (const auto& entry : fs::recursive_directory_iterator(dir)) {
    if (entry.is_regular_file()) total += entry.file_size();
  }
  return total;
}

// A line per board image a camera is not expected to find (not whole in
// the image, or seen beyond kDetectableViewAngleDeg from the line of
// sight): which image, which camera, why; empty when there is none.
std::string BoardViewWarnings(const TargetSpec* target, const StereoRig& stereo,
                              const std::vector<Rigid3d>& left_from_board) {
  std::string out;
  for (size_t i = 0; i < left_from_board.size(); ++i) {
    for (int side = 0; side < 2; ++side) {
      const std::string problem =
          BoardViewProblem(*target, side ? stereo.right : stereo.left,
                           side ? stereo.right_from_left * left_from_board[i]
                                : left_from_board[i],
                           0.0, kDetectableViewAngleDeg);
      if (problem.empty()) continue;
      out += "\n  " + BoardImageName(static_cast<int>(i)) + ", " +
             (side ? "right" : "left") +
             " camera: the detector may not find the board: " + problem;
    }
  }
  return out;
}

std::string StepLine(int step, const std::string& what, double seconds) {
  char text[64];
  std::snprintf(text, sizeof(text), " in %.2f s", seconds);
  return "[" + std::to_string(step) + "/7] " + what + text;
}

// The left camera's pose of each board view the simulation renders: the
// scene's first max_board_views poses (-1: all), none without a board.
std::vector<Rigid3d> BoardViewsInLeft(const SceneConfig& config,
                                      const RigConfig& rig,
                                      int max_board_views) {
  std::vector<Rigid3d> left_from_board;
  if (!config.boards || max_board_views == 0) return left_from_board;
  const Rigid3d left_from_world =
      rig.left_from_cloud * Inverse(config.world_from_cloud);
  const std::vector<Rigid3d> world_from_board = BoardPosesInWorld(config, rig);
  int n = static_cast<int>(world_from_board.size());
  if (max_board_views >= 0) n = std::min(n, max_board_views);
  for (int i = 0; i < n; ++i) {
    left_from_board.push_back(left_from_world * world_from_board[i]);
  }
  return left_from_board;
}

}  // namespace

bool SimulateOptions::Check(std::string* why) const {
  std::string sub;
  std::ostringstream s;
  if (out_dir.empty()) {
    s << "out_dir must name the dataset directory";
  } else if (scene_path.empty() || rig_path.empty()) {
    s << "scene_path and rig_path must name the scene and rig files";
  } else if (num_threads < 0) {
    s << "num_threads must be >= 0 (got " << num_threads << ")";
  } else if (max_board_views < -1) {
    s << "max_board_views must be >= -1 (got " << max_board_views << ")";
  } else if (!board_render.Check(&sub)) {
    s << "board_render: " << sub;
  } else if (!scene_render.Check(&sub)) {
    s << "scene_render: " << sub;
  } else if (!lidar.Check(&sub)) {
    s << "lidar: " << sub;
  } else if (!reference.Check(&sub)) {
    s << "reference: " << sub;
  } else if (!(ball_distance_sigma_m > 0) ||
             !std::isfinite(ball_distance_sigma_m)) {
    s << "ball_distance_sigma_m must be > 0 (got " << ball_distance_sigma_m
      << ")";
  }
  if (why != nullptr) *why = s.str();
  return s.str().empty();
}

void SimulateDataset(const SimulateOptions& options, SimulateTimings* timings) {
  std::string why;
  CHECK(options.Check(&why)) << why;
  const Clock::time_point start = Clock::now();
  SimulateTimings tm;
  auto report = [&](const std::string& line) {
    if (options.progress) options.progress(line);
  };
  const int threads =
      options.num_threads > 0
          ? options.num_threads
          : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));

  // The output: refuse early (before minutes of work) what may not be
  // replaced.
  fs::path out = fs::path(options.out_dir).lexically_normal();
  if (out.filename().empty()) out = out.parent_path();
  if (out.empty() || out.filename() == "." || out.filename() == "..") {
    throw InputError(options.out_dir +
                     ": cannot use as output directory: expected a named "
                     "directory (not '.' or '..')");
  }
  RequireDatasetOutputDirectory(out.string());

  // Load.
  Clock::time_point t0 = Clock::now();
  const RigConfig rig = LoadRig(options.rig_path);
  const SceneConfig config = LoadSceneConfig(options.scene_path, rig);
  const Scene& scene = config.scene;
  if (scene.spheres.size() < 2) {
    throw InputError(options.scene_path, "spheres",
                     "at least two balls (spheres) for the ball distances",
                     std::to_string(scene.spheres.size()));
  }
  for (size_t i = 1; i < scene.spheres.size(); ++i) {
    if (std::abs(scene.spheres[i].radius_m - scene.spheres[0].radius_m) >
        1e-12) {
      std::ostringstream got;
      got.precision(17);
      got << scene.spheres[i].radius_m;
      std::ostringstream expected;
      expected.precision(17);
      expected << "the radius of spheres[0], " << scene.spheres[0].radius_m
               << " m (every sphere is a ball of one radius)";
      throw InputError(options.scene_path,
                       "spheres[" + std::to_string(i) + "].radius_m",
                       expected.str(), got.str());
    }
  }
  tm.load_s = Seconds(t0);

  const Rigid3d& world_from_cloud = config.world_from_cloud;
  const Rigid3d cloud_from_world = Inverse(world_from_cloud);
  const Rigid3d left_from_world = rig.left_from_cloud * cloud_from_world;
  const Rigid3d right_from_world = rig.stereo.right_from_left * left_from_world;

  const fs::path staging = MakeDatasetStagingDirectory(out.string());
  std::error_code ec;
  auto path_in = [&](const std::string& relative) {
    return (staging / relative).string();
  };

  try {
    // 1. Board pairs.
    t0 = Clock::now();
    const std::vector<Rigid3d> left_from_board =
        BoardViewsInLeft(config, rig, options.max_board_views);
    const int pairs = static_cast<int>(left_from_board.size());
    if (pairs > 0) {
      EnsureDirectory(path_in(kDatasetBoardsLeftDir));
      EnsureDirectory(path_in(kDatasetBoardsRightDir));
    }
    std::vector<int64_t> board_bytes(pairs, 0);
    // Each camera's lens rays once for all its views (lens_rays.h).
    std::vector<LensRays> lenses;
    if (pairs > 0) {
      lenses.push_back(LensRays::WithCornerGrid(rig.stereo.left, threads));
      lenses.push_back(LensRays::WithCornerGrid(rig.stereo.right, threads));
    }
    ParallelFor(pairs, threads, [&](int i) {
      for (int side = 0; side < 2; ++side) {
        BoardRenderOptions o = options.board_render;
        o.seed = StreamSeed32(options.seed, kBoardStream, 2 * i + side);
        o.realism = rig.camera_realism;
        // One print for both cameras of the view (a hand-held board's flex).
        o.print = ViewBoardPrint(rig.board_print,
                                 StreamSeed(options.seed, kBoardFlexStream), i);
        const Rigid3d cam_from_board =
            side == 0 ? left_from_board[i]
                      : rig.stereo.right_from_left * left_from_board[i];
        const cv::Mat image = RenderBoardImage(config.boards->target,
                                               lenses[side], cam_from_board, o);
        board_bytes[i] +=
            WritePng(path_in(std::string(side == 0 ? kDatasetBoardsLeftDir
                                                   : kDatasetBoardsRightDir) +
                             "/" + BoardImageName(i)),
                     image);
      }
    });
    tm.board_pairs = pairs;
    tm.boards_s = Seconds(t0);
    int64_t total_board_bytes = 0;
    for (int64_t b : board_bytes) total_board_bytes += b;
    report(StepLine(1,
                    "board pairs: " + std::to_string(pairs) + " views, " +
                        std::to_string(2 * pairs) + " PNG (" +
                        Megabytes(total_board_bytes) + ")",
                    tm.boards_s) +
           BoardViewWarnings(config.boards ? &config.boards->target : nullptr,
                             rig.stereo, left_from_board));

    // 2. Scene pair.
    t0 = Clock::now();
    EnsureDirectory(path_in("scene"));
    int64_t scene_bytes = 0;
    for (int side = 0; side < 2; ++side) {
      SceneRenderOptions o = options.scene_render;
      o.seed = StreamSeed32(options.seed, kSceneStream, side);
      o.num_threads = threads;
      o.realism = rig.camera_realism;
      const cv::Mat image = RenderSceneImage(
          scene, side == 0 ? rig.stereo.left : rig.stereo.right,
          side == 0 ? left_from_world : right_from_world, o);
      scene_bytes += WritePng(
          path_in(side == 0 ? kDatasetSceneLeftImage : kDatasetSceneRightImage),
          image);
    }
    tm.scene_s = Seconds(t0);
    report(StepLine(2, "scene pair: 2 PNG (" + Megabytes(scene_bytes) + ")",
                    tm.scene_s));

    // 3. Lidar sweep.
    t0 = Clock::now();
    LidarSimOptions lidar = options.lidar;
    lidar.lidar = rig.lidar;
    lidar.servo = rig.servo;
    lidar.seed = StreamSeed(options.seed, kLidarStream);
    lidar.num_threads = threads;
    const Sweep sweep =
        SimulateSweep(scene, world_from_cloud, rig.servo_from_lidar, lidar);
    EnsureDirectory(path_in("lidar"));
    WriteSweep(path_in(kDatasetSweepFile), sweep);
    tm.sweep_beams =
        static_cast<int64_t>(sweep.scans.size()) * sweep.NumBeams();
    tm.sweep_s = Seconds(t0);
    {
      std::ostringstream what;
      what.precision(4);
      what << "lidar sweep: " << sweep.scans.size() << " scans x "
           << sweep.NumBeams() << " beams, "
           << (lidar.sweep_end_rad - lidar.sweep_start_rad) * 180 / M_PI
           << " deg in steps of " << lidar.step_counts << " counts";
      report(StepLine(3, what.str(), tm.sweep_s));
    }

    // 4. Reference cloud.
    t0 = Clock::now();
    if (options.reference_cloud) {
      ReferenceCloudOptions o = options.reference;
      o.seed = StreamSeed(options.seed, kReferenceStream);
      o.num_threads = threads;
      ReferenceCloudStats stats;
      const ReferenceCloud cloud = SimulateReferenceCloud(
          scene, rig.stereo.left, Inverse(left_from_world),
          options.ref_from_cloud * cloud_from_world, o, &stats);
      EnsureDirectory(path_in("reference"));
      WriteReferenceCloud(path_in(kDatasetReferenceCloudFile), cloud);
      tm.reference_points = static_cast<int64_t>(cloud.size());
      tm.reference_s = Seconds(t0);
      report(StepLine(
          4,
          "reference cloud: " + std::to_string(cloud.size()) + " points (" +
              Megabytes(15 * static_cast<int64_t>(cloud.size())) + "), " +
              std::to_string(stats.coarse_cells) +
              " cells, subdivision up to " +
              std::to_string(static_cast<int>(stats.max_subdivision)) + " (" +
              std::to_string(stats.capped_cells) + " capped)",
          tm.reference_s));
    } else {
      report(StepLine(4, "reference cloud: skipped", 0.0));
    }

    // 5. Ball distances: every pair, centre to centre, plus tape noise.
    t0 = Clock::now();
    BallTape tape;
    tape.num_balls = static_cast<int>(scene.spheres.size());
    {
      std::mt19937_64 rng(StreamSeed(options.seed, kTapeStream));
      std::normal_distribution<double> noise(0.0, 1.0);
      for (int a = 0; a < tape.num_balls; ++a) {
        for (int b = a + 1; b < tape.num_balls; ++b) {
          TapeDistance m;
          m.ball_i = a;
          m.ball_j = b;
          m.sigma_m = options.ball_distance_sigma_m;
          const double d = (scene.spheres[a].centre_in_world -
                            scene.spheres[b].centre_in_world)
                               .norm();
          m.distance_m = d + options.ball_distance_sigma_m * noise(rng);
          // Balls at least a radius apart stay positive by many sigma.
          m.distance_m = std::max(m.distance_m, 1e-6);
          tape.distances.push_back(m);
        }
      }
    }
    WriteBallDistances(path_in(kDatasetBallDistancesFile), tape);
    tm.ball_distances_s = Seconds(t0);
    report(StepLine(5,
                    "ball distances: " + std::to_string(tape.distances.size()) +
                        " pairs of " + std::to_string(tape.num_balls) +
                        " balls",
                    tm.ball_distances_s));

    // 6. Truth.
    t0 = Clock::now();
    DatasetTruth truth;
    truth.seed = options.seed;
    truth.rig = rig;
    truth.world_from_cloud = world_from_cloud;
    truth.ref_from_cloud = options.ref_from_cloud;
    truth.ball_radius_m = scene.spheres[0].radius_m;
    for (const Sphere& s : scene.spheres) {
      BallTruth b;
      b.centre_in_world = s.centre_in_world;
      b.centre_in_cloud = cloud_from_world * s.centre_in_world;
      b.radius_m = s.radius_m;
      b.material = scene.materials.at(s.material).name;
      truth.balls.push_back(b);
    }
    truth.left_from_board = left_from_board;
    truth.lidar_noise = lidar.noise;
    truth.lidar_noise_added = lidar.add_noise;
    truth.lidar_range_quantum_m = lidar.quantise_mm ? 0.001 : 0.0;
    truth.lidar_beam_divergence_rad = lidar.beam_divergence_rad;
    truth.lidar_mixed_pixel_threshold_m = lidar.mixed_pixel_threshold_m;
    for (const Material& m : scene.materials) {
      truth.materials.push_back({m.name, m.range_bias_m, m.lidar_dark});
    }
    truth.sweep_start_counts = rig.servo.RadToCounts(lidar.sweep_start_rad);
    truth.sweep_end_counts = rig.servo.RadToCounts(lidar.sweep_end_rad);
    truth.sweep_step_counts = lidar.step_counts;
    truth.sweep_scans_per_stop = lidar.scans_per_stop;
    truth.sweep_continuous = lidar.continuous;
    truth.reference_noise_sigma_m = options.reference.noise_sigma_m;
    truth.reference_max_spacing_m = options.reference.max_spacing_m;
    truth.reference_noise_truncation_sigmas =
        options.reference.noise_truncation_sigmas;
    truth.ball_distance_sigma_m = options.ball_distance_sigma_m;
    truth.board_image_noise_sigma = options.board_render.noise_sigma;
    truth.scene_image_noise_sigma = options.scene_render.noise_sigma;
    WriteTruth(path_in(kDatasetTruthFile), truth);
    tm.truth_s = Seconds(t0);
    report(StepLine(6, "truth.yaml", tm.truth_s));

    // 7. Target, dataset.yaml, and the rename into place.
    t0 = Clock::now();
    if (pairs > 0)
      SaveTargetSpec(config.boards->target, path_in(kDatasetTargetFile));
    DatasetInfo info;
    info.synthetic = true;
    info.seed = options.seed;
    info.scene_file = options.scene_path;
    info.scene_hash = FileHashFnv1a64(options.scene_path);
    info.rig_file = options.rig_path;
    info.rig_hash = FileHashFnv1a64(options.rig_path);
    info.board_pairs = pairs;
    info.reference_cloud = options.reference_cloud;
    info.truth = true;
    WriteFileAtomically(path_in(kDatasetFile), SerializeDatasetInfo(info));
    tm.bytes_written = DirectoryBytes(staging);
    MoveDatasetIntoPlace(staging.string(), out.string());
    tm.finish_s = Seconds(t0);
    report(StepLine(7,
                    "dataset.yaml, target.yaml; " +
                        Megabytes(tm.bytes_written) + " in " + out.string(),
                    tm.finish_s));
  } catch (...) {
    fs::remove_all(staging, ec);
    throw;
  }
  tm.total_s = Seconds(start);
  if (timings != nullptr) *timings = tm;
}

std::vector<std::string> BoardPairsKeys(const SimulateOptions& options,
                                        const std::vector<uint64_t>& seeds) {
  const RigConfig rig = LoadRig(options.rig_path);
  const SceneConfig config = LoadSceneConfig(options.scene_path, rig);
  const std::vector<Rigid3d> left_from_board =
      BoardViewsInLeft(config, rig, options.max_board_views);
  // The rig with only what the board renders read: both cameras, the
  // camera realism and the print (the lidar, the servo and the mounts
  // left at their defaults).
  RigConfig cameras;
  cameras.stereo = rig.stereo;
  cameras.camera_realism = rig.camera_realism;
  cameras.board_print = rig.board_print;
  const BoardRenderOptions& render = options.board_render;
  std::vector<std::string> keys;
  for (uint64_t seed : seeds) {
    YAML::Emitter out;
    out.SetDoublePrecision(17);
    out << YAML::BeginMap;
    out << YAML::Key << "seed" << YAML::Value << seed;
    out << YAML::Key << "render" << YAML::Value << YAML::Flow << YAML::BeginSeq
        << render.supersampling << render.black << render.white
        << render.background << render.noise_sigma << render.first_tag_id
        << YAML::EndSeq;
    out << YAML::Key << "cameras" << YAML::Value;
    EmitRig(out, cameras);
    out << YAML::Key << "target" << YAML::Value;
    if (config.boards) {
      EmitTargetSpec(out, config.boards->target);
    } else {
      out << YAML::Null;
    }
    out << YAML::Key << "left_from_board" << YAML::Value << YAML::BeginSeq;
    for (const Rigid3d& pose : left_from_board) EmitPose(out, pose);
    out << YAML::EndSeq << YAML::EndMap;
    keys.push_back(out.c_str());
  }
  return keys;
}

std::string BoardPairsKey(const SimulateOptions& options) {
  return BoardPairsKeys(options, {options.seed}).front();
}

}  // namespace mmcal
