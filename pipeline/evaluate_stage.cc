// The evaluation stage (pipeline/evaluate_stage.h).
#include "pipeline/evaluate_stage.h"

#include <cmath>
#include <cstdio>

#include <yaml-cpp/yaml.h>

#include "calib/core/input_error.h"
#include "calib/core/text.h"
#include "calib/io/yaml_util.h"

namespace mmcal {
namespace {

constexpr const char* kEvaluationFormatName = "mmcal-evaluation";
constexpr int kEvaluationFormatVersion = 1;

void PrintStats(const char* name, const DistanceStats& d) {
  std::printf(
      "  %-16s RMSE %7s  MAE %7s  STD %7s  bias %+8.3f  p50/p90/p99 "
      "%s/%s/%s  max %s mm  (%lld points)\n",
      name, MillimetreText(d.rmse_m, 2).c_str(),
      MillimetreText(d.mae_m, 2).c_str(), MillimetreText(d.std_m, 2).c_str(),
      d.mean_m * 1e3, MillimetreText(d.p50_m, 2).c_str(),
      MillimetreText(d.p90_m, 2).c_str(), MillimetreText(d.p99_m, 2).c_str(),
      MillimetreText(d.max_m, 2).c_str(), static_cast<long long>(d.count));
}

void EmitStats(YAML::Emitter& out, const char* key, const DistanceStats& d) {
  out << YAML::Key << key << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "count" << YAML::Value << d.count;
  out << YAML::Key << "rmse_m" << YAML::Value << d.rmse_m;
  out << YAML::Key << "mae_m" << YAML::Value << d.mae_m;
  out << YAML::Key << "std_m" << YAML::Value << d.std_m;
  out << YAML::Key << "bias_m" << YAML::Value << d.mean_m;
  out << YAML::Key << "p50_m" << YAML::Value << d.p50_m;
  out << YAML::Key << "p90_m" << YAML::Value << d.p90_m;
  out << YAML::Key << "p99_m" << YAML::Value << d.p99_m;
  out << YAML::Key << "max_m" << YAML::Value << d.max_m;
  out << YAML::EndMap;
}

void EmitDensity(YAML::Emitter& out, const char* key, const SurfaceDensity& d) {
  out << YAML::Key << key << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "region_points" << YAML::Value << d.region_points;
  out << YAML::Key << "samples" << YAML::Value << d.samples;
  out << YAML::Key << "median_points_per_m2" << YAML::Value
      << d.median_points_per_m2;
  out << YAML::Key << "p10_points_per_m2" << YAML::Value << d.p10_points_per_m2;
  out << YAML::Key << "p90_points_per_m2" << YAML::Value << d.p90_points_per_m2;
  out << YAML::EndMap;
}

}  // namespace

std::vector<uint8_t> ColouredMask(const PointCloud& cloud,
                                  const std::string& cloud_name,
                                  bool all_points, bool* coloured_only) {
  std::vector<uint8_t> include;
  const ScalarField* flag = cloud.FindScalar("flag");
  *coloured_only = !all_points && flag != nullptr;
  if (!*coloured_only) return include;
  include.resize(cloud.size());
  size_t kept = 0;
  for (size_t i = 0; i < cloud.size(); ++i) {
    include[i] = flag->Value(i) == 0.0;
    kept += include[i];
  }
  if (kept == 0) {
    throw InputError(cloud_name, "flag",
                     "at least one coloured point (flag 0); --all_points "
                     "evaluates them all",
                     "none");
  }
  return include;
}

void PrintEvaluation(const CloudEvaluation& ev,
                     const CloudEvaluationOptions& options,
                     const EvaluationInputs& inputs) {
  std::printf("Evaluation of %s against %s\n", inputs.cloud.c_str(),
              inputs.reference.c_str());
  if (ev.registration) {
    const IcpSummary& r = *ev.registration;
    const Eigen::Vector3d rv =
        QuaternionToRotationVector(ev.ref_from_cloud.rotation);
    std::printf(
        "  registration     %s in %d steps, %d of %d samples matched, rms "
        "%.2f mm; ref_from_cloud rotation vector (%.4f, %.4f, %.4f) deg, "
        "translation (%.1f, %.1f, %.1f) mm\n",
        ToString(r.status), r.iterations, r.correspondences,
        r.source_points_used, r.rms_m * 1e3, rv.x() * 180 / M_PI,
        rv.y() * 180 / M_PI, rv.z() * 180 / M_PI,
        ev.ref_from_cloud.translation.x() * 1e3,
        ev.ref_from_cloud.translation.y() * 1e3,
        ev.ref_from_cloud.translation.z() * 1e3);
  }
  std::printf(
      "  points           %lld in the cloud, %lld evaluated (%s), %lld "
      "outliers beyond %.0f mm (%.2f %%)\n",
      static_cast<long long>(ev.points), static_cast<long long>(ev.evaluated),
      inputs.coloured_only ? "coloured only" : "all",
      static_cast<long long>(ev.outliers), options.max_distance_m * 1e3,
      100.0 * ev.outlier_share);
  PrintStats("point-to-plane", ev.point_to_plane);
  PrintStats("nearest point", ev.nearest_neighbour);
  std::printf(
      "  density          %.0f points/m^2 (whole cloud, median of %d "
      "samples), %.0f points/m^2 within %.1f m of the sensor (%lld "
      "points)\n",
      ev.density_all.median_points_per_m2, ev.density_all.samples,
      ev.density_near_sensor.median_points_per_m2, options.near_sensor_radius_m,
      static_cast<long long>(ev.density_near_sensor.region_points));
  if (ev.colour) {
    std::printf(
        "  colour           MAE %.2f levels, p90 %.2f, wrong %.2f %% "
        "(beyond %.1f levels; %lld compared)\n",
        ev.colour->mae_levels, ev.colour->p90_levels,
        100.0 * ev.colour->wrong_share, ev.colour->threshold_levels,
        static_cast<long long>(ev.colour->compared));
  }
  std::printf("  time             %.2f s\n", ev.timings.total.wall_s);
}

std::string EvaluationYaml(const CloudEvaluation& ev,
                           const CloudEvaluationOptions& options,
                           const EvaluationInputs& in) {
  YAML::Emitter out;
  out.SetDoublePrecision(10);
  out << YAML::BeginMap;
  out << YAML::Key << "format" << YAML::Value << kEvaluationFormatName;
  out << YAML::Key << "format_version" << YAML::Value
      << kEvaluationFormatVersion;
  out << YAML::Key << "inputs" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "cloud" << YAML::Value << in.cloud;
  out << YAML::Key << "reference" << YAML::Value << in.reference;
  out << YAML::Key << "initial" << YAML::Value
      << (in.initial.empty() ? std::string("identity") : in.initial);
  out << YAML::Key << "points_evaluated" << YAML::Value
      << (in.coloured_only ? "coloured (flag 0)" : "all");
  out << YAML::EndMap;
  out << YAML::Key << "ref_from_cloud" << YAML::Value;
  EmitPose(out, ev.ref_from_cloud);
  if (ev.registration) {
    const IcpSummary& r = *ev.registration;
    out << YAML::Key << "registration" << YAML::Value << YAML::BeginMap;
    out << YAML::Key << "status" << YAML::Value << ToString(r.status);
    out << YAML::Key << "iterations" << YAML::Value << r.iterations;
    out << YAML::Key << "correspondences" << YAML::Value << r.correspondences;
    out << YAML::Key << "source_points_used" << YAML::Value
        << r.source_points_used;
    out << YAML::Key << "rms_m" << YAML::Value << r.rms_m;
    out << YAML::Key << "inlier_share" << YAML::Value << r.inlier_share;
    out << YAML::EndMap;
  }
  out << YAML::Key << "points" << YAML::Value << ev.points;
  out << YAML::Key << "included" << YAML::Value << ev.included;
  out << YAML::Key << "evaluated" << YAML::Value << ev.evaluated;
  out << YAML::Key << "outliers" << YAML::Value << ev.outliers;
  out << YAML::Key << "outlier_share" << YAML::Value << ev.outlier_share;
  out << YAML::Key << "max_distance_m" << YAML::Value << options.max_distance_m;
  EmitStats(out, "point_to_plane", ev.point_to_plane);
  EmitStats(out, "nearest_neighbour", ev.nearest_neighbour);
  out << YAML::Key << "density" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "method" << YAML::Value
      << "at a seeded sample of points: PCA tangent plane of the points "
         "within density_normal_radius_m, count of points projecting within "
         "density_radius_m and within density_half_thickness_m of the "
         "plane, over pi r^2; the median over the samples";
  out << YAML::Key << "density_radius_m" << YAML::Value
      << options.density_radius_m;
  out << YAML::Key << "density_normal_radius_m" << YAML::Value
      << options.density_normal_radius_m;
  out << YAML::Key << "density_half_thickness_m" << YAML::Value
      << options.density_half_thickness_m;
  out << YAML::Key << "near_sensor_radius_m" << YAML::Value
      << options.near_sensor_radius_m;
  EmitDensity(out, "whole_cloud", ev.density_all);
  EmitDensity(out, "near_sensor", ev.density_near_sensor);
  out << YAML::EndMap;
  if (ev.colour) {
    const ColourStats& c = *ev.colour;
    out << YAML::Key << "colour" << YAML::Value << YAML::BeginMap;
    out << YAML::Key << "truth" << YAML::Value
        << "the nearest reference point's colour";
    out << YAML::Key << "compared" << YAML::Value << c.compared;
    out << YAML::Key << "no_truth" << YAML::Value << c.no_truth;
    out << YAML::Key << "mae_levels" << YAML::Value << c.mae_levels;
    out << YAML::Key << "p90_levels" << YAML::Value << c.p90_levels;
    out << YAML::Key << "wrong" << YAML::Value << c.wrong;
    out << YAML::Key << "wrong_share" << YAML::Value << c.wrong_share;
    out << YAML::Key << "threshold_levels" << YAML::Value << c.threshold_levels;
    out << YAML::EndMap;
  }
  out << YAML::Key << "message" << YAML::Value << ev.message;
  out << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

}  // namespace mmcal
