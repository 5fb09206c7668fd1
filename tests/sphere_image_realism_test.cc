// The balls of configs/scenes/lab_static.yaml found in scene images rendered
// with camera realism (datasets/camera_realism.h; docs/dataset-format.md,
// "Camera realism"): lens blur, defocus, photon noise at 4x gain,
// vignetting, the tone curve and JPEG, the MYNT EYE D1000 values of that
// page. The balls are detected with PingPongBallOptions() and the scene's
// known radius and compared with the truth as in
// tests/sphere_image_lab_test.cc: each scene sphere's centre mapped into the
// left camera by left_from_cloud * Inverse(world_from_cloud), into the right
// by right_from_left, and projected through the true lenses of
// configs/rig_paper.yaml. Figures: docs/sphere-detection-image.md,
// "Camera realism".
//
// In CI: every effect together (one pair; 7 s with its detection on two
// busy cores). By hand
// (--gtest_also_run_disabled_tests): each effect on its own, a table
// (MMCAL_EFFECTS=jpeg,gamma+jpeg chooses the effects; MMCAL_PRINT_BALLS,
// MMCAL_PRINT_REJECTED, MMCAL_PRINT_COLOURS print each ball's error, the
// rejections, the HSV the cues see; MMCAL_VARIANT=no_unmix, grey or
// optics=SIGMA changes the options; MMCAL_REALISM_SCENE=lab_wide another
// scene of configs/scenes), where JPEG puts a chroma edge, and
// the ChromaDetailRatio of image files (MMCAL_RATIO_FILES=a.png,b.png).
//
// Frames: left, right (camera frames of the rig); units: px, metres.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "calib/spheres/sphere_image.h"
#include "datasets/rig_config.h"
#include "datasets/scene_config.h"
#include "datasets/scene_renderer.h"
#include "solvers/extrinsic_pipeline.h"
#include "tests/realism_effects.h"

