// mmcal evaluate: how good a (coloured) lidar cloud is against a reference
// cloud, by calib/cloud/cloud_evaluation.h (docs/evaluation.md, "Metrics").
//
// Frames and units: the cloud is in `cloud` (metres), the reference in
// `ref`; point-to-plane ICP finds ref_from_cloud (p_in_ref =
// ref_from_cloud * p_in_cloud) starting from --initial (a YAML file with a
// `ref_from_cloud` pose map, docs/dataset-format.md "Poses"; a synthetic
// dataset's truth.yaml is one) or from the identity. Then, per point, the
// nearest-neighbour and point-to-plane distances: RMSE, MAE, STD, bias and
// the 50/90/99 % percentiles (mm in print, m in the report), the outlier
// share, the surface density in points per m^2 (PCA tangent plane at each
// of a seeded sample of points, points within a 25 mm disc of it and a
// 50 mm slab, median over the samples; whole cloud and within 1 m of the
// sensor), and with --reference_colours_as_truth the colour error against
// the nearest reference point's colour. When the cloud has the colouriser's
// `flag` scalar only its coloured points (flag 0) are evaluated (the
// reference covers what the camera sees), unless --all_points.
//
// Exit codes: 0 evaluated (and the report / PNG written); 1 bad input (a
// message naming the file and the field: a corrupt or empty cloud, a
// reference in other units than the cloud, --initial without
// ref_from_cloud, a camera file of another format); 2 bad flags; 3 the
// registration failed (not converged, degenerate, too few correspondences:
// the message says which; nothing written).
#include <cmath>
#include <cstdio>
#include <iostream>
#include <optional>
#include <sstream>
#include <string>

#include <yaml-cpp/yaml.h>

#include "calib/camera/camera_io.h"
#include "calib/camera/stereo_rig.h"
#include "calib/cloud/cloud_evaluation.h"
#include "calib/cloud/point_cloud_io.h"
#include "calib/cloud/registration.h"
#include "calib/core/atomic_file.h"
#include "calib/core/input_error.h"
#include "calib/core/kdtree.h"
#include "calib/io/yaml_util.h"
#include "pipeline/evaluate_stage.h"
#include "solvers/extrinsic_report.h"
#include "solvers/stereo_report.h"
#include "tools/commands.h"
#include "tools/flags.h"

