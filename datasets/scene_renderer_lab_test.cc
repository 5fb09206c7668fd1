// The shipped lab (configs/scenes/lab_static.yaml) seen by the shipped rig
// (configs/rig_paper.yaml) at full size: renders the left and right images,
// writes them as PNG to a temporary directory, prints the render times (not
// asserted), and checks that each of the 8 balls projects inside the left
// image and that its centre pixel shows the ball, not what lies in front of
// it: the ball's colour within 40 grey levels a channel of its albedo times
// the light at the point facing the camera. Label "system".
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <string>
#include <thread>

#include <Eigen/Geometry>
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include "datasets/rig_config.h"
#include "datasets/scene_config.h"
#include "datasets/scene_renderer.h"

namespace mmcal {
namespace {

const std::string kConfigs = std::string(MMCAL_SOURCE_DIR) + "/configs";

// Grey levels a ball's centre pixel may be off its expected colour, per
// channel: covers the noise (1.5), the shading's change over the pixel and
// the 2 x 2 samples' spread over a ~10 px ball.
constexpr double kBallColourTolerance = 40.0;

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since)
      .count();
}

TEST(RenderSceneImage, LabBallsAreSeenByTheLeftCamera) {
  const RigConfig rig = LoadRig(kConfigs + "/rig_paper.yaml");
  const SceneConfig config =
      LoadSceneConfig(kConfigs + "/scenes/lab_static.yaml", rig);
  const Scene& scene = config.scene;
  const Rigid3d world_from_left =
      config.world_from_cloud * Inverse(rig.left_from_cloud);
  const Rigid3d left_from_world = Inverse(world_from_left);
  const Rigid3d right_from_world = rig.stereo.right_from_left * left_from_world;
  const SceneRenderOptions options;  // the defaults the simulator uses

  const auto t_left = std::chrono::steady_clock::now();
  const cv::Mat left =
      RenderSceneImage(scene, rig.stereo.left, left_from_world, options);
  const double left_s = Seconds(t_left);
  const auto t_right = std::chrono::steady_clock::now();
  const cv::Mat right =
      RenderSceneImage(scene, rig.stereo.right, right_from_world, options);
  const double right_s = Seconds(t_right);
  std::printf(
      "rendered %d x %d, %d samples a pixel, shadows %s, on %u threads: left "
      "%.2f s, right %.2f s\n",
      left.cols, left.rows, options.samples_per_pixel,
      options.shadows ? "on" : "off", std::thread::hardware_concurrency(),
      left_s, right_s);

  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / "mmcal_scene_renderer_lab";
  std::filesystem::create_directories(dir);
  for (const auto& [name, image] :
       {std::pair{"left.png", &left}, std::pair{"right.png", &right}}) {
    const std::string path = (dir / name).string();
    ASSERT_TRUE(cv::imwrite(path, *image)) << path;
    std::printf("wrote %s\n", path.c_str());
  }

  // The balls: inside the left image, and the camera sees each one's front.
  ASSERT_EQ(scene.spheres.size(), 8u);
  const Eigen::Vector3d camera_in_world = world_from_left.translation;
  const Eigen::Vector3d l = options.light_direction_in_world.normalized();
  Scene solids = scene;  // what casts shadows (rectangles do not)
  solids.rectangles.clear();
  for (size_t i = 0; i < scene.spheres.size(); ++i) {
    const Sphere& ball = scene.spheres[i];
    const std::optional<Eigen::Vector2d> uv =
        rig.stereo.left.Project(left_from_world * ball.centre_in_world);
    ASSERT_TRUE(uv.has_value()) << "ball " << i << " behind the left camera";
    const int u = static_cast<int>(std::lround(uv->x()));
    const int v = static_cast<int>(std::lround(uv->y()));
    EXPECT_TRUE(u >= 0 && v >= 0 && u < left.cols && v < left.rows)
        << "ball " << i << " projects outside the left image at (" << uv->x()
        << ", " << uv->y() << ")";
    if (!(u >= 0 && v >= 0 && u < left.cols && v < left.rows)) continue;
    // Geometry: the ray through the centre meets this ball first.
    const Eigen::Vector3d to_ball =
        (ball.centre_in_world - camera_in_world).normalized();
    const std::optional<Hit> hit = Intersect(scene, camera_in_world, to_ball);
    ASSERT_TRUE(hit.has_value());
    EXPECT_TRUE(hit->kind == PrimitiveKind::kSphere &&
                hit->index == static_cast<int>(i))
        << "ball " << i << " is hidden by another primitive";
    // Colour: the point facing the camera, lit unless a solid shadows it.
    const Eigen::Vector3d normal = -to_ball;
    const Eigen::Vector3d front = ball.centre_in_world + ball.radius_m * normal;
    const double cos_light = std::max(0.0, normal.dot(l));
    const bool shadowed =
        cos_light > 0 && Intersect(solids, front + 1e-6 * normal, l);
    const Eigen::Vector3d expected_rgb =
        255.0 * scene.materials[ball.material].rgb *
        (options.ambient +
         (shadowed ? 0.0 : options.light_intensity * cos_light));
    const cv::Vec3b bgr = left.at<cv::Vec3b>(v, u);
    std::printf(
        "ball %zu (%s) at (%.1f, %.1f)%s: rgb (%d, %d, %d), expected (%.0f, "
        "%.0f, %.0f)\n",
        i, scene.materials[ball.material].name.c_str(), uv->x(), uv->y(),
        shadowed ? " in shadow" : "", bgr[2], bgr[1], bgr[0], expected_rgb.x(),
        expected_rgb.y(), expected_rgb.z());
    for (int ch = 0; ch < 3; ++ch) {
      EXPECT_NEAR(bgr[ch], expected_rgb(2 - ch), kBallColourTolerance)
          << "ball " << i << " channel "
          << "bgr"[ch];
    }
  }
}

}  // namespace
}  // namespace mmcal
