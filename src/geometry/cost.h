// The object-space cost of Eq. (1)-(2) (Keren, Osadchy, Shahar, Sensors 2023; Lu, Hager,
// Mjolsness 2000):
//
//   E(R, t) = sum_i w_i || Q_i (R p_i + t) ||^2,  Q_i = I - u_i u_i^T,
//
// with t eliminated in closed form: t(R) = -A r, E(R, t(R)) = r^T P r, r = vec(R) row-major,
//   A = (sum w_i Q_i)^-1 sum w_i Q_i C_i,  C_i = I_3 (x) p_i^T,
//   P = sum w_i C_i^T Q_i C_i - (sum w_i Q_i C_i)^T (sum w_i Q_i)^-1 (sum w_i Q_i C_i).
// One pass over the points. The world points are shifted and scaled (p' = (p - o) / s, o the
// first point, s their RMS spread): E is then exactly s^2 times the normalised cost, and
// t = s t' - R o. P is further divided by its trace so that the SDP is well scaled.
// Input: bearings of any non-zero length (normalised here), weights >= 0 (checked by the caller;
// the values of points and bearings are checked in the pass: Cost::values_checked).
#pragma once

#include <Eigen/Core>

#include "sos/quartic.h"

namespace sospnp::detail {

struct Cost {
  Eigen::Matrix<double, 9, 9> P;                     // normalised units (world points centred, scaled by 1/s)
  Eigen::Matrix<double, 3, 9> A;                     // normalised units
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();  // the shift: p' = (p - origin) / s
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  double scale = 1.0;       // s: RMS distance of the (weighted) points to the centroid
  double trace_norm = 1.0;  // P was divided by this as well (P here has unit trace)
  Quartic4 quartic;         // p4(q) = r(q)^T P r(q), Gram G0 = L^T P L (PSD)
  int n = 0;
  bool translation_determined = true;  // false when sum w_i Q_i is singular
  bool planar = false;                 // points (numerically) on one plane
  bool collinear = false;              // points (numerically) on one line: rotation about it is free
  Eigen::Vector3d plane_normal = Eigen::Vector3d::UnitZ();
  // The pass over the points saw every coordinate of points and bearings finite and no
  // |b|^2 = 0 (zero-weight points included): the values' checks of solve_pnp, made in the same
  // pass. false: some value fails them; the caller runs the exact checks (and throws).
  bool values_checked = true;
  // A gravity prior added to P (geometry/gravity_prior.h): unit g_w, g_c and w_g (input units);
  // weight 0: none. eq1_cost adds its term.
  Eigen::Vector3d gravity_world = Eigen::Vector3d::Zero(), gravity_camera = Eigen::Vector3d::Zero();
  double gravity_weight = 0;

