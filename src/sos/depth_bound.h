// The certified minimum in front of the camera (cheirality; docs/in_front.md):
//
//   min p4(q)  over  F = {q in S^3 : d_i(q) >= 0 for all i},   d_i(q) = q^T M_i q
//
// (d_i: the depth of point i with t eliminated, an exact quadratic form, geometry/cost.h). For
// any subset I of the points and any region W = {g >= 0} (a wedge of wedges.h, or all of S^3),
// the localized bound of localized.h (Putinar-type, quadratic multipliers; Lasserre 2001,
// Putinar 1993)
//
//   max gamma  s.t.  p4 - gamma |q|^4 = v^T B v + sum_{i in I} (q^T S_i q) d_i(q) [+ (q^T S q) g(q)],
//
// B, S_i, S PSD, bounds min over {d_i >= 0, i in I} (within W) >= min_F p4 from below,
// rigorously (localized.h). Three phases:
// 1. Cutting plane: start from the minimiser behind the camera; impose the constraint of its
//    most negative depth, solve, extract the moments' minimiser; while that has a negative depth
//    impose its most negative one (at most max_constraints, one 4x4 block each).
// 2. Where Algorithm 1 is itself not tight, the bound with these constraints can stay below
//    min_F p4: branch and bound over wedges (as wedges.h) with the same constraints on every
//    wedge, until every wedge closes or max_wedges SDPs are spent.
// 3. Emptiness: a bound above cap >= max_{S^3} p4 (p4 <= lambda_max(G) on S^3, as
//    |v(q)| <= |q|^2) proves its region holds no point of F; when every region is so proven,
//    F is empty: no pose puts every point in front of the camera.
// Upper bound U: the best point of F seen (the caller's in-front minima, the extracted points,
// their Newton polish on the sphere and their KKT polish on the active depth constraints, kept
// only if every depth is >= 0). Closed when LB >= U - tol: U is then min_F p4 up to tol.
// Assumes: p4's Gram matrix PSD and O(1); the M_i scaled to O(1) (any positive factor per i).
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
  double lower_bound = -std::numeric_limits<double>::infinity();  // rigorous, <= min_F p4
  double value = std::numeric_limits<double>::infinity();         // U: p4 at q (q in F)
  Eigen::Vector4d q = Eigen::Vector4d(1, 0, 0, 0);
  bool found = false;   // some point of F was seen
  bool closed = false;  // U - LB within tolerance
  bool empty = false;   // proven: F is empty (every point of S^3 has a negative depth)
  int n_sdps = 0, iterations = 0, n_wedges = 0;
  std::vector<int> constraints;  // the points I whose depths were imposed
};

// True when every depth is >= 0 at q (relative to |M_i|, 1e-12).
bool all_in_front(const std::vector<Eigen::Matrix4d>& depths, const Eigen::Vector4d& q);

// A KKT point of p4 on S^3 with the depths of q0's active points (d_i(q0) small, at most 3)
// held at 0, by Newton's method from q0; q0 itself when it does not converge.
Eigen::Vector4d active_depth_polish(const Quartic4& p4, const std::vector<Eigen::Matrix4d>& depths,
                                    const Eigen::Vector4d& q0);

// start: the minimiser to cut off (behind the camera); front: known points of F (polished
// minima in front; may be empty).
DepthBound depth_bound(const Quartic4& p4, const std::vector<Eigen::Matrix4d>& depths,
                       const Eigen::Vector4d& start, const std::vector<Eigen::Vector4d>& front,
                       const DepthBoundOptions& opt);

}  // namespace sospnp::detail
