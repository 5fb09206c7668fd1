// Residuals of lidar points on a sphere and on the plane it rests on (the
// ball-with-wall model of solvers/sphere_fit.h, and the sphere refinement of
// large free-standing spheres).
//
// A point p (cloud frame, metres) on a sphere of centre c and radius r:
//   e = (|p - c| - r) / sigma,
// the signed orthogonal distance (positive outside) whitened by sigma, the
// standard deviation of that distance: the point's range sigma, optionally
// times the cosine between its ray and the surface normal, held fixed by the
// caller for one solve (range noise moves a point along its ray, so its
// distance to a surface seen at incidence theta varies by sigma cos theta).
// A point on the plane n . p + d = 0 (unit n, on ceres::SphereManifold<3>):
//   e = (n . p + d) / sigma.
// A ball resting on the plane has its centre one radius in front of it; as a
// soft prior with the stated sigma (glue, dents, the wall's waviness):
//   e = ((n . c + d) - r) / sigma_contact.
// A point of a ball-with-wall neighbourhood belongs to the surface its ray
// (from the sensor s through p) meets first: the ball when the ray passes
// within r of the centre, else the wall. BallOrWallPointResidual evaluates
// that choice at the current parameters, so the objective a solver
// minimises is the first-hit model itself (piecewise smooth; range noise
// moves points along their rays and so never changes which surface a ray
// meets).
// BallOrWallRangeResidual is the same choice in the sensor's own noise
// model: the residual is the range error along the ray (the measured range
// minus the range at which the ray meets the surface) over the range sigma.
// A distance to the ball is not: range noise e moves a point seen at
// incidence theta along its ray, and its distance from the centre grows by
// e cos(theta) + e^2 sin^2(theta) / (2 r), which averages sigma^2
// sin^2(theta) / (2 r) outwards (3 mm for a 20 mm ball seen through 17 mm
// of noise, one scan a stop at 1.7 m): a fit of distances pulls the centre
// towards the sensor. The range error is the noise itself, unbiased.
// All residuals are dimensionless (whitened), so a solve whose noise model
// is right ends with a variance factor near 1.
#pragma once

#include <Eigen/Core>
#include <ceres/autodiff_cost_function.h>
#include <ceres/jet.h>

namespace mmcal {

// Parameter blocks: centre [3: x y z, m], radius [1: m] (held constant when
// the radius is known). Residuals: 1, whitened.
struct SpherePointResidual {
  SpherePointResidual(const Eigen::Vector3d& p_in_cloud, double sigma_m)
      : p_in_cloud(p_in_cloud), sigma_m(sigma_m) {}

  template <typename T>
  bool operator()(const T* centre, const T* radius, T* residual) const {
    const T dx = T(p_in_cloud.x()) - centre[0];
    const T dy = T(p_in_cloud.y()) - centre[1];
    const T dz = T(p_in_cloud.z()) - centre[2];
    const T d2 = dx * dx + dy * dy + dz * dz;
    // |p - c| has no derivative at p = c; such a point is no sphere point.
    if (!(d2 > T(0))) return false;
    residual[0] = (sqrt(d2) - radius[0]) / T(sigma_m);
    return true;
  }

  static ceres::CostFunction* Create(const Eigen::Vector3d& p_in_cloud,
                                     double sigma_m) {
    return new ceres::AutoDiffCostFunction<SpherePointResidual, 1, 3, 1>(
        new SpherePointResidual(p_in_cloud, sigma_m));
  }

  Eigen::Vector3d p_in_cloud;
  double sigma_m;
};

// Parameter blocks: normal [3: unit, SphereManifold<3>], offset [1: d, m].
// Residuals: 1, whitened.
struct PlanePointResidual {
  PlanePointResidual(const Eigen::Vector3d& p_in_cloud, double sigma_m)
      : p_in_cloud(p_in_cloud), sigma_m(sigma_m) {}

