// Branch and bound over wedges of slices (docs/wedges.md): a certified lower bound on
// min_{S^3} p4 where Algorithm 1 (Keren, Osadchy, Shahar, Sensors 2023) is not tight.
//
// With p = (q2, q3) and the slice angle th of slices.h (a slice holds the (q0, q1) plane and the
// direction (cos th, sin th) of the (q2, q3) plane), the slices th in [th1, th2] sweep the wedge
//
//   W = {q in S^3 : g(q) >= 0},  g(q) = (a.p)(b.p),  a = (-sin th1, cos th1), b = (sin th2, -cos th2)
//
// (0 < th2 - th1 < pi; on p = rho (cos phi, sin phi), g = rho^2 sin(phi - th1) sin(th2 - phi)),
// and wedges tiling th in [0, pi) cover S^3 (q2 = q3 = 0 lies in all). On each wedge the
// localized bound of localized.h with one constraint c = g,
//
//   max gamma  s.t.  p4 - gamma |q|^4 = v^T B v + (q^T S q) g(q),  B, S PSD,
//
// bounds min_W p4 rigorously; as th2 - th1 -> 0 it tends to the (exact, Hilbert) slice minimum.
// Branch and bound: upper bound U = the best polished minimum known (the caller's candidates,
// Algorithm 1's, the slices'; each wedge's extracted moments add theirs); a wedge is closed
// when its bound reaches U - tol (its SDP stops there, localized.h), the others are split in
// two; the global bound is the least bound over the leaves, and it proves U when every leaf
// closed. Budget: max_wedges SDPs. Assumes p4's Gram matrix PSD and O(1) (the cost's).
#pragma once

#include <Eigen/Core>

#include "sos/quartic.h"
#include "sos/relaxation.h"
#include "sos/sdp.h"

namespace sospnp::detail {

// g of the wedge th in [th1, th2] as a 4x4 symmetric matrix (only the (q2, q3) block is set).
Eigen::Matrix4d wedge_form(double th1, double th2);

struct WedgeOptions {
  int max_wedges = 64;       // SDPs at most
  int initial = 4;           // wedges of width pi / initial to start with
  double abs_tolerance = 0;  // closed when LB >= U - (abs + rel U), normalised units
  double rel_tolerance = 0;
  SdpOptions sdp;
  bool negate = false;  // test control only: use -g (the complement), which is NOT a valid bound
};

struct WedgeBound {
  double lower_bound = -std::numeric_limits<double>::infinity();  // rigorous, on S^3 (normalised)
  double upper_bound = std::numeric_limits<double>::infinity();   // U at the end
  int n_sdps = 0;
  int iterations = 0;  // interior-point iterations over all wedges
  int leaves = 0;
  bool closed = false;  // every leaf reached U - tol: U is proven
};

// minima: the caller's candidates (U = their best); the wedges' candidates are added.
WedgeBound wedge_branch_and_bound(const Quartic4& p4, Minima& minima, const WedgeOptions& opt);

}  // namespace sospnp::detail
