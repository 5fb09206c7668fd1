// evaluate_bench: the evaluation of a 1 M-point coloured cloud against a
// 1 M-point reference, registration included (target: under 5 s on this
// 2-core machine, docs/method.md, "Targets"), with the time of each stage
// (docs/evaluation.md, "Figures").
//
// The scene is a synthetic room (floor, ceiling, four walls, two boxes and
// a ball, 5 x 4 x 2.6 m), its surfaces checkered in colour. The reference
// is sampled on it in the `ref` frame with 1 mm noise along the normals;
// the cloud is sampled independently, with 10 mm range noise along the
// ray from a sensor in the room and its true colours (2 % of them
// wrong), and expressed in its own `cloud` frame, ref_from_cloud a
// rotation of (2, -3, 4) deg and (45, -30, 25) mm. ICP starts from the
// truth moved by a further (1.1, -0.9, 1.0) deg and (20, -15, 15) mm.
// The timed call is RegisterAndEvaluate (trees, scale check, ICP,
// distances, density, colour); generating the clouds is not timed.
//
//   evaluate_bench [--points N] [--reference N] [--threads N] [--runs N]
//
// A plain program, not Google Benchmark: one run takes seconds and each
// stage's time is the figure of interest.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "bench/machine_info.h"
#include "calib/cloud/cloud_evaluation.h"
#include "calib/cloud/point_cloud_io.h"
#include "calib/cloud/registration.h"
#include "calib/core/rigid.h"

namespace {

using mmcal::PointCloud;
using mmcal::Rigid3d;

// A rectangle centre + s u + t v (|s| <= a, |t| <= b) or a sphere.
struct Surface {
  Eigen::Vector3d centre = Eigen::Vector3d::Zero(), u = Eigen::Vector3d::Zero(),
                  v = Eigen::Vector3d::Zero();
  double a = 0, b = 0;  // half sizes (rectangle)
  double radius = 0;    // > 0: a sphere
  double Area() const {
    return radius > 0 ? 4 * M_PI * radius * radius : 4 * a * b;
  }
};

std::vector<Surface> Room() {
  const Eigen::Vector3d x = Eigen::Vector3d::UnitX(),
                        y = Eigen::Vector3d::UnitY(),
                        z = Eigen::Vector3d::UnitZ();
  std::vector<Surface> s = {
      {{2.5, 2.0, 0.0}, x, y, 2.5, 2.0},  // floor
      {{2.5, 2.0, 2.6}, x, y, 2.5, 2.0},  // ceiling
      {{0.0, 2.0, 1.3}, y, z, 2.0, 1.3},  // walls
      {{5.0, 2.0, 1.3}, y, z, 2.0, 1.3},
      {{2.5, 0.0, 1.3}, x, z, 2.5, 1.3},
      {{2.5, 4.0, 1.3}, x, z, 2.5, 1.3},
      {{1.0, 1.0, 0.75}, x, y, 0.4, 0.3},  // a table-high box: top, faces
      {{1.4, 1.0, 0.375}, y, z, 0.3, 0.375},
      {{1.0, 1.3, 0.375}, x, z, 0.4, 0.375},
      {{3.8, 3.0, 0.4}, x, y, 0.3, 0.3},  // a low box
      {{3.5, 3.0, 0.2}, y, z, 0.3, 0.2},
  };
  Surface ball;
  ball.centre = {3.0, 1.5, 1.0};
  ball.radius = 0.2;
  s.push_back(ball);
  return s;
}

// The true colour: a 0.25 m checker in world coordinates.
Eigen::Vector3d CheckerColour(const Eigen::Vector3d& p) {
  const long k =
      std::lround(std::floor(p.x() / 0.25) + std::floor(p.y() / 0.25) +
                  std::floor(p.z() / 0.25));
  return (k % 2 == 0) ? Eigen::Vector3d(0.8, 0.3, 0.1)
                      : Eigen::Vector3d(0.1, 0.4, 0.9);
}

// n points on the room, area-weighted; noise along the normal, or (when
// sensor is given) along the ray from the sensor.
std::vector<Eigen::Vector3d> Sample(int n, double sigma, uint32_t seed,
                                    const Eigen::Vector3d* sensor) {
  const std::vector<Surface> room = Room();
  double area = 0;
  for (const Surface& s : room) area += s.Area();
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> unit(-1, 1);
  std::normal_distribution<double> noise(0, sigma);
  std::vector<Eigen::Vector3d> out;
  out.reserve(n);
  for (const Surface& s : room) {
    const int count = static_cast<int>(std::lround(n * s.Area() / area));
    for (int k = 0; k < count; ++k) {
      Eigen::Vector3d p, normal;
      if (s.radius > 0) {
        Eigen::Vector3d d(unit(rng), unit(rng), unit(rng));
        while (d.squaredNorm() > 1 || d.squaredNorm() < 1e-6)
          d = {unit(rng), unit(rng), unit(rng)};
        normal = d.normalized();
        p = s.centre + s.radius * normal;
      } else {
        p = s.centre + unit(rng) * s.a * s.u + unit(rng) * s.b * s.v;
        normal = s.u.cross(s.v);
      }
      const Eigen::Vector3d dir =
          sensor != nullptr ? (p - *sensor).normalized() : normal;
      out.push_back(p + noise(rng) * dir);
    }
  }
  return out;
}

int ArgInt(int argc, char** argv, const char* name, int fallback) {
  for (int i = 1; i + 1 < argc; ++i)
    if (std::strcmp(argv[i], name) == 0) return std::atoi(argv[i + 1]);
  return fallback;
}

}  // namespace