  template <typename T>
  bool operator()(const T* normal, const T* offset, T* residual) const {
    residual[0] =
        (normal[0] * T(p_in_cloud.x()) + normal[1] * T(p_in_cloud.y()) +
         normal[2] * T(p_in_cloud.z()) + offset[0]) /
        T(sigma_m);
    return true;
  }

  static ceres::CostFunction* Create(const Eigen::Vector3d& p_in_cloud,
                                     double sigma_m) {
    return new ceres::AutoDiffCostFunction<PlanePointResidual, 1, 3, 1>(
        new PlanePointResidual(p_in_cloud, sigma_m));
  }

  Eigen::Vector3d p_in_cloud;
  double sigma_m;
};

// Parameter blocks: centre [3], radius [1], normal [3], offset [1].
// Residuals: 1, whitened: the centre's distance from the plane minus r.
struct SphereOnPlanePrior {
  explicit SphereOnPlanePrior(double sigma_m) : sigma_m(sigma_m) {}

  template <typename T>
  bool operator()(const T* centre, const T* radius, const T* normal,
                  const T* offset, T* residual) const {
    const T distance = normal[0] * centre[0] + normal[1] * centre[1] +
                       normal[2] * centre[2] + offset[0];
    residual[0] = (distance - radius[0]) / T(sigma_m);
    return true;
  }

  static ceres::CostFunction* Create(double sigma_m) {
    return new ceres::AutoDiffCostFunction<SphereOnPlanePrior, 1, 3, 1, 3, 1>(
        new SphereOnPlanePrior(sigma_m));
  }

  double sigma_m;
};

// Along the unit ray from the sensor: the centre's distance along it
// (`along`) and its squared distance from the sensor (`to_centre2`); the ray
// meets the sphere of radius r when along > 0 and to_centre2 - along^2 <=
// r^2.
template <typename T>
void RayToCentre(const T* centre, const Eigen::Vector3d& ray,
                 const Eigen::Vector3d& sensor_in_cloud, T* along,
                 T* to_centre2) {
  *along = T(0);
  *to_centre2 = T(0);
  for (int k = 0; k < 3; ++k) {
    const T d = centre[k] - T(sensor_in_cloud[k]);
    *along += T(ray[k]) * d;
    *to_centre2 += d * d;
  }
}

// Parameter blocks: centre [3], radius [1], normal [3: unit], offset [1].
// Residuals: 1, whitened: the ball's (|p - c| - r) / sigma_ball when the ray
// from the sensor through p meets the ball, else (n . p + d) / sigma_wall.
struct BallOrWallPointResidual {
  BallOrWallPointResidual(const Eigen::Vector3d& p_in_cloud,
                          const Eigen::Vector3d& sensor_in_cloud,
                          double sigma_ball_m, double sigma_wall_m)
      : p_in_cloud(p_in_cloud),
        ray((p_in_cloud - sensor_in_cloud).normalized()),
        sensor_in_cloud(sensor_in_cloud),
        sigma_ball_m(sigma_ball_m),
        sigma_wall_m(sigma_wall_m) {}

  template <typename T>
  bool operator()(const T* centre, const T* radius, const T* normal,
                  const T* offset, T* residual) const {
    T along, to_centre2;
    RayToCentre(centre, ray, sensor_in_cloud, &along, &to_centre2);
    const bool hits =
        along > T(0) && to_centre2 - along * along <= radius[0] * radius[0];
    if (hits) {
      T d2 = T(0);
      for (int k = 0; k < 3; ++k) {
        const T d = T(p_in_cloud[k]) - centre[k];
        d2 += d * d;
      }
      if (!(d2 > T(0))) return false;
      residual[0] = (sqrt(d2) - radius[0]) / T(sigma_ball_m);
    } else {
      residual[0] =
          (normal[0] * T(p_in_cloud.x()) + normal[1] * T(p_in_cloud.y()) +
           normal[2] * T(p_in_cloud.z()) + offset[0]) /
          T(sigma_wall_m);
    }
    return true;
  }

