#include "solvers/stereo_calibration.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <sstream>
#include <type_traits>

#include <ceres/ceres.h>
#include <ceres/manifold.h>
#include <ceres/product_manifold.h>
#include <glog/logging.h>

#include "calib/camera/camera_io.h"
#include "calib/camera/camera_model.h"
#include "calib/camera/target.h"
#include "calib/camera/zhang.h"
#include "calib/core/stats.h"
#include "residuals/board_reprojection.h"
#include "solvers/solver_common.h"

namespace mmcal {
namespace {

using Model = BrownConradyModel;

constexpr const char* kIntrinsicNames[9] = {"fx", "fy", "cx", "cy", "k1",
                                            "k2", "p1", "p2", "k3"};
constexpr const char* kIntrinsicUnits[9] = {"px", "px", "px", "px", "",
                                            "",   "",   "",   ""};

// Indices of the intrinsics the config holds constant.
std::vector<int> FixedIntrinsics(const StereoCalibrationConfig& c) {
  std::vector<int> fixed;
  if (!c.estimate_tangential) {
    fixed.push_back(Model::kP1);
    fixed.push_back(Model::kP2);
  }
  if (!c.estimate_k3) fixed.push_back(Model::kK3);
  return fixed;
}

std::vector<int> FreeIntrinsics(const StereoCalibrationConfig& c) {
  const std::vector<int> fixed = FixedIntrinsics(c);
  std::vector<int> free;
  for (int i = 0; i < Model::kNumParams; ++i) {
    if (std::find(fixed.begin(), fixed.end(), i) == fixed.end())
      free.push_back(i);
  }
  return free;
}

constexpr const char* kBoardWarpNames[2] = {"board_warp_x", "board_warp_y"};

// Each corner's warp basis (calib/camera/target.h), by corner id.
std::vector<Eigen::Vector2d> BoardWarpBases(
    const std::vector<Eigen::Vector3d>& corners_in_board) {
  std::vector<Eigen::Vector2d> bases;
  if (corners_in_board.empty()) return bases;
  const BoardWarpShape shape(corners_in_board);
  for (const Eigen::Vector3d& p : corners_in_board) {
    bases.push_back(shape.Basis(p.x(), p.y()));
  }
  return bases;
}

// One corner observation and where it lives.
struct CornerRef {
  int view = 0;
  bool right = false;
  int index = 0;  // into the view's CornerObservations
  bool inlier = true;
};

// The pieces of one stereo problem, owned here; the ceres::Problem is rebuilt
// per solve (the inlier set changes) over the same parameter memory.
struct StereoState {
  std::array<double, 9> left{};
  std::array<double, 9> right{};
  std::array<double, 7> right_from_left{};
  std::vector<std::array<double, 7>> left_from_board;
  std::vector<bool> pose_valid;
  std::array<double, 2> board_warp{};  // w_x, w_y (m); 0 unless estimated
};

void SetIntrinsicsManifold(ceres::Problem* problem, double* block,
                           const StereoCalibrationConfig& config) {
  const std::vector<int> fixed = FixedIntrinsics(config);
  if (!fixed.empty()) {
    problem->SetManifold(block,
                         new ceres::SubsetManifold(Model::kNumParams, fixed));
  }
}

// The cost functions of the residual blocks the solves add: the analytic
// Jacobians for the Brown-Conrady model (residuals/board_reprojection.h),
// autodiff for any other.
template <typename CameraModel>
ceres::CostFunction* BoardCost(const Eigen::Vector2d& observed_px,
                               const Eigen::Vector3d& corner_in_board,
                               const Eigen::Vector2d& warp_basis) {
  if constexpr (std::is_same_v<CameraModel, BrownConradyModel>) {
    return new BoardReprojectionAnalytic(observed_px, corner_in_board,
                                         warp_basis);
  } else {
    return BoardReprojectionError<CameraModel>::Create(
        observed_px, corner_in_board, warp_basis);
  }
}

template <typename CameraModel>
ceres::CostFunction* ChainedBoardCost(const Eigen::Vector2d& observed_px,
                                      const Eigen::Vector3d& corner_in_board,
                                      const Eigen::Vector2d& warp_basis) {
  if constexpr (std::is_same_v<CameraModel, BrownConradyModel>) {
    return new ChainedBoardReprojectionAnalytic(observed_px, corner_in_board,
                                                warp_basis);
  } else {
    return ChainedBoardReprojectionError<CameraModel>::Create(
        observed_px, corner_in_board, warp_basis);
  }
}

// Mono bundle adjustment of one camera over the views it saw (initialiser).
void RefineMono(const std::vector<Eigen::Vector3d>& corners_in_board,
                const std::vector<Eigen::Vector2d>& warp_bases,
                const std::vector<const CornerObservations*>& obs,
                const StereoCalibrationConfig& config,
                const StereoCalibrationOptions& options,
                const std::string& loss_name, int max_iterations,
                double* intrinsics,
                std::vector<std::array<double, 7>>* cam_from_board) {
  ceres::Problem problem;
  std::array<double, 2> flat_board{};  // the initialiser takes it flat
  for (size_t v = 0; v < obs.size(); ++v) {
    double* pose = (*cam_from_board)[v].data();
    for (size_t k = 0; k < obs[v]->size(); ++k) {
      const int id = obs[v]->corner_ids[k];
      problem.AddResidualBlock(
          BoardCost<Model>(obs[v]->pixels[k], corners_in_board[id],
                           warp_bases[id]),
          MakeLoss(loss_name, options.loss_scale_px), intrinsics, pose,
          flat_board.data());
    }
    problem.SetManifold(pose, new PoseManifold);
  }
  if (problem.HasParameterBlock(flat_board.data())) {
    problem.SetParameterBlockConstant(flat_board.data());
  }
  SetIntrinsicsManifold(&problem, intrinsics, config);
  ceres::Solver::Options solver_options;
  solver_options.linear_solver_type = ceres::DENSE_SCHUR;
  solver_options.max_num_iterations = max_iterations;
  solver_options.num_threads = options.num_threads;
  ceres::Solver::Summary summary;
  ceres::Solve(solver_options, &problem, &summary);
  VLOG(2) << "mono init: fx " << intrinsics[0] << " k1 " << intrinsics[4]
          << " cost " << summary.initial_cost << " -> " << summary.final_cost
          << " " << summary.BriefReport();
}

// Closed-form + PnP + mono BA for one camera. Returns false with a reason.
bool InitialiseCamera(const std::vector<Eigen::Vector3d>& corners_in_board,
                      const std::vector<Eigen::Vector2d>& warp_bases,
                      const std::vector<const CornerObservations*>& obs,
                      int width, int height,
                      const StereoCalibrationConfig& config,
                      const StereoCalibrationOptions& options,
                      double* intrinsics,
                      std::vector<std::array<double, 7>>* cam_from_board,
                      std::string* why) {
  std::vector<Eigen::Matrix3d, Eigen::aligned_allocator<Eigen::Matrix3d>> hs;
  for (const CornerObservations* o : obs) {
    if (auto h = BoardToImageHomography(corners_in_board, *o)) hs.push_back(*h);
  }
  std::optional<Eigen::Matrix3d> k = ZhangIntrinsics(hs, width, height);
  if (!k) {
    *why =
        "Zhang's closed form found no camera matrix (are all board poses "
        "parallel to the image?)";
    return false;
  }
  VLOG(2) << "zhang K " << k->row(0) << " " << k->row(1);
  std::fill(intrinsics, intrinsics + Model::kNumParams, 0.0);
  intrinsics[Model::kFx] = (*k)(0, 0);
  intrinsics[Model::kFy] = (*k)(1, 1);
  intrinsics[Model::kCx] = (*k)(0, 2);
  intrinsics[Model::kCy] = (*k)(1, 2);
  // Poses by PnP and a mono bundle adjustment (least squares, which
  // converges from far), twice: the first pass starts from a lens without
  // distortion and only needs to get near (a few iterations), the second
  // restarts every pose by PnP with the refined lens, so a view whose first
  // pose fell into the planar ambiguity or a poor minimum starts again from a
  // good one. The joint solve that follows applies the robust loss.
  constexpr int kFirstPassIterations = 8;
  cam_from_board->assign(obs.size(), {});
  for (int pass = 0; pass < 2; ++pass) {
    CameraIntrinsics camera;
    std::copy(intrinsics, intrinsics + Model::kNumParams,
              camera.params.begin());
    for (size_t v = 0; v < obs.size(); ++v) {
      std::optional<Rigid3d> pose =
          BoardPoseFromCorners(camera, corners_in_board, *obs[v]);
      if (!pose) {
        *why = "PnP failed on a view";
        return false;
      }
      (*cam_from_board)[v] = pose->ToParams();
    }
    RefineMono(corners_in_board, warp_bases, obs, config, options, "trivial",
               pass == 0 ? kFirstPassIterations : options.max_iterations,
               intrinsics, cam_from_board);
  }
  return true;
}

// The upper median (for an even count the larger of the two middle values),
// as the initialisation and the first rejection round have always taken it;
// calib/core/stats.h's Median averages the two middle values, which would
// move every result in its last digits.
double UpperMedian(std::vector<double> x) {
  std::nth_element(x.begin(), x.begin() + x.size() / 2, x.end());
  return x[x.size() / 2];
}

// The views each camera can use: at least min_corners_per_view corners.
struct UsableViews {
  std::vector<int> left;
  std::vector<int> right;
};

// Selects the usable views and counts them into the summary.
UsableViews SelectViews(const std::vector<StereoView>& views,
                        const StereoCalibrationOptions& options,
                        StereoCalibrationSummary* summary) {
  UsableViews usable;
  for (size_t v = 0; v < views.size(); ++v) {
    if (static_cast<int>(views[v].left.size()) >= options.min_corners_per_view)
      usable.left.push_back(v);
    if (static_cast<int>(views[v].right.size()) >= options.min_corners_per_view)
      usable.right.push_back(v);
  }
  summary->num_views_left = static_cast<int>(usable.left.size());
  summary->num_views_right = static_cast<int>(usable.right.size());
  for (int v : usable.left) {
    if (std::find(usable.right.begin(), usable.right.end(), v) !=
        usable.right.end())
      ++summary->num_views_both;
  }
  return usable;
}

// Why the counted views cannot calibrate the rig; empty when they can.
std::string ViewsRefusal(const StereoCalibrationSummary& summary,
                         const StereoCalibrationOptions& options) {
  if (summary.num_views_left < options.min_views_per_camera ||
      summary.num_views_right < options.min_views_per_camera) {
    std::ostringstream s;
    s << "too few usable views: left " << summary.num_views_left << ", right "
      << summary.num_views_right << " (need " << options.min_views_per_camera
      << " each with at least " << options.min_corners_per_view << " corners)";
    return s.str();
  }
  if (summary.num_views_both < 1) {
    return "no view shows the board to both cameras: right_from_left "
           "cannot be determined";
  }
  return "";
}

// right_from_left from the views both cameras saw (the rotation average and
// the per-axis median translation), and every usable view's left_from_board:
// the left camera's own pose, or for a right-only view the right camera's
// reached through the rig.
void InitialiseRigPoses(const UsableViews& usable, size_t num_views,
                        const std::vector<std::array<double, 7>>& left_poses,
                        const std::vector<std::array<double, 7>>& right_poses,
                        StereoState* state) {
  std::vector<Eigen::Quaterniond, Eigen::aligned_allocator<Eigen::Quaterniond>>
      qs;
  std::vector<double> tx, ty, tz;
  state->left_from_board.assign(num_views, {});
  state->pose_valid.assign(num_views, false);
  for (size_t a = 0; a < usable.left.size(); ++a) {
    state->left_from_board[usable.left[a]] = left_poses[a];
    state->pose_valid[usable.left[a]] = true;
    for (size_t b = 0; b < usable.right.size(); ++b) {
      if (usable.right[b] != usable.left[a]) continue;
      const Rigid3d r_from_l =
          Rigid3d::FromParams(right_poses[b].data()) *
          Inverse(Rigid3d::FromParams(left_poses[a].data()));
      qs.push_back(r_from_l.rotation);
      tx.push_back(r_from_l.translation.x());
      ty.push_back(r_from_l.translation.y());
      tz.push_back(r_from_l.translation.z());
    }
  }
  const Rigid3d right_from_left_init(
      AverageQuaternions(qs),
      Eigen::Vector3d(UpperMedian(tx), UpperMedian(ty), UpperMedian(tz)));
  state->right_from_left = right_from_left_init.ToParams();
  for (size_t b = 0; b < usable.right.size(); ++b) {
    const int v = usable.right[b];
    if (state->pose_valid[v]) continue;
    state->left_from_board[v] = (Inverse(right_from_left_init) *
                                 Rigid3d::FromParams(right_poses[b].data()))
                                    .ToParams();
    state->pose_valid[v] = true;
  }
}

// Steps 1-3 of docs/stereo-calibration.md: each camera by Zhang, PnP and a
// mono bundle adjustment, then the rig. Returns false with a reason.
bool InitialiseRig(const std::vector<Eigen::Vector3d>& corners_in_board,
                   const std::vector<Eigen::Vector2d>& warp_bases,
                   const std::vector<StereoView>& views,
                   const UsableViews& usable, int left_width, int left_height,
                   int right_width, int right_height,
                   const StereoCalibrationConfig& config,
                   const StereoCalibrationOptions& options, StereoState* state,
                   std::string* why) {
  std::vector<const CornerObservations*> left_obs, right_obs;
  for (int v : usable.left) left_obs.push_back(&views[v].left);
  for (int v : usable.right) right_obs.push_back(&views[v].right);
  std::vector<std::array<double, 7>> left_poses, right_poses;
  std::string camera_why;
  if (!InitialiseCamera(corners_in_board, warp_bases, left_obs, left_width,
                        left_height, config, options, state->left.data(),
                        &left_poses, &camera_why)) {
    *why = "left camera: " + camera_why;
    return false;
  }
  if (!InitialiseCamera(corners_in_board, warp_bases, right_obs, right_width,
                        right_height, config, options, state->right.data(),
                        &right_poses, &camera_why)) {
    *why = "right camera: " + camera_why;
    return false;
  }
  InitialiseRigPoses(usable, views.size(), left_poses, right_poses, state);
  return true;
}

// Every corner observation of the usable views, all inliers.
std::vector<CornerRef> CollectCorners(const std::vector<StereoView>& views,
                                      const UsableViews& usable) {
  std::vector<CornerRef> corners;
  for (int v : usable.left) {
    for (size_t k = 0; k < views[v].left.size(); ++k)
      corners.push_back({v, false, (int)k, true});
  }
  for (int v : usable.right) {
    for (size_t k = 0; k < views[v].right.size(); ++k)
      corners.push_back({v, true, (int)k, true});
  }
  return corners;
}

// The joint problem over the state's parameter memory, in the named steps
// of a bundle adjuster: residual blocks of the inlier corners, manifolds,
// solve. The ceres::Problem is rebuilt per solve (the inlier set changes);
// the last one is kept for the covariance.
class StereoAdjuster {
 public:
  StereoAdjuster(const std::vector<Eigen::Vector3d>& corners_in_board,
                 const std::vector<Eigen::Vector2d>& warp_bases,
                 const std::vector<StereoView>& views,
                 const StereoCalibrationConfig& config,
                 const StereoCalibrationOptions& options, StereoState* state)
      : corners_in_board_(corners_in_board),
        warp_bases_(warp_bases),
        views_(views),
        config_(config),
        options_(options),
        state_(state),
        solver_options_(SolverOptions(options)) {}

