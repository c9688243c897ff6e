// A gravity prior (a known vertical, e.g. from an IMU; docs/gravity.md): the term
//
//   E_g(R) = w_g || R g_w - g_c ||^2,   g_w, g_c unit (gravity in the world and camera frames),
//
// added to the object-space cost E(R, t) of geometry/cost.h. It has no t, so t(R) = -A r is
// unchanged, and on rotations it is a PSD quadratic form in r = vec(R) (row-major): with
// right-handed U_w, U_c taking e3 to g_w, g_c and R' = U_c^T R U_w (r' = T r, T orthogonal),
// || R g_w - g_c ||^2 = 2 - 2 R'33 = R'13^2 + R'23^2 + (R'11 - R'22)^2 + (R'12 + R'21)^2 as
// quartics in q on |q| = 1 (both are 4 (x'^2 + y'^2) |q|^2, q' the quaternion of R'). So the
// prior is r^T (w_g T^T D T) r, D the Gram matrix of those four linear forms: added to P before
// the quartic, it is certified by the same relaxation (no new monomial).
// Assumes: g_w, g_c non-zero and finite (any length: normalised here), w_g finite >= 0 (checked by
// the caller, check_gravity).
#pragma once

#include <Eigen/Core>

#include "geometry/cost.h"
#include "sospnp/types.h"

namespace sospnp::detail {

// Throws InvalidInput naming `gravity` unless world and camera are finite and non-zero and the
// weight finite and >= 0.
void check_gravity(const GravityPrior& gravity);

// The 9 x 9 PSD form of || R g_w - g_c ||^2 on rotations (unit weight), r = vec(R) row-major.
Eigen::Matrix<double, 9, 9> gravity_form(const Eigen::Vector3d& world, const Eigen::Vector3d& camera);

// Adds the prior to the cost (no-op for weight 0): dP = w_g T^T D T / to_input_units() into P
// and L^T dP L into the quartic's Gram (which for a rig also holds the affine part b, k of
// geometry/generalized_cost.h), both divided by f = 1 + trace(dP) so that the quartic's matrix
// has unit trace again (f into trace_norm), and the prior kept in the cost for eq1_cost
// (Cost::gravity_*; the rig's evaluations add gravity_cost).
void add_gravity_prior(Cost& cost, const GravityPrior& gravity);

// Points on one line (Cost::collinear) leave the rotation about it free; a prior fixes it unless
// the line is parallel to g_w (sin^2 of the angle <= 1e-6) or the points coincide. points,
// weights: those of build_cost (weights empty: all count).
bool gravity_fixes_line(const Eigen::Ref<const Eigen::Matrix3Xd>& points,
                        const Eigen::Ref<const Eigen::VectorXd>& weights, const Eigen::Vector3d& world);

// E_g(R) = w_g || R g_w - g_c ||^2 with the prior the cost holds (0 without one).
double gravity_cost(const Cost& cost, const Eigen::Matrix3d& R);

}  // namespace sospnp::detail