  static ceres::CostFunction* Create(const Eigen::Vector3d& p_in_cloud,
                                     const Eigen::Vector3d& sensor_in_cloud,
                                     double sigma_ball_m, double sigma_wall_m) {
    return new ceres::AutoDiffCostFunction<BallOrWallPointResidual, 1, 3, 1, 3,
                                           1>(new BallOrWallPointResidual(
        p_in_cloud, sensor_in_cloud, sigma_ball_m, sigma_wall_m));
  }

  Eigen::Vector3d p_in_cloud;
  Eigen::Vector3d ray;  // unit, from the sensor through p
  Eigen::Vector3d sensor_in_cloud;
  double sigma_ball_m;
  double sigma_wall_m;
};

// Parameter blocks: centre [3], radius [1], normal [3: unit], offset [1].
// Residuals: 1, whitened: (measured range - the range at which the ray from
// the sensor through p meets the ball, when it does, else the wall) /
// range_sigma_m. Near the ball's silhouette the ray meets the sphere at
// grazing incidence and the range's derivative by the centre grows without
// bound; the cosine of the incidence is floored at kMinCosine there (the
// modelled range is then short by at most kMinCosine * r, on the outer 1 %
// of the ball's disc). The wall's cosine is floored the same way.
struct BallOrWallRangeResidual {
  static constexpr double kMinCosine = 0.1;

  BallOrWallRangeResidual(const Eigen::Vector3d& p_in_cloud,
                          const Eigen::Vector3d& sensor_in_cloud,
                          double range_sigma_m)
      : range_m((p_in_cloud - sensor_in_cloud).norm()),
        ray((p_in_cloud - sensor_in_cloud).normalized()),
        sensor_in_cloud(sensor_in_cloud),
        inv_sigma(1.0 / range_sigma_m) {}

  template <typename T>
  bool operator()(const T* centre, const T* radius, const T* normal,
                  const T* offset, T* residual) const {
    T along, to_centre2;
    RayToCentre(centre, ray, sensor_in_cloud, &along, &to_centre2);
    const T r2 = radius[0] * radius[0];
    const T inside = r2 - (to_centre2 - along * along);  // r^2 - miss^2
    if (along > T(0) && inside >= T(0)) {
      const T floor2 = T(kMinCosine * kMinCosine) * r2;
      const T half_chord = sqrt(inside > floor2 ? inside : floor2);
      residual[0] = (T(range_m) - (along - half_chord)) * T(inv_sigma);
      return true;
    }
    // The wall: n . (s + t u) + d = 0 at t = -(n . s + d) / (n . u).
    T n_dot_s = offset[0], n_dot_u = T(0);
    for (int k = 0; k < 3; ++k) {
      n_dot_s += normal[k] * T(sensor_in_cloud[k]);
      n_dot_u += normal[k] * T(ray[k]);
    }
    const T min_cos = T(kMinCosine);
    if (n_dot_u > -min_cos && n_dot_u < min_cos)
      n_dot_u = n_dot_u < T(0) ? -min_cos : min_cos;
    residual[0] = (T(range_m) + n_dot_s / n_dot_u) * T(inv_sigma);
    return true;
  }

  static ceres::CostFunction* Create(const Eigen::Vector3d& p_in_cloud,
                                     const Eigen::Vector3d& sensor_in_cloud,
                                     double range_sigma_m) {
    return new ceres::AutoDiffCostFunction<BallOrWallRangeResidual, 1, 3, 1, 3,
                                           1>(new BallOrWallRangeResidual(
        p_in_cloud, sensor_in_cloud, range_sigma_m));
  }

  double range_m;
  Eigen::Vector3d ray;  // unit, from the sensor through p
  Eigen::Vector3d sensor_in_cloud;
  double inv_sigma;
};

}  // namespace mmcal