  // Builds the problem over the inliers of `corners` with `loss` and solves
  // it; its iterations are added to summary->iterations.
  void Solve(const std::vector<CornerRef>& corners, const std::string& loss,
             StereoCalibrationSummary* summary) {
    problem_ = std::make_unique<ceres::Problem>();
    AddResidualBlocks(corners, loss);
    SetManifolds();
    ceres::Solve(solver_options_, problem_.get(), &ceres_summary_);
    summary->iterations += static_cast<int>(ceres_summary_.iterations.size());
    VLOG(1) << "joint solve (" << loss << "): " << ceres_summary_.BriefReport()
            << ", " << ceres_summary_.total_time_in_seconds
            << " s (preprocessor "
            << ceres_summary_.preprocessor_time_in_seconds << " s, jacobians "
            << ceres_summary_.jacobian_evaluation_time_in_seconds
            << " s, linear solver "
            << ceres_summary_.linear_solver_time_in_seconds << " s)";
  }

  // The corner's pixel, its nominal board point and its warp basis.
  struct CornerObservation {
    Eigen::Vector2d pixel;
    Eigen::Vector3d in_board;
    Eigen::Vector2d warp_basis;
  };
  CornerObservation Observation(const CornerRef& c) const {
    const CornerObservations& o =
        c.right ? views_[c.view].right : views_[c.view].left;
    const int id = o.corner_ids[c.index];
    return {o.pixels[c.index], corners_in_board_[id], warp_bases_[id]};
  }