int main(int argc, char** argv) {
  mmcal::bench::PrintMachineInfo("evaluate_bench");
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--help") == 0) {
      std::printf(
          "usage: evaluate_bench [--points N] [--reference N] [--threads N] "
          "[--runs N]\n");
      return 0;
    }
  }
  const int points = ArgInt(argc, argv, "--points", 1000000);
  const int reference_points = ArgInt(argc, argv, "--reference", 1000000);
  const int threads = ArgInt(argc, argv, "--threads", 0);
  const int runs = std::max(1, ArgInt(argc, argv, "--runs", 1));

  // Frames: the room is `ref`; the cloud frame is the lidar's.
  const Rigid3d ref_from_cloud =
      Rigid3d::FromAngleAxis(Eigen::Vector3d(0.035, -0.052, 0.070),
                             Eigen::Vector3d(0.045, -0.030, 0.025));
  const Rigid3d start =
      Rigid3d::FromAngleAxis(Eigen::Vector3d(0.02, -0.015, 0.018),
                             Eigen::Vector3d(0.020, -0.015, 0.015)) *
      ref_from_cloud;
  const Eigen::Vector3d sensor_in_ref(2.2, 1.8, 1.2);

  const auto g0 = std::chrono::steady_clock::now();
  PointCloud reference;
  for (const auto& p : Sample(reference_points, 0.001, 1, nullptr))
    reference.xyz.push_back(p.cast<float>());
  PointCloud cloud;
  const Rigid3d cloud_from_ref = Inverse(ref_from_cloud);
  std::mt19937 rng(3);
  std::uniform_int_distribution<int> percent(0, 99);
  for (const auto& p : Sample(points, 0.010, 2, &sensor_in_ref)) {
    cloud.xyz.push_back((cloud_from_ref * p).cast<float>());
    Eigen::Vector3d c = CheckerColour(p);
    if (percent(rng) < 2) c = Eigen::Vector3d::Ones() - c;  // wrong colour
    cloud.rgb.push_back({static_cast<uint8_t>(std::lround(255 * c[0])),
                         static_cast<uint8_t>(std::lround(255 * c[1])),
                         static_cast<uint8_t>(std::lround(255 * c[2]))});
  }
  const double generate_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - g0)
          .count();
  std::printf(
      "cloud %zu points (10 mm range noise), reference %zu points "
      "(1 mm), generated in %.2f s (not timed below)\n",
      cloud.size(), reference.size(), generate_s);

  mmcal::IcpOptions icp;
  icp.num_threads = threads;
  mmcal::CloudEvaluationOptions options;
  options.num_threads = threads;
  options.sensor_in_cloud = cloud_from_ref * sensor_in_ref;
  const mmcal::TruthColourFn truth =
      [](const Eigen::Vector3d& p_in_ref) -> std::optional<Eigen::Vector3d> {
    return CheckerColour(p_in_ref);
  };

  for (int run = 0; run < runs; ++run) {
    const mmcal::CloudEvaluation ev = mmcal::RegisterAndEvaluate(
        cloud, reference, start, icp, options, truth);
    const mmcal::EvaluationTimings& t = ev.timings;
    std::printf("run %d: %s\n", run + 1,
                ev.usable ? "usable" : ev.message.c_str());
    std::printf("  %-44s %8s %8s\n", "stage", "wall s", "cpu s");
    auto row = [](const std::string& name, const mmcal::StageTime& st) {
      std::printf("  %-44s %8.3f %8.3f\n", name.c_str(), st.wall_s, st.cpu_s);
    };
    char voxel[96];
    std::snprintf(voxel, sizeof(voxel),
                  "reference: Z-order, trees, %.0f mm voxel copy",
                  options.reference_voxel_m * 1e3);
    row(voxel, t.reference);
    row("cloud: Z-order, tree", t.cloud_tree);
    row("scale check", t.scale_check);
    row("registration (ICP)", t.registration);
    row("distances (NN + point-to-plane, all points)", t.distances);
    row("density (whole cloud + near the sensor)", t.density);
    row("colour error", t.colour);
    row("total (target: wall < 5 s on 2 idle cores)", t.total);
    if (ev.registration) {
      const mmcal::IcpSummary& r = *ev.registration;
      std::printf(
          "  ICP: %s, %d iterations, %d/%d matched, rms %.2f mm; error vs "
          "truth %.4f deg %.3f mm (start %.2f deg %.1f mm)\n",
          mmcal::ToString(r.status), r.iterations, r.correspondences,
          r.source_points_used, r.rms_m * 1e3,
          mmcal::RotationAngleBetween(ev.ref_from_cloud.rotation,
                                      ref_from_cloud.rotation) *
              180 / M_PI,
          (ev.ref_from_cloud.translation - ref_from_cloud.translation).norm() *
              1e3,
          mmcal::RotationAngleBetween(start.rotation, ref_from_cloud.rotation) *
              180 / M_PI,
          (start.translation - ref_from_cloud.translation).norm() * 1e3);
    }
    std::printf(
        "  point-to-plane RMSE %.2f MAE %.2f STD %.2f bias %+.3f p50/90/99 "
        "%.2f/%.2f/%.2f mm; NN RMSE %.2f mm; outliers %.3f %%\n",
        ev.point_to_plane.rmse_m * 1e3, ev.point_to_plane.mae_m * 1e3,
        ev.point_to_plane.std_m * 1e3, ev.point_to_plane.mean_m * 1e3,
        ev.point_to_plane.p50_m * 1e3, ev.point_to_plane.p90_m * 1e3,
        ev.point_to_plane.p99_m * 1e3, ev.nearest_neighbour.rmse_m * 1e3,
        100 * ev.outlier_share);
    std::printf(
        "  density: whole cloud %.0f, within %.1f m of the sensor %.0f "
        "(%lld points) points/m^2\n",
        ev.density_all.median_points_per_m2, options.near_sensor_radius_m,
        ev.density_near_sensor.median_points_per_m2,
        static_cast<long long>(ev.density_near_sensor.region_points));
    if (ev.colour) {
      std::printf("  colour MAE %.2f levels, wrong %.2f %% (2 %% made wrong)\n",
                  ev.colour->mae_levels, 100 * ev.colour->wrong_share);
    }
  }
  return 0;
}