namespace mmcal {
namespace {

// The ref_from_cloud pose map of a YAML file (a transform file, or a
// dataset's truth.yaml).
Rigid3d ReadInitialTransform(const std::string& path) {
  const YAML::Node root = LoadYamlFile(path, "transform file");
  const YamlMapReader doc(path, root, "",
                          "a map with a ref_from_cloud pose map");
  if (!doc.Has("ref_from_cloud")) {
    throw InputError(path, "ref_from_cloud",
                     "a pose map {rotation_vector_rad | quaternion_xyzw | "
                     "rotation_matrix, translation_m} giving p_in_ref = "
                     "ref_from_cloud * p_in_cloud",
                     "nothing (field missing)");
  }
  return ReadPose(doc.Map("ref_from_cloud", "a pose map"));
}

}  // namespace

int RunEvaluate(int argc, char** argv) {
  std::string cloud_path, reference_path, initial_path, out_path, png_path;
  std::string stereo_path, extrinsic_path;
  bool all_points = false, colour_truth = false, signed_error = false;
  double colour_truth_radius_m = 0.01, png_max_error_m = 0.05;
  double sensor_x = 0, sensor_y = 0, sensor_z = 0;
  IcpOptions icp;
  CloudEvaluationOptions options;
  FlagSet flags(
      "evaluate",
      "--cloud coloured.ply --reference reference.ply [--initial "
      "transform.yaml] [--out report.yaml] [--error_png error.png --stereo "
      "stereo.yaml --extrinsic extrinsic.yaml]",
      "Registers a lidar cloud to a reference cloud (point-to-plane ICP from "
      "--initial's\n"
      "ref_from_cloud, or from the identity) and prints its distances to the "
      "reference\n"
      "(RMSE, MAE, STD, bias, 50/90/99 % percentiles; point-to-plane and "
      "nearest\n"
      "neighbour), the outlier share and the surface density (points per "
      "m^2, whole\n"
      "cloud and within 1 m of the sensor). A reference in other units than "
      "the cloud\n"
      "is refused. Optionally writes the figures as YAML and a PNG of the "
      "cloud seen\n"
      "from the left camera, coloured by each point's error "
      "(docs/evaluation.md).");
  flags.Add("cloud", &cloud_path,
            "cloud to evaluate, cloud frame (.ply .pcd .xyz; the output of "
            "`mmcal colorize`)");
  flags.Add("reference", &reference_path, "reference cloud, ref frame");
  flags.Add("initial", &initial_path,
            "YAML with a ref_from_cloud pose map: ICP's start (default: "
            "identity)");
  flags.Add("out", &out_path, "report YAML to write");
  flags.Add("error_png", &png_path,
            "PNG of the point-to-plane errors seen from the left camera "
            "(needs --stereo and --extrinsic)");
  flags.Add("stereo", &stereo_path, "stereo.yaml, for --error_png");
  flags.Add("extrinsic", &extrinsic_path, "extrinsic.yaml, for --error_png");
  flags.Add("error_signed", &signed_error,
            "--error_png: signed distances, blue (behind) to red (in front)");
  flags.Add("error_max_m", &png_max_error_m,
            "--error_png: top of the colour scale, m", FlagRange::Positive());
  flags.Add("all_points", &all_points,
            "evaluate every point, not only the coloured ones (flag 0)");
  flags.Add("reference_colours_as_truth", &colour_truth,
            "colour error against the nearest reference point's colour (a "
            "reference coloured with the scene's rendered colour)");
  flags.Add("colour_truth_radius_m", &colour_truth_radius_m,
            "no colour truth where the nearest reference point is farther, m",
            FlagRange::Positive());
  flags.Add("max_distance_m", &options.max_distance_m,
            "points farther than this from the reference are outliers, m",
            FlagRange::Positive());
  flags.Add("near_sensor_radius_m", &options.near_sensor_radius_m,
            "radius of the near-sensor density region, m",
            FlagRange::Positive());
  flags.Add("sensor_x", &sensor_x, "sensor position in the cloud frame, m");
  flags.Add("sensor_y", &sensor_y, "sensor position in the cloud frame, m");
  flags.Add("sensor_z", &sensor_z, "sensor position in the cloud frame, m");
  flags.Add("threads", &options.num_threads, "threads (0: all cores)",
            FlagRange::Between(0, kMaxFlagThreads));
  int code = 0;
  if (!flags.Parse(argc, argv, 2, &code)) return code;
  if (cloud_path.empty() || reference_path.empty()) {
    std::fprintf(stderr,
                 "mmcal evaluate: --cloud and --reference are required\n\n%s",
                 flags.Help().c_str());
    return 2;
  }
  if (!png_path.empty() && (stereo_path.empty() || extrinsic_path.empty())) {
    std::fprintf(stderr,
                 "mmcal evaluate: --error_png needs --stereo and "
                 "--extrinsic (the camera it is seen from)\n");
    return 2;
  }
  options.sensor_in_cloud = Eigen::Vector3d(sensor_x, sensor_y, sensor_z);
  icp.num_threads = options.num_threads;
  ErrorImageOptions png_options;
  png_options.signed_error = signed_error;
  png_options.max_error_m = png_max_error_m;
  std::string why;
  if (!options.Check(&why) || !icp.Check(&why) ||
      (!png_path.empty() && !png_options.Check(&why)) ||
      !options.sensor_in_cloud.allFinite() || !(colour_truth_radius_m > 0.0)) {
    if (why.empty()) why = "sensor_* and colour_truth_radius_m: bad value";
    std::fprintf(stderr, "mmcal evaluate: %s\n", why.c_str());
    return 2;
  }
  try {
    // The output paths checked before any work.
    if (!out_path.empty()) RequireOutputFilePath(out_path);
    if (!png_path.empty()) RequireOutputFilePath(png_path);
    const Rigid3d initial =
        initial_path.empty() ? Rigid3d() : ReadInitialTransform(initial_path);
    std::optional<StereoRig> rig;
    std::optional<ExtrinsicFile> extrinsic;
    if (!png_path.empty()) {
      rig = ReadStereoRigFile(stereo_path);
      extrinsic = ReadExtrinsicYaml(extrinsic_path);
    }
    const PointCloud cloud = ReadPointCloud(cloud_path);
    if (cloud.size() == 0)
      throw InputError(cloud_path, "points", "at least one point",
                       "an empty cloud");
    const PointCloud reference = ReadPointCloud(reference_path);
    if (reference.size() == 0)
      throw InputError(reference_path, "points", "at least one point",
                       "an empty cloud");

    bool coloured_only = false;
    const std::vector<uint8_t> include =
        ColouredMask(cloud, cloud_path, all_points, &coloured_only);

    TruthColourFn truth;
    std::optional<KdTree3d> reference_tree;
    if (colour_truth) {
      if (!reference.has_rgb() || reference.rgb.empty()) {
        throw InputError(reference_path, "red green blue",
                         "colours (--reference_colours_as_truth)", "none");
      }
      if (!cloud.has_rgb() || cloud.rgb.empty()) {
        throw InputError(cloud_path, "red green blue",
                         "colours (--reference_colours_as_truth)", "none");
      }
      reference_tree.emplace(reference.PointsAsDouble());
      const double r2 = colour_truth_radius_m * colour_truth_radius_m;
      truth = [&reference, &reference_tree, r2](const Eigen::Vector3d& p_in_ref)
          -> std::optional<Eigen::Vector3d> {
        double d2 = 0.0;
        const int k = reference_tree->Nearest(p_in_ref, &d2);
        if (k < 0 || d2 > r2) return std::nullopt;
        const auto& c = reference.rgb[k];
        return Eigen::Vector3d(c[0], c[1], c[2]) / 255.0;
      };
    }

    const CloudEvaluation ev =
        RegisterAndEvaluate(cloud, reference, initial, icp, options, truth,
                            coloured_only ? &include : nullptr);
    if (!ev.scale.ok) RequireSameScale(ev.scale, reference_path);
    if (!ev.usable) {
      std::cerr << "mmcal evaluate: " << ev.message
                << " (nothing written; a better --initial may help)\n";
      return 3;
    }

    const EvaluationInputs inputs{cloud_path, reference_path, initial_path,
                                  coloured_only};
    PrintEvaluation(ev, options, inputs);

    // Everything rendered before the first file is written.
    cv::Mat image;
    if (!png_path.empty()) {
      std::vector<float> error = ev.plane_distance_m;
      if (!signed_error)
        for (float& e : error) e = std::abs(e);
      image = RenderErrorImage(cloud.xyz, error, rig->left,
                               extrinsic->left_from_cloud, png_options);
    }
    // Both files rendered, then written as one step (all or nothing).
    std::vector<std::pair<std::string, std::string>> files;
    if (!out_path.empty()) {
      EnsureParentDirectory(out_path);
      files.emplace_back(out_path, EvaluationYaml(ev, options, inputs));
    }
    if (!png_path.empty()) {
      EnsureParentDirectory(png_path);
      files.emplace_back(png_path, EncodePngImage(png_path, image));
    }
    WriteFilesAtomically(files);
    if (!png_path.empty()) std::printf("wrote %s\n", png_path.c_str());
    if (!out_path.empty()) std::printf("wrote %s\n", out_path.c_str());
    return 0;
  } catch (const InputError& e) {
    std::cerr << "mmcal: " << e.what() << "\n";
    return 1;
  }
}

}  // namespace mmcal