  // Residual of one corner at the current parameters (pixels), its board
  // point moved by move_m in the board frame (z along the normal, on top
  // of the warp).
  Eigen::Vector2d Residual(
      const CornerRef& c,
      const Eigen::Vector3d& move_m = Eigen::Vector3d::Zero()) const {
    CornerObservation o = Observation(c);
    const double* warp = state_->board_warp.data();
    // Moved: the warp's deflection plus move_m.z(), with the basis (1, 0).
    const std::array<double, 2> deflected = {
        state_->board_warp[0] * o.warp_basis.x() +
            state_->board_warp[1] * o.warp_basis.y() + move_m.z(),
        0.0};
    if (!move_m.isZero()) {
      o.in_board.x() += move_m.x();
      o.in_board.y() += move_m.y();
      o.warp_basis = Eigen::Vector2d(1.0, 0.0);
      warp = deflected.data();
    }
    Eigen::Vector2d r;
    if (c.right) {
      ChainedBoardReprojectionError<Model> f(o.pixel, o.in_board, o.warp_basis);
      if (!f(state_->right.data(), state_->right_from_left.data(),
             state_->left_from_board[c.view].data(), warp, r.data())) {
        r.setConstant(1e6);
      }
    } else {
      BoardReprojectionError<Model> f(o.pixel, o.in_board, o.warp_basis);
      if (!f(state_->left.data(), state_->left_from_board[c.view].data(), warp,
             r.data())) {
        r.setConstant(1e6);
      }
    }
    return r;
  }

