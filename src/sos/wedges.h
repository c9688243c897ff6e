// Branch and bound over boxes of S^3 (docs/wedges.md): a certified lower bound on min_{S^3} p4
// where Algorithm 1 (Keren, Osadchy, Shahar, Sensors 2023) is not tight.
//
// Coordinates: q = (r cos b, r sin b, s cos a, s sin a), r^2 + s^2 = 1 (two polar angles, one
// per pair of quaternion coordinates, and the split s^2 between the pairs). A box is
// a in [a1, a2], b in [b1, b2] (each modulo pi: q and -q lie in the same box), s^2 in [l, u],
// described by at most four quadratic forms c_j(q) >= 0:
//
//   wedge of the (q2, q3) angle, a in [a1, a2]:  (A.p)(B.p), p = (q2, q3), A = (-sin a1, cos a1),
//                                                 B = (sin a2, -cos a2)   (0 < a2 - a1 < pi)
//   wedge of the (q0, q1) angle, b in [b1, b2]:  the same with p = (q0, q1)
//   s^2 >= l:  q2^2 + q3^2 - l |q|^2,     s^2 <= u:  u |q|^2 - q2^2 - q3^2
//
// (on p = rho (cos phi, sin phi), (A.p)(B.p) = rho^2 sin(phi - a1) sin(a2 - phi)). The wedges of
// the (q2, q3) angle alone are the slices' wedges (slices.h: a slice holds the (q0, q1) plane and
// the direction (cos a, sin a) of the (q2, q3) plane); they all share the plane q2 = q3 = 0,
// which no split of that angle separates: the other angle (the second family of wedges) and the
// s^2 split do. On each box the localized bound of localized.h with its forms,
//
//   max gamma  s.t.  p4 - gamma |q|^4 = v^T B v + sum_j (q^T S_j q) c_j(q),  B, S_j PSD,
//
// bounds min_box p4 rigorously (localized.h's rigorous form). Branch and bound, best first:
// U = the best polished minimum known (the caller's candidates; each open box's moments add
// theirs); a box is closed when its bound reaches the target T (its SDP stops there): T = U - tol,
// or higher where other minima lie within tol of U (ties: WedgeOptions::tie_margin); the open box
// with the lowest bound (ties: the oldest) is split in two: across the (q2, q3) angle, or, where
// that cut stalled (the box's SDP gained under a quarter of its parent's gap to T), across its
// longest side (lengths on S^3: s_max (a2 - a1), r_max (b2 - b1), and the arc of s); children
// start from the parent's bound. The global bound is the least bound over the leaves; it proves U when every
// leaf closed. Serial and deterministic. Budget: max_wedges SDPs. Assumes p4's Gram matrix PSD and O(1) (the
// cost's).
#pragma once

#include <Eigen/Core>
#include <limits>

#include "sos/quartic.h"
#include "sos/relaxation.h"
#include "sos/sdp.h"

namespace sospnp::detail {

// (A.p)(B.p) of the wedge a in [th1, th2] of the (q2, q3) angle as a 4x4 symmetric matrix (only
// the (q2, q3) block is set); pair = 0 gives the wedge of the (q0, q1) angle instead.
Eigen::Matrix4d wedge_form(double th1, double th2, int pair = 1);

// A box of the branch and bound (see the header); the full ranges are a, b in [0, pi], s^2 in [0, 1].
struct WedgeBox {
  double a1 = 0, a2 = 3.14159265358979323846;  // (q2, q3) angle
  double b1 = 0, b2 = 3.14159265358979323846;  // (q0, q1) angle
  double l = 0, u = 1;                         // s^2 = q2^2 + q3^2
  // The box's quadratic forms (at most 4; a full range adds none); returns their count.
  int forms(Eigen::Matrix4d* C) const;
  bool contains(const Eigen::Vector4d& q) const;  // |q| = 1
};

struct WedgeOptions {
  int max_wedges = 64;       // SDPs at most
  int initial = 4;           // boxes to start with: wedges of the (q2, q3) angle of width pi / initial
  double abs_tolerance = 0;  // closed when LB >= U - (abs + rel U), normalised units
  double rel_tolerance = 0;
  // false: cut only the (q2, q3) angle (the first family alone; test and bench control).
  bool boxes = true;
  // Ties: minima within tol of U may be the pose returned (one with more points in front), and
  // a certificate on a tie c needs LB >= c - tol(c). The leaves aim at that for the worst tie,
  // capped at U - tie_margin tol(U) (1 gives the plain U - tol).
  double tie_margin = 0.01;
  SdpOptions sdp;
  bool negate = false;  // test control only: use -c (the complement), which is NOT a valid bound
};

struct WedgeBound {
  double lower_bound = -std::numeric_limits<double>::infinity();  // rigorous, on S^3 (normalised)
  double upper_bound = std::numeric_limits<double>::infinity();   // U at the end
  int n_sdps = 0;
  int iterations = 0;  // interior-point iterations over all boxes
  int leaves = 0;
  int open_leaves = 0;  // leaves below U - tol at the end (0 when closed)
  bool closed = false;  // every leaf reached U - tol: U is proven
};

// minima: the caller's candidates (U = their best); the boxes' candidates are added.
WedgeBound wedge_branch_and_bound(const Quartic4& p4, Minima& minima, const WedgeOptions& opt);

}  // namespace sospnp::detail
