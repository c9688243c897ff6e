// The object-space cost of the generalized (multi-camera, non-central) camera:
//
//   E(R, t) = sum_i w_i || Q_i (R X_i + t - c_i) ||^2,  Q_i = I - u_i u_i^T,
//
// ray i leaving the centre c_i (rig frame) along the unit bearing u_i (rig frame); x_rig = R X + t.
// Still linear in t: t(R) = -A r + t0, t0 = (sum w_i Q_i)^-1 sum w_i Q_i c_i, and
//   E(R, t(R)) = r^T P r + 2 b^T r + k,  b = sum w_i C_i^T Q_i (t0 - c_i),
//   k = sum w_i (t0 - c_i)^T Q_i (t0 - c_i)
// (P, A as in geometry/cost.h). On S^3 |q|^2 = 1, so the homogeneous quartic
//   p4(q) = [r; |q|^2]^T [[P, b], [b^T, k]] [r; |q|^2]
// has the PSD Gram matrix L'^T [[P, b], [b^T, k]] L' (L' = [L; h^T], h^T v(q) = |q|^2) and
// Algorithm 1, the slices and the candidate certificates apply unchanged (docs/rigs.md; the
// generalized PnP cost of Kneip, Furgale, Siegwart, "Using multi-camera systems in robotics",
// and of OpenGV's gPnP, with t eliminated as Lu, Hager, Mjolsness 2000 do for one camera).
//
// Normalisation as in cost.h: world points shifted by the first point and scaled by their RMS
// spread s; the ray origins shifted by the first ray's origin and scaled by the same s, so that
// when all origins coincide b = 0 and k = 0 EXACTLY and the quartic is bit for bit the central
// one (solve_generalized_pnp then equals solve_pnp). The 10x10 matrix is divided by
// trace(P) + k. Input: bearings of any non-zero length, weights >= 0, finite origins.
#pragma once

#include <Eigen/Core>

#include "geometry/cost.h"

namespace sospnp::detail {

struct GeneralizedCost {
  // P, A, scale, origin, flags as in the central cost (on the same points and bearings);
  // quartic and trace_norm are the generalized ones. planar is cleared unless `central`: the
  // mirror twin X_cam -> -X_cam of a planar scene is a symmetry of one camera only.
  Cost cost;
  Eigen::Matrix<double, 9, 1> b = Eigen::Matrix<double, 9, 1>::Zero();  // normalised units
  double k = 0;                                                         // normalised units
  Eigen::Vector3d t0 = Eigen::Vector3d::Zero();                         // normalised: t' = -A r + t0
  Eigen::Vector3d ray_origin = Eigen::Vector3d::Zero();                 // the shift of the ray origins
  bool central = true;  // every ray leaves the same point (b = 0, k = 0)
  // Every origin coordinate is finite (checked in the pass; points and bearings: cost's
  // values_checked). false: the caller runs the exact checks (and throws).
  bool origins_checked = true;

  // Translation (input units, x_rig = R X + t) for rotation R.
  Eigen::Vector3d translation(const Eigen::Matrix3d& R) const {
    return cost.translation(R) + cost.scale * t0 + ray_origin;
  }
};

// weights: empty for all ones.
GeneralizedCost build_generalized_cost(const Eigen::Ref<const Eigen::Matrix3Xd>& points,
                                       const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                                       const Eigen::Ref<const Eigen::Matrix3Xd>& origins,
                                       const Eigen::Ref<const Eigen::VectorXd>& weights);

// The rest of build_generalized_cost for a non-central cost: gc.cost built by build_cost's pass
// with RayOrigins (raw_sums: RayOrigins::sums, other residual blocks' shares added by the
// caller; wmax: the weight scale of that pass) -> t0, b, k, the normalisation, the quartic;
// gc.central = false (geometry/generalized_line_cost.h adds the lines of a rig).
void finish_generalized_cost(const double* raw_sums, double wmax, GeneralizedCost& gc);

// A start for Newton on S^3: the central linear estimate (cost.h) and, for non-central rays,
// the affine one (the smallest generalized eigenvector z = (r, s) of [[P, b], [b^T, k]] with
// |r|^2 + 3 s^2, r / s taken to the nearest rotation), whichever has the lower p4.
Eigen::Vector4d generalized_rotation_estimate(const GeneralizedCost& gc);

// Eq. (1) with origins evaluated directly at (R, t); in the same pass, the number of rays with
// the point in front of their camera (u_i^T (R X_i + t - c_i) > 0) when asked.
double generalized_eq1_cost(const GeneralizedCost& gc, const Eigen::Matrix3d& R, const Eigen::Vector3d& t,
                            const Eigen::Ref<const Eigen::Matrix3Xd>& points,
                            const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                            const Eigen::Ref<const Eigen::Matrix3Xd>& origins,
                            const Eigen::Ref<const Eigen::VectorXd>& weights, int* positive_depths = nullptr);

// Depth of ray i as a quadratic form in the quaternion (docs/in_front.md, with origins): with
// t = t(R) eliminated, u_i^T (R(q) X_i + t(R(q)) - c_i) = scale * q^T M_i q exactly on S^3,
// M_i = depth_form(cost, X_i, u_i) + u_i^T (t0 - c'_i) I (c'_i the normalised origin; the
// constant term homogenised by |q|^2). Equal to depth_form's when the rays are central.
Eigen::Matrix4d generalized_depth_form(const GeneralizedCost& gc, const Eigen::Vector3d& point,
                                       const Eigen::Vector3d& bearing, const Eigen::Vector3d& origin);

}  // namespace sospnp::detail