  ceres::Problem* problem() { return problem_.get(); }
  // The views with a residual block in the last problem.
  int NumViewsInProblem() const {
    return static_cast<int>(
        std::count_if(view_blocks_.begin(), view_blocks_.end(),
                      [](const auto& blocks) { return !blocks.empty(); }));
  }
  // The errors the corners share (docs/stereo-calibration.md, "Errors the
  // corners share"), as the families of ComputeModalCovarianceReport over
  // the last problem's residual blocks (*residual_blocks, by view):
  //  - "board flex": each view's board deflected along its normal by the
  //    warp's two parabolas and a twist (BoardWarpShape), 3 modes a view;
  //  - "print": each corner id's printed point moved in the board plane,
  //    the same in every view, 2 modes a corner;
  //  - "image cell": an offset common to the corners observed in one cell
  //    of a kImageCells x kImageCells grid of each camera's image (the
  //    lens model's misfit), 2 modes a cell.
  // Derivatives by central differences (pixels per metre, per pixel).
  std::vector<ErrorFamily> ErrorFamilies(
      const std::array<int, 4>& image_sizes,
      std::vector<ceres::ResidualBlockId>* residual_blocks) const {
    constexpr double kStepM = 1e-5;
    constexpr int kImageCells = 8;
    residual_blocks->clear();
    std::vector<const CornerRef*> refs;
    for (size_t v = 0; v < view_blocks_.size(); ++v) {
      for (size_t k = 0; k < view_blocks_[v].size(); ++k) {
        residual_blocks->push_back(view_blocks_[v][k]);
        refs.push_back(&view_refs_[v][k]);
      }
    }
    const int rows = 2 * static_cast<int>(refs.size());
    const int ids = static_cast<int>(corners_in_board_.size());
    const int cols[3] = {3 * static_cast<int>(views_.size()), 2 * ids,
                         2 * 2 * kImageCells * kImageCells};
    using Triplet = Eigen::Triplet<double>;
    std::vector<Triplet> entries[3];
    const auto derivative = [&](const CornerRef& c, const Eigen::Vector3d& d) {
      return ((Residual(c, kStepM * d) - Residual(c, -kStepM * d)) /
              (2.0 * kStepM))
          .eval();
    };
    for (size_t i = 0; i < refs.size(); ++i) {
      const CornerRef& c = *refs[i];
      const CornerObservation o = Observation(c);
      const int row = 2 * static_cast<int>(i);
      const Eigen::Vector2d dr_dz = derivative(c, Eigen::Vector3d::UnitZ());
      const Eigen::Vector3d flex =
          shape_.FlexModes(o.in_board.x(), o.in_board.y());
      const CornerObservations& obs =
          c.right ? views_[c.view].right : views_[c.view].left;
      const int id = obs.corner_ids[c.index];
      const Eigen::Vector2d dr_dx = derivative(c, Eigen::Vector3d::UnitX());
      const Eigen::Vector2d dr_dy = derivative(c, Eigen::Vector3d::UnitY());
      for (int axis = 0; axis < 2; ++axis) {
        for (int m = 0; m < 3; ++m) {
          entries[0].emplace_back(row + axis, 3 * c.view + m,
                                  dr_dz(axis) * flex(m));
        }
        entries[1].emplace_back(row + axis, 2 * id, dr_dx(axis));
        entries[1].emplace_back(row + axis, 2 * id + 1, dr_dy(axis));
      }
      const int w = image_sizes[c.right ? 2 : 0];
      const int h = image_sizes[c.right ? 3 : 1];
      const int cx = std::clamp(static_cast<int>(o.pixel.x() * kImageCells / w),
                                0, kImageCells - 1);
      const int cy = std::clamp(static_cast<int>(o.pixel.y() * kImageCells / h),
                                0, kImageCells - 1);
      const int cell = ((c.right ? kImageCells : 0) + cy) * kImageCells + cx;
      // residual = predicted - observed: an offset of the observation.
      entries[2].emplace_back(row, 2 * cell, -1.0);
      entries[2].emplace_back(row + 1, 2 * cell + 1, -1.0);
    }
    std::vector<ErrorFamily> families = {
        {"board flex", {}}, {"print", {}}, {"image cell", {}}};
    for (int k = 0; k < 3; ++k) {
      families[k].modes.resize(rows, cols[k]);
      families[k].modes.setFromTriplets(entries[k].begin(), entries[k].end());
    }
    return families;
  }
  // Of the last solve.
  const ceres::Solver::Summary& ceres_summary() const { return ceres_summary_; }

