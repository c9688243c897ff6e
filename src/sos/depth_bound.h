// The certified minimum in front of the camera (cheirality; NOTES.md s.12):
//
//   min p4(q)  over  F = {q in S^3 : d_i(q) >= 0 for all i},   d_i(q) = q^T M_i q
//
// (d_i: the depth of point i with t eliminated, an exact quadratic form, geometry/cost.h). For
// any subset I of the points, the localized bound of localized.h (Putinar-type, quadratic
// multipliers; Lasserre 2001, Putinar 1993)
//
//   max gamma  s.t.  p4 - gamma |q|^4 = v^T B v + sum_{i in I} (q^T S_i q) d_i(q),  B, S_i PSD,
//
// bounds min over {d_i >= 0, i in I} >= min_F p4 from below, rigorously (localized.h). Cutting
// plane: start from the minimiser behind the camera; add the constraint of its most negative
// depth, solve, extract the moments' minimiser; while that has a negative depth add its most
// negative one (at most max_constraints, one 4x4 block each). Upper bound U: the best point of F
// seen (the caller's in-front minima, the extracted points and their Newton polish, kept only
// if all depths are >= 0). Closed when LB >= U - tol: U is then min_F p4 up to tol.
// Assumes: p4's Gram matrix PSD and O(1); the M_i scaled to O(1) (any positive factor per i).
#pragma once

#include <Eigen/Core>
#include <limits>
#include <vector>

#include "sos/quartic.h"
#include "sos/sdp.h"

namespace sospnp::detail {

struct DepthBoundOptions {
  int max_constraints = 3;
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
  int n_sdps = 0, iterations = 0;
  std::vector<int> constraints;  // the points I whose depths were imposed
};

// True when every depth is >= 0 at q (relative to |M_i|, 1e-12).
bool all_in_front(const std::vector<Eigen::Matrix4d>& depths, const Eigen::Vector4d& q);

// start: the minimiser to cut off (behind the camera); front: known points of F (polished
// minima in front; may be empty).
DepthBound depth_bound(const Quartic4& p4, const std::vector<Eigen::Matrix4d>& depths,
                       const Eigen::Vector4d& start, const std::vector<Eigen::Vector4d>& front,
                       const DepthBoundOptions& opt);

}  // namespace sospnp::detail
