// The colouring stage (pipeline/colour_stage.h).
#include "pipeline/colour_stage.h"

#include <limits>
#include <sstream>

#include "calib/core/input_error.h"

namespace mmcal {
namespace {

static_assert(sizeof(Eigen::Vector3f) == 3 * sizeof(float),
              "PointCloud::xyz must be packed x y z floats");

PointCloud ToOutputCloud(const ColouredCloud& coloured) {
  PointCloud out;
  const size_t n = coloured.size();
  out.xyz.resize(n);
  out.rgb.resize(n);
  out.rgb_declared = true;
  for (size_t i = 0; i < n; ++i) {
    out.xyz[i] = Eigen::Vector3f(coloured.xyz[3 * i], coloured.xyz[3 * i + 1],
                                 coloured.xyz[3 * i + 2]);
    out.rgb[i] = {coloured.rgb[3 * i], coloured.rgb[3 * i + 1],
                  coloured.rgb[3 * i + 2]};
  }
  ScalarField& flag = out.AddScalar("flag", ScalarType::kUInt8);
  flag.u8.assign(coloured.flag.begin(), coloured.flag.end());
  ScalarField& sigma = out.AddScalar("sigma", ScalarType::kFloat32);
  if (coloured.sigma_px.empty()) {
    sigma.f32.assign(n, std::numeric_limits<float>::quiet_NaN());
  } else {
    sigma.f32.assign(coloured.sigma_px.begin(), coloured.sigma_px.end());
  }
  return out;
}

}  // namespace

std::optional<ProjectionCovariance> ColourCovariance(
    const CovarianceReport& extrinsic, const std::string& extrinsic_source,
    const CovarianceReport* stereo, const std::string& stereo_source,
    std::string* note) {
  note->clear();
  Eigen::MatrixXd pose, intrinsics;
  std::string why;
  if (!extrinsic.SubCovariance(
          {"left_from_cloud_rx", "left_from_cloud_ry", "left_from_cloud_rz",
           "left_from_cloud_tx", "left_from_cloud_ty", "left_from_cloud_tz"},
          &pose, &why)) {
    *note = extrinsic_source + ": " + why + "; sigma written as NaN";
    return std::nullopt;
  }
  ProjectionCovariance covariance;
  if (stereo != nullptr &&
      stereo->SubCovariance({"left_fx", "left_fy", "left_cx", "left_cy"},
                            &intrinsics, &why)) {
    covariance = ProjectionCovariance::FromPoseAndIntrinsics(pose, intrinsics);
  } else {
    covariance = ProjectionCovariance::FromPose(pose);
    *note = stereo_source + ": " +
            (stereo == nullptr ? std::string("no covariance") : why) +
            "; sigma from left_from_cloud only";
  }
  if (!covariance.Check(&why)) {
    throw InputError(extrinsic_source, "uncertainty",
                     "a symmetric positive semi-definite covariance", why);
  }
  return covariance;
}

ColourStage ColourCloud(const std::vector<Eigen::Vector3f>& xyz_in_cloud,
                        const cv::Mat& left_image_bgr,
                        const CameraIntrinsics& left,
                        const Rigid3d& left_from_cloud,
                        const ProjectionCovariance* covariance,
                        const ColorizeOptions& options) {
  ColourStage stage;
  stage.has_covariance = covariance != nullptr;
  Colorizer colorizer(left, left_from_cloud, options, covariance);
  ColouredCloud coloured;
  stage.summary =
      colorizer.Run(xyz_in_cloud.empty() ? nullptr : xyz_in_cloud[0].data(),
                    xyz_in_cloud.size(), left_image_bgr, &coloured);
  stage.cloud = ToOutputCloud(coloured);
  return stage;
}

std::vector<Eigen::Vector3f> FloatPositions(const LidarCloud& cloud) {
  std::vector<Eigen::Vector3f> xyz(cloud.points.size());
  for (size_t i = 0; i < xyz.size(); ++i) {
    xyz[i] = cloud.points[i].p_in_cloud.cast<float>();
  }
  return xyz;
}

std::string ColourCountsText(const ColorizeSummary& summary) {
  std::ostringstream counts;
  for (int f = 0; f < kNumColourFlags; ++f) {
    counts << (f ? ", " : "") << ColourFlagName(static_cast<ColourFlag>(f))
           << " " << summary.counts[f];
  }
  return counts.str();
}

void WriteColouredCloud(const std::string& path, const ColourStage& stage) {
  if (FormatFromPath(path) != PointCloudFormat::kPly) {
    WritePcd(path, stage.cloud);
    return;
  }
  PlyWriteOptions ply;
  ply.comments = {
      "mmcal colorize: cloud frame, metres",
      "flag: 0 coloured, 1 out_of_view, 2 behind, 3 occluded, 4 invalid",
      std::string("sigma: projection 1-sigma in px") +
          (stage.has_covariance ? "" : " (NaN: no covariance)"),
      std::string("mode: ") + (stage.paper_mode ? "paper" : "full")};
  WritePly(path, stage.cloud, ply);
}

}  // namespace mmcal