 private:
  static ceres::Solver::Options SolverOptions(
      const StereoCalibrationOptions& options) {
    ceres::Solver::Options solver_options;
    solver_options.linear_solver_type = ceres::DENSE_SCHUR;
    solver_options.max_num_iterations = options.max_iterations;
    solver_options.num_threads = options.num_threads;
    solver_options.minimizer_progress_to_stdout = options.verbose;
    // Tighter than Ceres's defaults so the estimate sits at the minimum to
    // well below its sigma (the NEES test checks this), looser than machine
    // precision, where the last iterations only polish digits.
    solver_options.function_tolerance = 1e-9;
    solver_options.parameter_tolerance = 1e-9;
    return solver_options;
  }

  void AddResidualBlocks(const std::vector<CornerRef>& corners,
                         const std::string& loss) {
    view_blocks_.assign(views_.size(), {});
    view_refs_.assign(views_.size(), {});
    for (const CornerRef& c : corners) {
      if (!c.inlier) continue;
      const CornerObservation o = Observation(c);
      double* pose = state_->left_from_board[c.view].data();
      double* warp = state_->board_warp.data();
      ceres::ResidualBlockId id;
      if (c.right) {
        id = problem_->AddResidualBlock(
            ChainedBoardCost<Model>(o.pixel, o.in_board, o.warp_basis),
            MakeLoss(loss, options_.loss_scale_px), state_->right.data(),
            state_->right_from_left.data(), pose, warp);
      } else {
        id = problem_->AddResidualBlock(
            BoardCost<Model>(o.pixel, o.in_board, o.warp_basis),
            MakeLoss(loss, options_.loss_scale_px), state_->left.data(), pose,
            warp);
      }
      view_blocks_[c.view].push_back(id);
      view_refs_[c.view].push_back(c);
    }
  }

  void SetManifolds() {
    for (size_t v = 0; v < views_.size(); ++v) {
      double* pose = state_->left_from_board[v].data();
      if (state_->pose_valid[v] && problem_->HasParameterBlock(pose)) {
        problem_->SetManifold(pose, new PoseManifold);
      }
    }
    problem_->SetManifold(state_->right_from_left.data(), new PoseManifold);
    SetIntrinsicsManifold(problem_.get(), state_->left.data(), config_);
    SetIntrinsicsManifold(problem_.get(), state_->right.data(), config_);
    if (!config_.estimate_board_warp &&
        problem_->HasParameterBlock(state_->board_warp.data())) {
      problem_->SetParameterBlockConstant(state_->board_warp.data());
    }
  }