namespace mmcal {
namespace {

constexpr uint32_t kLeftSeed = 11, kRightSeed = 12;  // sensor noise
// A detection belongs to a ball when its centre image point lies within
// this of the ball's true projection (tests/sphere_image_lab_test.cc).
constexpr double kMatchRadiusPx = 3.0;
// The centre image point's error, each ball and image, on the realistic
// images: the clean lab's tolerance (tests/sphere_image_lab_test.cc:
// 0.3 px, the target of docs/method.md, "Targets"), not set on these
// images. Measured: 0.258 px at most, RMS 0.149 px (clean: 0.111 px,
// 0.059 px); before the tone curve was modelled no ball was found
// (docs/sphere-detection-image.md, "Camera realism").
constexpr double kRealisticCentreTolerancePx = 0.3;

struct RealisticLab {
  RigConfig rig;
  SceneConfig scene;
  double ball_radius_m = 0.0;
  std::vector<Eigen::Vector3d> balls_in_left;
  cv::Mat left, right;
};

// The scene of configs/scenes named `scene_name` (empty: MMCAL_REALISM_SCENE,
// by hand, or lab_static) rendered through `realism`.
RealisticLab MakeRealisticLab(const CameraRealism& realism,
                              std::string scene_name = "") {
  namespace fs = std::filesystem;
  RealisticLab lab;
  const fs::path configs = fs::path(MMCAL_SOURCE_DIR) / "configs";
  lab.rig = LoadRig((configs / "rig_paper.yaml").string());
  if (scene_name.empty()) {
    const char* scene = std::getenv("MMCAL_REALISM_SCENE");
    scene_name = scene ? scene : "lab_static";
  }
  lab.scene = LoadSceneConfig(
      (configs / "scenes" / (scene_name + ".yaml")).string(), lab.rig);
  lab.ball_radius_m = lab.scene.scene.spheres.at(0).radius_m;
  const Rigid3d left_from_world =
      lab.rig.left_from_cloud * Inverse(lab.scene.world_from_cloud);
  const Rigid3d right_from_world =
      lab.rig.stereo.right_from_left * left_from_world;
  for (const Sphere& s : lab.scene.scene.spheres) {
    lab.balls_in_left.push_back(left_from_world * s.centre_in_world);
  }
  SceneRenderOptions render;  // simulate.cc's defaults
  render.num_threads = 2;
  render.realism = realism;
  render.seed = kLeftSeed;
  lab.left = RenderSceneImage(lab.scene.scene, lab.rig.stereo.left,
                              left_from_world, render);
  render.seed = kRightSeed;
  lab.right = RenderSceneImage(lab.scene.scene, lab.rig.stereo.right,
                               right_from_world, render);
  return lab;
}

// Each ball's centre error in one image (px; NaN: missed), and the
// detector's rejections.
struct BallErrors {
  std::vector<double> error_px;
  int found = 0;
  int false_positives = 0;
  std::vector<std::string> rejected;
  double image_gamma = 1.0;
  double nees_sum = 0.0;  // of the found balls' centre image points, 2 dof
};

BallErrors ErrorsInImage(const cv::Mat& image, const CameraIntrinsics& camera,
                         const Rigid3d& cam_from_left,
                         const std::vector<Eigen::Vector3d>& balls_in_left,
                         const SphereImageOptions& options) {
  const SphereDetectionResult r = DetectSpheres(image, camera, options);
  BallErrors out;
  out.rejected = r.rejected;
  out.image_gamma = r.image_gamma;
  std::vector<bool> used(r.detections.size(), false);
  for (const Eigen::Vector3d& b : balls_in_left) {
    const Eigen::Vector2d truth_px = *camera.Project(cam_from_left * b);
    double best = kMatchRadiusPx;
    int match = -1;
    for (size_t d = 0; d < r.detections.size(); ++d) {
      const double e = (r.detections[d].fit.centre_px - truth_px).norm();
      if (e < best) {
        best = e;
        match = static_cast<int>(d);
      }
    }
    out.error_px.push_back(match < 0 ? std::nan("") : best);
    if (match >= 0) {
      const SphereImageFit& fit = r.detections[match].fit;
      const Eigen::Vector2d e = fit.centre_px - truth_px;
      out.nees_sum += e.dot(fit.centre_covariance_px2.inverse() * e);
    }
    if (match >= 0 && std::getenv("MMCAL_PRINT_BALLS") != nullptr) {
      const SphereImageFit& fit = r.detections[match].fit;
      const Eigen::Vector2d e = fit.centre_px - truth_px;
      std::printf(
          "    (%6.1f, %5.1f) %-6s %-14s err %+.3f %+.3f  rms %.3f  "
          "inl %d/%zu\n",
          truth_px.x(), truth_px.y(), r.detections[match].cue_name.c_str(),
          SphereEdgeModelName(fit.edge_model), e.x(), e.y(), fit.cone_rms_px,
          fit.num_inliers, fit.edge_points_px.size());
    }
    if (match >= 0) {
      used[match] = true;
      ++out.found;
    }
  }
  for (size_t d = 0; d < used.size(); ++d) {
    if (used[d]) continue;
    ++out.false_positives;
    if (std::getenv("MMCAL_PRINT_BALLS") != nullptr) {
      const SphereImageFit& fit = r.detections[d].fit;
      std::printf("    false: (%6.1f, %5.1f) %-6s r %.1f px rms %.3f inl %d\n",
                  fit.centre_px.x(), fit.centre_px.y(),
                  r.detections[d].cue_name.c_str(),
                  fit.ellipse_undistorted.semi_major_px, fit.cone_rms_px,
                  fit.num_inliers);
    }
  }
  return out;
}

struct PairErrors {
  BallErrors left, right;
  double rms_px = 0.0, max_px = 0.0;
};

PairErrors ErrorsInPair(const RealisticLab& lab,
                        const SphereImageOptions& options) {
  PairErrors p;
  p.left = ErrorsInImage(lab.left, lab.rig.stereo.left, Rigid3d(),
                         lab.balls_in_left, options);
  p.right =
      ErrorsInImage(lab.right, lab.rig.stereo.right,
                    lab.rig.stereo.right_from_left, lab.balls_in_left, options);
  double sq = 0.0;
  int n = 0;
  for (const BallErrors* b : {&p.left, &p.right}) {
    for (double e : b->error_px) {
      if (std::isnan(e)) continue;
      sq += e * e;
      p.max_px = std::max(p.max_px, e);
      ++n;
    }
  }
  p.rms_px = n > 0 ? std::sqrt(sq / n) : std::nan("");
  return p;
}

void PrintPair(const std::string& name, const PairErrors& p) {
  std::printf(
      "%-16s left %d/%zu right %d/%zu  false %d+%d  RMS %.3f px  "
      "max %.3f px  gamma %.1f/%.1f  rejected %zu/%zu\n",
      name.c_str(), p.left.found, p.left.error_px.size(), p.right.found,
      p.right.error_px.size(), p.left.false_positives, p.right.false_positives,
      p.rms_px, p.max_px, p.left.image_gamma, p.right.image_gamma,
      p.left.rejected.size(), p.right.rejected.size());
  if (std::getenv("MMCAL_PRINT_REJECTED") == nullptr) return;
  for (const BallErrors* b : {&p.left, &p.right}) {
    for (const std::string& why : b->rejected) {
      std::printf("    rejected: %s\n", why.c_str());
    }
  }
}

// Diagnostic: the HSV (image blurred by 1.5 px, as the cues see it) at
// each ball's centre and the median over a ring at 1.6 radii in the left
// image.
void PrintBallColours(const RealisticLab& lab) {
  cv::Mat blurred, hsv;
  cv::GaussianBlur(lab.left, blurred, cv::Size(), 1.5, 1.5,
                   cv::BORDER_REPLICATE);
  cv::cvtColor(blurred, hsv, cv::COLOR_BGR2HSV_FULL);
  const CameraIntrinsics& cam = lab.rig.stereo.left;
  for (const Eigen::Vector3d& b : lab.balls_in_left) {
    const Eigen::Vector2d c = *cam.Project(b);
    const double r_px = cam.fx() * lab.ball_radius_m / b.z();
    auto at = [&](double u, double v) {
      const cv::Vec3b x = hsv.at<cv::Vec3b>(static_cast<int>(std::lround(v)),
                                            static_cast<int>(std::lround(u)));
      return Eigen::Vector3d(x[0] * 360.0 / 256.0, x[1] / 255.0, x[2] / 255.0);
    };
    const Eigen::Vector3d in = at(c.x(), c.y());
    std::vector<double> hs, ss, vs;
    for (int k = 0; k < 16; ++k) {
      const double a = 2 * M_PI * k / 16;
      const Eigen::Vector3d o = at(c.x() + 1.6 * r_px * std::cos(a),
                                   c.y() + 1.6 * r_px * std::sin(a));
      hs.push_back(o.x());
      ss.push_back(o.y());
      vs.push_back(o.z());
    }
    std::sort(ss.begin(), ss.end());
    std::sort(vs.begin(), vs.end());
    std::printf(
        "    ball (%6.1f, %5.1f) r %.1f: in H %5.1f S %.3f V %.3f; "
        "ring S %.3f-%.3f V %.3f-%.3f\n",
        c.x(), c.y(), r_px, in.x(), in.y(), in.z(), ss.front(), ss.back(),
        vs.front(), vs.back());
  }
}

TEST(SphereImageRealism, EveryBallFoundThroughTheD1000Realism) {
  const RealisticLab lab = MakeRealisticLab(D1000Realism());
  const PairErrors p =
      ErrorsInPair(lab, PingPongBallOptions(lab.ball_radius_m));
  PrintPair("all", p);
  // Printed, not asserted: the 0.03 px floor of PingPongBallOptions() was
  // measured on clean images (docs/sphere-detection-image.md).
  const int found = p.left.found + p.right.found;
  if (found > 0) {
    std::printf("mean NEES of the centre image points %.2f over %d (2 dof)\n",
                (p.left.nees_sum + p.right.nees_sum) / found, found);
  }
  const char* names[2] = {"left", "right"};
  const BallErrors* images[2] = {&p.left, &p.right};
  for (int k = 0; k < 2; ++k) {
    EXPECT_EQ(images[k]->false_positives, 0) << names[k];
    for (size_t b = 0; b < images[k]->error_px.size(); ++b) {
      const double e = images[k]->error_px[b];
      EXPECT_FALSE(std::isnan(e)) << names[k] << " ball " << b << " missed";
      if (!std::isnan(e)) {
        EXPECT_LT(e, kRealisticCentreTolerancePx) << names[k] << " ball " << b;
      }
    }
  }
}

// The pair's one encoding (DetectImageBalls): on lab_wide without JPEG,
// the right image alone has more detections linearised with gamma 1 than
// with its true 2.2 (9 false ones on the lit walls against 6 balls;
// measured 2026-12-24, docs/sphere-detection-image.md, "Camera realism"),
// but they do not pair up with the left image's. Every ball must be matched
// under the true tone curve, each matched centre within the realistic
// tolerance in both images, and no false match.
TEST(SphereImageRealism, ThePairTakesTheEncodingItsMatchesAgreeOn) {
  const RealisticLab lab = MakeRealisticLab(Effects("all-jpeg"), "lab_wide");
  const CameraRealism truth = Effects("all-jpeg");
  const ImageBalls balls = DetectImageBalls(
      lab.left, lab.right, lab.rig.stereo,
      ExtrinsicPipelineOptions::PingPongBalls(lab.ball_radius_m));
  EXPECT_EQ(balls.left.image_gamma, truth.gamma);
  EXPECT_EQ(balls.right.image_gamma, truth.gamma);
  ASSERT_EQ(balls.stereo.matches.size(), lab.balls_in_left.size());
  for (const StereoSphereMatch& m : balls.stereo.matches) {
    const Eigen::Vector2d left_px = balls.left.detections[m.left].fit.centre_px;
    const Eigen::Vector2d right_px =
        balls.right.detections[m.right].fit.centre_px;
    double best_px = kMatchRadiusPx;
    for (const Eigen::Vector3d& b : lab.balls_in_left) {
      const Eigen::Vector2d truth_left = *lab.rig.stereo.left.Project(b);
      const Eigen::Vector2d truth_right =
          *lab.rig.stereo.right.Project(lab.rig.stereo.right_from_left * b);
      best_px = std::min(best_px, std::max((left_px - truth_left).norm(),
                                           (right_px - truth_right).norm()));
    }
    EXPECT_LT(best_px, kRealisticCentreTolerancePx)
        << "match at left (" << left_px.x() << ", " << left_px.y() << ")";
  }
}

// By hand: the chroma detail ratio of image files (MMCAL_RATIO_FILES, a
// comma-separated list).
TEST(SphereImageRealism, DISABLED_ChromaDetailOfFiles) {
  const char* files = std::getenv("MMCAL_RATIO_FILES");
  if (files == nullptr) GTEST_SKIP() << "MMCAL_RATIO_FILES not set";
  std::stringstream list(files);
  for (std::string f; std::getline(list, f, ',');) {
    const cv::Mat image = cv::imread(f, cv::IMREAD_COLOR);
    if (image.empty()) continue;
    std::printf("%s: chroma detail ratio %.3f\n", f.c_str(),
                ChromaDetailRatio(image));
  }
}

// By hand: where JPEG 90 (OpenCV) puts a blurred chroma edge (equal luma
// on both sides) and a luma edge: the 50 % crossing of each channel along
// u and along v, for edge positions at quarter pixels.
TEST(SphereImageRealism, DISABLED_JpegEdgePositions) {
  for (int axis = 0; axis < 2; ++axis) {
    for (double edge = 32.0; edge < 34.0; edge += 0.25) {
      cv::Mat img(64, 64, CV_8UC3);
      const double sigma = 1.0;
      for (int v = 0; v < 64; ++v) {
        for (int u = 0; u < 64; ++u) {
          const double x = (axis == 0 ? u : v) - edge;
          const double t = 0.5 * std::erfc(-x / (sigma * std::sqrt(2.0)));
          // Orange (B 20, G 110, R 230) to beige of about the same luma.
          const cv::Vec3d a(20, 110, 230), b(150, 140, 145);
          const cv::Vec3d c = a * (1 - t) + b * t;
          img.at<cv::Vec3b>(v, u) = cv::Vec3b(cv::saturate_cast<uint8_t>(c[0]),
                                              cv::saturate_cast<uint8_t>(c[1]),
                                              cv::saturate_cast<uint8_t>(c[2]));
        }
      }
      std::vector<uint8_t> buf;
      cv::imencode(".jpg", img, buf, {cv::IMWRITE_JPEG_QUALITY, 90});
      const cv::Mat dec = cv::imdecode(buf, cv::IMREAD_COLOR);
      std::printf("axis %s edge %.2f: crossings B G R", axis == 0 ? "u" : "v",
                  edge);
      for (int c = 0; c < 3; ++c) {
        const double lo = img.at<cv::Vec3b>(20, 20)[c];
        const double hi = img.at<cv::Vec3b>(44, 44)[c];
        const double half = 0.5 * (lo + hi);
        double cross = std::nan("");
        for (int k = 20; k < 44; ++k) {
          const double p0 = axis == 0 ? dec.at<cv::Vec3b>(32, k)[c]
                                      : dec.at<cv::Vec3b>(k, 32)[c];
          const double p1 = axis == 0 ? dec.at<cv::Vec3b>(32, k + 1)[c]
                                      : dec.at<cv::Vec3b>(k + 1, 32)[c];
          if ((p0 - half) * (p1 - half) <= 0 && p0 != p1) {
            cross = k + (half - p0) / (p1 - p0);
            break;
          }
        }
        std::printf(" %+.3f", cross - edge);
      }
      std::printf("\n");
    }
  }
}

// By hand: each effect alone, the table of docs/sphere-detection-image.md.
TEST(SphereImageRealism, DISABLED_EachEffectAlone) {
  const std::vector<std::string> names =
      EffectSetsFromEnv({"none", "lens_blur", "defocus", "photon", "vignetting",
                         "gamma", "jpeg", "all"});
  for (const std::string& name : names) {
    const auto t0 = std::chrono::steady_clock::now();
    const RealisticLab lab = MakeRealisticLab(Effects(name));
    const double render_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0)
            .count();
    for (const std::vector<double>& gammas :
         std::vector<std::vector<double>>{{1.0}, {2.2}, {1.0, 2.2}}) {
      SphereImageOptions options = PingPongBallOptions(lab.ball_radius_m);
      options.image_gammas = gammas;
      if (const char* v = std::getenv("MMCAL_VARIANT")) {
        const std::string variant = v;
        if (variant == "no_unmix") options.edge_unmixing = false;
        if (variant == "grey") options.colour_edges = false;
        if (variant.rfind("optics=", 0) == 0) {
          options.optics_blur_sigma_px = std::stod(variant.substr(7));
        }
      }
      PrintPair(name + " g" + std::to_string(gammas.front()).substr(0, 3) +
                    (gammas.size() > 1 ? "+" : ""),
                ErrorsInPair(lab, options));
    }
    if (std::getenv("MMCAL_PRINT_COLOURS")) PrintBallColours(lab);
    std::printf("    chroma detail ratio %.3f left, %.3f right\n",
                ChromaDetailRatio(lab.left), ChromaDetailRatio(lab.right));
    std::printf("    render %.2f s\n", render_s);
  }
}

}  // namespace
}  // namespace mmcal