  // Factor from the normalised quartic to Eq. (1) in input units.
  double to_input_units() const { return scale * scale * trace_norm; }
  // Translation in input units for rotation R.
  Eigen::Vector3d translation(const Eigen::Matrix3d& R) const;
};

// The linear estimate of the rotation: r = the eigenvector of P's smallest eigenvalue (the
// minimiser of r^T P r over |r| = sqrt(3), relaxing R to any 3x3 matrix), reshaped, sign fixed
// to det > 0 and taken to a quaternion (w >= 0). By inverse iteration on P + 1e-12 tr(P) I, from
// the column of the inverse with the largest diagonal. A start for Newton on S^3; on planar or
// ill-posed scenes P's small eigenvalues cluster and the estimate is only rough.
Eigen::Vector4d linear_rotation_estimate(const Cost& cost);

// weights: empty for all ones.
Cost build_cost(const Eigen::Ref<const Eigen::Matrix3Xd>& points,
                const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                const Eigen::Ref<const Eigen::VectorXd>& weights);

// The ray origins of a rig (geometry/generalized_cost.h) for build_cost's pass: the sums of the
// generalized cost in the same pass over the points (the points and bearings read once).
// Raw units over the points that count (w' = w / wmax > 0; p = X - origin, c = C - ref,
// e = Q c = c - u (u^T c)): sums[0..6) sum w' u u^T (sym 00 01 02 11 12 22), sums[6] sum w'
// (build_cost's own sums), sums[7..10) sum w' e, sums[10..19) sum w' e p^T (row-major),
// sums[19] sum w' c^T e.
struct RayOrigins {
  const double* data = nullptr;  // 3 x n columns
  Eigen::Index stride = 3;       // outer stride of the columns
  const double* ref = nullptr;   // the shift of the origins (3 values)
  double sums[20] = {};
  bool finite = true;  // out: every origin coordinate is finite (zero-weight points included)
};

// build_cost with the rig's sums in the same pass (rays: null for build_cost; the Cost is the
// same bits either way).
Cost build_cost(const Eigen::Ref<const Eigen::Matrix3Xd>& points,
                const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                const Eigen::Ref<const Eigen::VectorXd>& weights, RayOrigins* rays);

// Rank-one residual blocks n^T (R p + t) (3D points on the planes of image lines,
// geometry/line_cost.h) for build_cost's finish, as the points' moments (weights w' = w / wmax,
// p = X - origin, n unit): N = sum w' sym(n n^T) beta^T with beta = (sym(p p^T), p, 1) (rows:
// the 6 distinct entries 00 01 02 11 12 22 of n n^T), and S = sum w' beta^T, these points'
// share of the scatter that sets the scale and the planar and collinear flags.
struct RankOneMoments {
  Eigen::Matrix<double, 6, 10> N = Eigen::Matrix<double, 6, 10>::Zero();
  Eigen::Matrix<double, 1, 10> S = Eigen::Matrix<double, 1, 10>::Zero();
};

// Whether the n doubles from p are all finite (the kernels' copies: a sum of x - x); whether each
// of n packed 3-vectors from p has a nonzero entry; whether no two consecutive of 2m packed
// 3-vectors from p (a line's two points) are equal. Passes without branches, for the input checks.
bool values_finite(const double* p, Eigen::Index n);
bool columns_nonzero(const double* p, Eigen::Index n);
bool pairs_distinct(const double* p, Eigen::Index m);

// The rank-one moments of m lines' points (lines3d: 3 x 2m, line j's points in columns 2j and
// 2j + 1; normals: 3 x m, any non-zero length; line_weights: m or empty for all ones, taken as
// line_weights / wmax; points shifted by origin): build_cost's pass over points, each line's
// points with its normal as their "bearing" (the pass's w b b^T / |b|^2 is then w n n^T / |n|^2)
// and its weight, so a line's point costs what a point costs.
RankOneMoments line_point_moments(const Eigen::Ref<const Eigen::Matrix3Xd>& lines3d,
                                  const Eigen::Ref<const Eigen::Matrix3Xd>& normals,
                                  const Eigen::Ref<const Eigen::VectorXd>& line_weights, double wmax,
                                  const Eigen::Vector3d& origin);

// The lines' share of E at (R, t) on points shifted by cost.origin (as eq1_cost, accurate for
// tiny residuals): sum_j v_j ((n_j^T x_j1)^2 + (n_j^T x_j2)^2) / |n_j|^2, x = R P + t, the
// weights v raw (empty: all ones; v <= 0 adds nothing), normals of any non-zero length; counts
// the lines' points with x_z > 0 (every line, whatever its weight) into *positive_depths.
double line_point_cost(const Cost& cost, const Eigen::Matrix3d& R, const Eigen::Vector3d& t,
                       const Eigen::Ref<const Eigen::Matrix3Xd>& lines3d,
                       const Eigen::Ref<const Eigen::Matrix3Xd>& normals,
                       const Eigen::Ref<const Eigen::VectorXd>& line_weights, int* positive_depths);

// build_cost with the shift and the weight scale given, and rank-one blocks (extra: null for
// none) summed with the points' blocks before t is eliminated: sum Q, sum Q C, sum C^T Q C over
// both kinds. The points may be none (3 x 0) when extra holds blocks.
Cost build_cost(const Eigen::Ref<const Eigen::Matrix3Xd>& points,
                const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                const Eigen::Ref<const Eigen::VectorXd>& weights, double wmax, const Eigen::Vector3d& origin,
                const RankOneMoments* extra, RayOrigins* rays = nullptr);

// Eq. (1) evaluated directly at (R, t) on centred points (accurate for tiny residuals), plus the
// gravity prior's term when the cost has one; in the same pass, the number of points in front of
// the camera (u_i^T (R p_i + t) > 0) when asked.
double eq1_cost(const Cost& cost, const Eigen::Matrix3d& R, const Eigen::Vector3d& t,
                const Eigen::Ref<const Eigen::Matrix3Xd>& points,
                const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                const Eigen::Ref<const Eigen::VectorXd>& weights, int* positive_depths = nullptr);

// Depth of point i as a quadratic form in the quaternion (docs/in_front.md): with t = t(R)
// eliminated, u_i^T (R(q) X_i + t(R(q))) = scale * q^T M_i q exactly (r = vec R(q) = L v(q) and
// t linear in r), scale > 0 (Cost::scale). Returns M_i (normalised units: the sign and the zero
// set are those of the depth). u_i: the bearing (any length), X_i: the world point (input units).
Eigen::Matrix4d depth_form(const Cost& cost, const Eigen::Vector3d& point, const Eigen::Vector3d& bearing);

// Unit vector along b without overflow or underflow in |b|^2 (b != 0): both costs' bearings of
// extreme length.
inline Eigen::Vector3d unit(const Eigen::Vector3d& b) {
  const double m = b.cwiseAbs().maxCoeff();
  return (b / m).normalized();
}

}  // namespace sospnp::detail