  const std::vector<Eigen::Vector3d>& corners_in_board_;
  const std::vector<Eigen::Vector2d>& warp_bases_;
  const std::vector<StereoView>& views_;
  const StereoCalibrationConfig& config_;
  const StereoCalibrationOptions& options_;
  StereoState* state_;
  const ceres::Solver::Options solver_options_;
  std::unique_ptr<ceres::Problem> problem_;
  ceres::Solver::Summary ceres_summary_;
  std::vector<std::vector<ceres::ResidualBlockId>> view_blocks_;
  std::vector<std::vector<CornerRef>> view_refs_;  // in view_blocks_' order
  BoardWarpShape shape_{corners_in_board_};
};

// The per-coordinate residual variance of rejection round `round`: the
// least-squares estimate over the inliers (their count in *n_inliers); in
// the first round at most (1.4826 MAD)^2 of every corner's residual
// coordinates, which gross outliers cannot inflate.
double RejectionSigma2(const StereoAdjuster& adjuster,
                       const std::vector<CornerRef>& corners, int round,
                       int num_free_params, int* n_inliers) {
  double sum_sq = 0.0;
  *n_inliers = 0;
  for (const CornerRef& c : corners) {
    if (!c.inlier) continue;
    sum_sq += adjuster.Residual(c).squaredNorm();
    ++*n_inliers;
  }
  const int dof = 2 * *n_inliers - num_free_params;
  double sigma2 = dof > 0 ? sum_sq / dof : sum_sq / std::max(1, 2 * *n_inliers);
  if (round == 0) {
    std::vector<double> abs_coords;
    abs_coords.reserve(2 * corners.size());
    for (const CornerRef& c : corners) {
      const Eigen::Vector2d r = adjuster.Residual(c);
      abs_coords.push_back(std::abs(r.x()));
      abs_coords.push_back(std::abs(r.y()));
    }
    const double mad_sigma = 1.4826 * UpperMedian(std::move(abs_coords));
    sigma2 = std::min(sigma2, mad_sigma * mad_sigma);
  }
  return sigma2;
}

// Step 5: k-sigma rejection (mrcal's scheme) with a floor (a corner is an
// outlier when |r| > max(k sigma, outlier_floor_px)) and least-squares
// re-solves until the inlier set is stable or max_outlier_rounds. Returns
// the rounds.
int RejectOutliers(int num_free_params, const StereoCalibrationOptions& options,
                   StereoAdjuster* adjuster, std::vector<CornerRef>* corners,
                   StereoCalibrationSummary* summary) {
  int round = 0;
  for (; round <= options.max_outlier_rounds; ++round) {
    int n_inliers = 0;
    const double sigma2 = RejectionSigma2(*adjuster, *corners, round,
                                          num_free_params, &n_inliers);
    // max(k sigma, floor), squared: a floor under the k-sigma threshold so
    // that the tiny sigma of clean data does not reject clean corners.
    const double threshold2 =
        std::max(options.outlier_k_sigma * options.outlier_k_sigma * sigma2,
                 options.outlier_floor_px * options.outlier_floor_px);
    bool changed = false;
    for (CornerRef& c : *corners) {
      const bool keep = adjuster->Residual(c).squaredNorm() <= threshold2;
      if (keep != c.inlier) changed = true;
      c.inlier = keep;
    }
    VLOG(1) << "outlier round " << round << ": sigma " << std::sqrt(sigma2)
            << " px, threshold " << std::sqrt(threshold2) << " px, inliers "
            << n_inliers << ", cost " << adjuster->ceres_summary().final_cost
            << ", "
            << ceres::TerminationTypeToString(
                   adjuster->ceres_summary().termination_type);
    if (!changed && round > 0) break;
    adjuster->Solve(*corners, "trivial", summary);
    if (!changed) break;
  }
  return round;
}

// Reprojection statistics of the final estimate (per view and camera, per
// camera, overall), the rejected corners, the degrees of freedom and the
// variance factor.
void SummariseResiduals(const StereoAdjuster& adjuster,
                        const std::vector<CornerRef>& corners,
                        const std::vector<StereoView>& views,
                        int num_free_params,
                        StereoCalibrationSummary* summary) {
  double sum_sq = 0, sum_sq_left = 0, sum_sq_right = 0;
  int n_left = 0, n_right = 0;
  std::map<std::pair<int, bool>, ViewStatistics> per_view;
  for (const CornerRef& c : corners) {
    ViewStatistics& vs = per_view[{c.view, c.right}];
    vs.name = views[c.view].name;
    vs.camera = c.right ? "right" : "left";
    ++vs.num_corners;
    const CornerObservations& o =
        c.right ? views[c.view].right : views[c.view].left;
    const Eigen::Vector2d r = adjuster.Residual(c);
    summary->corner_residuals.push_back({c.view, c.right, o.corner_ids[c.index],
                                         o.pixels[c.index], r, c.inlier});
    if (!c.inlier) {
      ++vs.num_rejected;
      ++summary->num_corners_rejected;
      summary->rejected.push_back(
          {c.view, c.right, c.index, o.corner_ids[c.index], r.norm()});
      continue;
    }
    const double r2 = r.squaredNorm();
    vs.rms_reproj_px += r2;  // sum for now
    sum_sq += r2;
    (c.right ? sum_sq_right : sum_sq_left) += r2;
    ++(c.right ? n_right : n_left);
  }
  for (auto& [key, vs] : per_view) {
    const int n = vs.num_corners - vs.num_rejected;
    vs.rms_reproj_px = n > 0 ? std::sqrt(vs.rms_reproj_px / n) : 0.0;
    summary->views.push_back(vs);
  }
  const int n_used = n_left + n_right;
  summary->num_corners_used = n_used;
  summary->rms_reproj_px_per_point = std::sqrt(sum_sq / std::max(1, n_used));
  summary->rms_reproj_px_per_coordinate =
      summary->rms_reproj_px_per_point / std::sqrt(2.0);
  summary->rms_reproj_px_per_point_left =
      std::sqrt(sum_sq_left / std::max(1, n_left));
  summary->rms_reproj_px_per_point_right =
      std::sqrt(sum_sq_right / std::max(1, n_right));
  summary->degrees_of_freedom = 2 * n_used - num_free_params;
  summary->variance_factor = summary->degrees_of_freedom > 0
                                 ? sum_sq / summary->degrees_of_freedom
                                 : 0.0;
}

// The state's parameters into the result's rig and board poses.
void CopyEstimate(const StereoState& state, StereoCalibrationResult* result) {
  std::copy(state.left.begin(), state.left.end(),
            result->rig.left.params.begin());
  std::copy(state.right.begin(), state.right.end(),
            result->rig.right.params.begin());
  result->rig.right_from_left =
      Rigid3d::FromParams(state.right_from_left.data());
  result->board_warp_m =
      Eigen::Vector2d(state.board_warp[0], state.board_warp[1]);
  for (size_t v = 0; v < state.pose_valid.size(); ++v) {
    result->left_from_board_valid[v] = state.pose_valid[v];
    if (state.pose_valid[v]) {
      result->left_from_board[v] =
          Rigid3d::FromParams(state.left_from_board[v].data());
    }
  }
}

// Usable unless the final solve did not converge, there is no redundancy,
// or a lens estimate folds back inside its image.
void SetSolveStatus(const ceres::Solver::Summary& ceres_summary,
                    StereoCalibrationResult* result) {
  StereoCalibrationSummary& summary = result->summary;
  const bool converged = ceres_summary.termination_type == ceres::CONVERGENCE;
  if (!converged) {
    summary.usable = false;
    summary.message = "the solver did not converge: " + ceres_summary.message;
  } else if (summary.degrees_of_freedom <= 0) {
    summary.usable = false;
    summary.message = "no redundancy: fewer residuals than parameters";
  } else {
    summary.usable = true;
    summary.message = "ok";
  }
  for (const CameraIntrinsics* cam : {&result->rig.left, &result->rig.right}) {
    const LensMonotonicity m = CheckMonotonicity(*cam);
    if (!m.monotonic_over_image) {
      summary.usable = false;
      summary.message =
          std::string(cam == &result->rig.left ? "left" : "right") +
          " lens estimate is not invertible over the image: " + m.message;
    }
  }
}

}  // namespace

std::string StereoBaselineDegeneracy(const StereoCalibrationResult& result) {
  const Eigen::Vector3d& t = result.rig.right_from_left.translation;
  const double baseline_m = t.norm();
  // The baseline's 1-sigma along its own direction, from the covariance of
  // right_from_left's translation (0 when there is none).
  double sigma_m = 0.0;
  Eigen::MatrixXd c;
  std::string why_not;
  if (result.summary.covariance.ok && baseline_m > 0.0 &&
      result.summary.covariance.SubCovariance(
          {"right_from_left_tx", "right_from_left_ty", "right_from_left_tz"},
          &c, &why_not)) {
    const Eigen::Vector3d u = t / baseline_m;
    sigma_m = std::sqrt(std::max(0.0, u.dot(c * u)));
  }
  const bool too_short = baseline_m < kMinBaselineM;
  const bool not_significant =
      sigma_m > 0.0 && baseline_m < kMinBaselineSigmas * sigma_m;
  if (!too_short && !not_significant) return "";
  std::ostringstream s;
  s << "degenerate: the calibrated baseline |t| = " << 1e3 * baseline_m
    << " mm";
  if (sigma_m > 0.0) s << " (1-sigma " << 1e3 * sigma_m << " mm)";
  if (too_short) {
    s << " is below the physical minimum of " << 1e3 * kMinBaselineM << " mm";
  } else {
    s << " is within " << kMinBaselineSigmas << " sigma of zero";
  }
  s << ": the left and right images see the boards from one viewpoint (are "
       "the right images copies of the left?)";
  return s.str();
}

namespace {

// The report blocks: both cameras' free intrinsics, right_from_left and,
// when estimated, the board warp (the board poses are marginalised).
std::vector<CovarianceBlock> RigCovarianceBlocks(
    const StereoState& state, const StereoCalibrationConfig& config) {
  const std::vector<int> free_intrinsics = FreeIntrinsics(config);
  std::vector<CovarianceBlock> blocks;
  for (auto [prefix, block] :
       {std::pair<const char*, const double*>{"left_", state.left.data()},
        {"right_", state.right.data()}}) {
    CovarianceBlock b;
    b.block = block;
    for (int i : free_intrinsics) {
      b.names.push_back(std::string(prefix) + kIntrinsicNames[i]);
      b.units.push_back(kIntrinsicUnits[i]);
      b.free_indices.push_back(i);
    }
    blocks.push_back(b);
  }
  CovarianceBlock rig;
  rig.block = state.right_from_left.data();
  rig.is_pose = true;
  rig.pose_prefix = "right_from_left_";
  blocks.push_back(rig);
  if (config.estimate_board_warp) {
    CovarianceBlock warp;
    warp.block = state.board_warp.data();
    warp.names = {kBoardWarpNames[0], kBoardWarpNames[1]};
    warp.units = {"m", "m"};
    warp.free_indices = {0, 1};
    blocks.push_back(warp);
  }
  return blocks;
}

// The rig's covariance (solvers/stereo_calibration.h,
// view_robust_covariance): the variance-factor-scaled one of independent
// corners; when asked and possible, that of corners with the shared errors
// of StereoAdjuster::ErrorFamilies (ComputeModalCovarianceReport).
void RigCovariance(StereoAdjuster* adjuster, const StereoState& state,
                   const StereoCalibrationConfig& config,
                   const StereoCalibrationOptions& options,
                   const std::array<int, 4>& image_sizes,
                   StereoCalibrationSummary* summary) {
  const std::vector<CovarianceBlock> blocks =
      RigCovarianceBlocks(state, config);
  ceres::Problem* problem = adjuster->problem();
  summary->shared_errors = {};
  if (options.view_robust_covariance && adjuster->NumViewsInProblem() >= 2) {
    std::vector<ceres::ResidualBlockId> residual_blocks;
    const std::vector<ErrorFamily> families =
        adjuster->ErrorFamilies(image_sizes, &residual_blocks);
    std::vector<double> v;
    CovarianceReport modal = ComputeModalCovarianceReport(
        problem, blocks, residual_blocks, families, &v);
    if (modal.ok && modal.covariance.allFinite()) {
      SharedCornerErrors& e = summary->shared_errors;
      e.estimated = true;
      e.corner_sigma_px = std::sqrt(v[0]);
      e.board_flex_sigma_m = std::sqrt(v[1]);
      e.print_sigma_m = std::sqrt(v[2]);
      e.image_cell_sigma_px = std::sqrt(v[3]);
      modal.variance_factor = summary->variance_factor;
      summary->covariance = std::move(modal);
      return;
    }
  }
  // Off, too few views, or not possible (rank deficiency, which this
  // reports with the names along the null directions; a problem too large
  // for the dense algebra): the covariance of independent corners.
  summary->covariance = ComputeCovarianceReport(
      problem, blocks, summary->variance_factor, options.num_threads);
}

// The print's scale error scales right_from_left's translation t by
// (1 + e), e ~ N(0, s^2): s^2 t t^T more on the translation's covariance.
void AddPrintScaleShare(const StereoState& state, double scale_sigma,
                        CovarianceReport* covariance) {
  const int t0 = covariance->IndexOf("right_from_left_tx");
  if (!covariance->ok || t0 < 0 || scale_sigma == 0.0) return;
  const Eigen::Vector3d t(state.right_from_left[4], state.right_from_left[5],
                          state.right_from_left[6]);
  covariance->covariance.block<3, 3>(t0, t0) +=
      scale_sigma * scale_sigma * t * t.transpose();
}

}  // namespace

bool StereoCalibrationConfig::Check(std::string* why) const {
  const bool ok = board_scale_sigma >= 0 && board_scale_sigma <= 0.05;
  if (why) *why = ok ? "" : "board_scale_sigma must be in [0, 0.05]";
  return ok;
}

bool StereoCalibrationOptions::Check(std::string* why) const {
  std::ostringstream s;
  if (!IsKnownLoss(loss)) {
    s << "loss must be trivial, huber or cauchy, got '" << loss << "'";
  } else if (!(loss_scale_px > 0)) {
    s << "loss_scale_px must be positive";
  } else if (!(outlier_k_sigma > 1)) {
    s << "outlier_k_sigma must exceed 1";
  } else if (!(std::isfinite(outlier_floor_px) && outlier_floor_px >= 0)) {
    s << "outlier_floor_px must be finite and >= 0 (px), got "
      << outlier_floor_px;
  } else if (max_outlier_rounds < 0 || max_iterations < 1 || num_threads < 1) {
    s << "max_outlier_rounds >= 0, max_iterations >= 1, num_threads >= 1";
  } else if (min_corners_per_view < 4 || min_views_per_camera < 3) {
    s << "min_corners_per_view >= 4 and min_views_per_camera >= 3";
  }
  if (why) *why = s.str();
  return s.str().empty();
}

std::vector<std::string> StereoParameterNames(
    const StereoCalibrationConfig& c) {
  std::vector<std::string> names;
  for (const char* cam : {"left_", "right_"}) {
    for (int i : FreeIntrinsics(c))
      names.push_back(std::string(cam) + kIntrinsicNames[i]);
  }
  for (const char* n : {"rx", "ry", "rz", "tx", "ty", "tz"}) {
    names.push_back(std::string("right_from_left_") + n);
  }
  if (c.estimate_board_warp) {
    names.insert(names.end(), std::begin(kBoardWarpNames),
                 std::end(kBoardWarpNames));
  }
  return names;
}

StereoCalibrationResult CalibrateStereo(
    const std::vector<Eigen::Vector3d>& corners_in_board,
    const std::vector<StereoView>& views, int left_width, int left_height,
    int right_width, int right_height, const StereoCalibrationConfig& config,
    const StereoCalibrationOptions& options) {
  std::string why;
  CHECK(options.Check(&why)) << why;
  CHECK(config.Check(&why)) << why;
  const SteadyTime start = Now();
  StereoCalibrationResult result;
  StereoCalibrationSummary& summary = result.summary;
  summary.num_views_total = static_cast<int>(views.size());
  result.rig.left.width = left_width;
  result.rig.left.height = left_height;
  result.rig.right.width = right_width;
  result.rig.right.height = right_height;
  result.left_from_board.assign(views.size(), Rigid3d());
  result.left_from_board_valid.assign(views.size(), false);
  auto refuse = [&](const std::string& message) {
    summary.usable = false;
    summary.message = message;
    return result;
  };

  // Which views each camera can use.
  const UsableViews usable = SelectViews(views, options, &summary);
  const std::string refusal = ViewsRefusal(summary, options);
  if (!refusal.empty()) return refuse(refusal);

  // Per-camera initialisation (a flat board), then the rig.
  const std::vector<Eigen::Vector2d> warp_bases =
      BoardWarpBases(corners_in_board);
  StereoState state;
  if (!InitialiseRig(corners_in_board, warp_bases, views, usable, left_width,
                     left_height, right_width, right_height, config, options,
                     &state, &why)) {
    return refuse(why);
  }
  VLOG(1) << "initialisation of both cameras and the rig: "
          << SecondsSince(start) << " s";

  std::vector<CornerRef> corners = CollectCorners(views, usable);
  const std::vector<int> free_intrinsics = FreeIntrinsics(config);
  int num_views_with_pose = 0;
  for (bool b : state.pose_valid) num_views_with_pose += b;
  const int num_free_params = 2 * static_cast<int>(free_intrinsics.size()) + 6 +
                              6 * num_views_with_pose +
                              (config.estimate_board_warp ? 2 : 0);

  // Robust first solve, then k-sigma rejection and least-squares re-solves.
  StereoAdjuster adjuster(corners_in_board, warp_bases, views, config, options,
                          &state);
  adjuster.Solve(corners, options.loss, &summary);
  summary.outlier_rounds =
      RejectOutliers(num_free_params, options, &adjuster, &corners, &summary);
  summary.termination =
      ceres::TerminationTypeToString(adjuster.ceres_summary().termination_type);
  summary.solve_time_s = SecondsSince(start);
  const SteadyTime solved = Now();

  SummariseResiduals(adjuster, corners, views, num_free_params, &summary);
  CopyEstimate(state, &result);
  SetSolveStatus(adjuster.ceres_summary(), &result);
  if (options.compute_covariance && summary.degrees_of_freedom > 0) {
    RigCovariance(&adjuster, state, config, options,
                  {left_width, left_height, right_width, right_height},
                  &summary);
    AddPrintScaleShare(state, config.board_scale_sigma, &summary.covariance);
    if (!summary.covariance.ok) {
      summary.usable = false;
      summary.message = summary.covariance.message;
    }
  }
  summary.covariance_time_s = SecondsSince(solved);
  if (summary.usable) {
    const std::string degenerate = StereoBaselineDegeneracy(result);
    if (!degenerate.empty()) {
      summary.usable = false;
      summary.message = degenerate;
    }
  }
  return result;
}

}  // namespace mmcal
