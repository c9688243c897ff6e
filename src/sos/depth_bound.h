// The certified minimum of Eq. (1) over ALL poses in front of the camera (cheirality;
// docs/in_front.md):
//
//   min E(q, t)  over  F = {(q, t) : |q| = 1, every depth u_i^T (R(q) X_i + t - c_i) >= 0}.
//
// With s = t - T(q) (T: the least-squares translation), E = p4(q) + s^T M s exactly (M the cost's
// translation block, PD) and every depth is affine in s: d_i = d_i(q) + b_i^T s, d_i(q) = q^T M_i q
// the depth at T(q) (an exact quadratic form, geometry/cost.h), b_i the unit bearing (rig frame).
// For any subset I of the points and any region W = {g >= 0} (a wedge of wedges.h, or all of S^3),
// the localized bound of localized.h with the translation free (Putinar-type, quadratic
// multipliers; Lasserre 2001, Putinar 1993)
//
//   max gamma  s.t.  [[H, G^T/2], [G/2, M]] PSD, G = sum_{i in I} b_i s_i^T,
//                    p4 - gamma |q|^4 = v^T H v + sum_{i in I} (q^T S_i q) d_i(q) [+ (q^T S q) g(q)],
//
// S_i, S PSD, bounds min over {(q, t) in W x R^3 : d_i >= 0, i in I} of E from below, hence
// min_F E: rigorously over the poses with E <= U, so min_F E >= min(LB, U) (localized.h).
// Two phases:
// 1. Cutting plane: start from the minimiser behind the camera; impose the constraint of its
//    most negative depth, solve, extract the moments' minimiser; while that has a negative depth
//    impose its most negative one (at most max_constraints, one 4x4 block each).
// 2. Where the bound with these constraints stays below U: branch and bound over wedges (as
//    wedges.h) with the same constraints on every wedge, until every wedge closes or max_wedges
//    SDPs are spent.
// Upper bound U: the best point of F seen, each with its least-squares translation (the caller's
// in-front minima, the extracted points, their Newton polish on the sphere and their KKT polish
// on the active depth constraints, kept only if every depth at T(q) is >= 0). Closed when
// LB >= U - tol: U is then min_F E up to tol. A constrained minimum on the boundary of F (some
// depth 0, t != T(q)) is not among these points, so there the bound does not close (correct:
// nothing is certified). No emptiness proof: F is never empty for bearings in an open half space
// (move the camera back), and a proof for other rigs would need a Farkas-type certificate.
// Assumes: p4's Gram matrix PSD and O(1); the M_i, b_i scaled to O(1) (any positive factor per i,
// the same for M_i and b_i); M PD, O(1).
#pragma once

#include <Eigen/Core>
#include <limits>
#include <vector>

#include "sos/quartic.h"
#include "sos/sdp.h"

namespace sospnp::detail {

struct DepthBoundOptions {
  int max_constraints = 7;   // depth constraints imposed at most (<= 7: a wedge makes 8 blocks)
  int max_wedges = 16;       // wedge SDPs at most in phase 2
  double abs_tolerance = 0;  // closed when LB >= U - (abs + rel U), normalised units
  double rel_tolerance = 0;
  SdpOptions sdp;
};

struct DepthBound {
  double lower_bound = -std::numeric_limits<double>::infinity();  // rigorous, <= min_F E
  double value = std::numeric_limits<double>::infinity();         // U: p4 at q (q, T(q) in F)
  Eigen::Vector4d q = Eigen::Vector4d(1, 0, 0, 0);
  bool found = false;   // some point of F was seen
  bool closed = false;  // U - LB within tolerance: (q, T(q)) is min_F E up to tol
  int n_sdps = 0, iterations = 0, n_wedges = 0;
  std::vector<int> constraints;  // the points I whose depths were imposed
};

// True when every depth is >= 0 at q (relative to |M_i|, 1e-12).
bool all_in_front(const std::vector<Eigen::Matrix4d>& depths, const Eigen::Vector4d& q);

// A KKT point of p4 on S^3 with the depths of q0's active points (d_i(q0) small, at most 3)
// held at 0, by Newton's method from q0; q0 itself when it does not converge.
Eigen::Vector4d active_depth_polish(const Quartic4& p4, const std::vector<Eigen::Matrix4d>& depths,
                                    const Eigen::Vector4d& q0);

// depths: the M_i; shifts: the b_i (normalised units: d_i = q^T M_i q + b_i^T s); M_tt: the
// translation block M (E = p4 + s^T M s). start: the minimiser to cut off (behind the camera);
// front: known q with (q, T(q)) in F (polished minima in front; may be empty).
DepthBound depth_bound(const Quartic4& p4, const std::vector<Eigen::Matrix4d>& depths,
                       const std::vector<Eigen::Vector3d>& shifts, const Eigen::Matrix3d& M_tt,
                       const Eigen::Vector4d& start, const std::vector<Eigen::Vector4d>& front,
                       const DepthBoundOptions& opt);

}  // namespace sospnp::detail
