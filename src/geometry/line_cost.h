// The object-space cost of points and lines (docs/lines.md):
//
//   E(R, t) = sum_i w_i || (I - u_i u_i^T)(R X_i + t) ||^2 + sum_j v_j sum_{k=1,2} (n_j^T (R P_jk + t))^2,
//
// u_i the unit bearing of point X_i, n_j the unit normal of the plane through the camera centre
// and image line j (camera frame), P_j1, P_j2 two points of the 3D line j (world frame). Every
// residual is a projector times R X + t: Q = I - u u^T (rank 2) for a point, Q = n n^T (rank 1)
// for a point of a line. So the sums sum Q, sum Q C and sum C^T Q C of geometry/cost.h take both
// kinds (the points in build_cost's SIMD pass, the lines' rank-one blocks as RankOneMoments),
// t is eliminated in closed form, t(R) = -A r with A = (sum Q)^-1 sum Q C, and
// E(R, t(R)) = r^T P r = p4(q), P = sum C^T Q C - (sum Q C)^T (sum Q)^-1 (sum Q C) PSD: the
// quartic of Eq. (1) with more blocks (Lu, Hager, Mjolsness 2000 for the points; the plane
// constraint of a line as in Mirzaei, Roumeliotis 2011 and Vakhitov et al. 2016, ECCV).
// Normalisation as in cost.h, on the points and the line points together: shifted by the first
// point that counts (a point, else a line's first point), scaled by the RMS spread of all of
// them. Assumes: normals of any non-zero length, weights >= 0, values checked by the caller.
#pragma once

#include <Eigen/Core>

#include "geometry/cost.h"

namespace sospnp::detail {

// lines3d: 3 x 2m (line j: columns 2j and 2j + 1); normals: 3 x m, any non-zero length; weights,
// line_weights: n, m or empty for all ones. Cost::n is the number of points.
Cost build_point_line_cost(const Eigen::Ref<const Eigen::Matrix3Xd>& points,
                           const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                           const Eigen::Ref<const Eigen::VectorXd>& weights,
                           const Eigen::Ref<const Eigen::Matrix3Xd>& lines3d,
                           const Eigen::Ref<const Eigen::Matrix3Xd>& normals,
                           const Eigen::Ref<const Eigen::VectorXd>& line_weights);

// The normalisation's shift and weight scale of a points-and-lines cost: wmax the largest weight
// of both kinds; origin the first point that counts (first_point), else the first point of the
// first line that counts (first_line; -1: none).
struct PointLineShift {
  double wmax = 1.0;
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  Eigen::Index first_point = -1, first_line = -1;
};
PointLineShift point_line_shift(const Eigen::Ref<const Eigen::Matrix3Xd>& points,
                                const Eigen::Ref<const Eigen::VectorXd>& weights,
                                const Eigen::Ref<const Eigen::Matrix3Xd>& lines3d,
                                const Eigen::Ref<const Eigen::VectorXd>& line_weights);

// The rank-one moments (cost.h) of the lines' points: weights line_weights / wmax (empty: all
// ones), points shifted by o, normals of any non-zero length (cost.h line_point_moments: the
// points' kernels, a line's point at the cost of a point).
RankOneMoments line_moments(const Eigen::Ref<const Eigen::Matrix3Xd>& lines3d,
                            const Eigen::Ref<const Eigen::Matrix3Xd>& normals,
                            const Eigen::Ref<const Eigen::VectorXd>& line_weights, double wmax,
                            const Eigen::Vector3d& o);

// The lines' share of E evaluated directly at (R, t) (cost.h line_point_cost), normals of any
// non-zero length; the line points with z > 0 in the camera frame (e_z^T (R P_jk + t) > 0)
// counted into *positive_depths when asked.
double line_eq1_cost(const Cost& cost, const Eigen::Matrix3d& R, const Eigen::Vector3d& t,
                     const Eigen::Ref<const Eigen::Matrix3Xd>& lines3d,
                     const Eigen::Ref<const Eigen::Matrix3Xd>& normals,
                     const Eigen::Ref<const Eigen::VectorXd>& line_weights, int* positive_depths = nullptr);

// Lines that leave the pose free whatever the images (docs/lines.md, "Degeneracy"), when no
// point counts: all parallel (the camera slides along them), or all through one point (it slides
// along the ray to that point). Relative tolerances: sin^2 of the angles 1e-12, squared
// distances 1e-12 of the lines' spread. shortcut (the default; false for the tests): a pair of
// skew lines far from both tolerances answers false without the full test (the same answer).
// scatter: the trace of the weighted scatter of the lines' points when the caller has it (a
// lines-only Cost's scale^2), so that the shortcut makes no pass over the lines; <= 0: none.
bool lines_leave_pose_free(const Eigen::Ref<const Eigen::Matrix3Xd>& lines3d,
                           const Eigen::Ref<const Eigen::VectorXd>& line_weights, bool shortcut = true,
                           double scatter = 0);

}  // namespace sospnp::detail
