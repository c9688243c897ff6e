// Branch and bound over boxes of S^3: see wedges.h and docs/wedges.md.
#include "sos/wedges.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

#include "sos/localized.h"

namespace sospnp::detail {

namespace {
constexpr double kPi = 3.14159265358979323846;

// The angle of (x, y) modulo pi, in [0, pi).
double angle_mod_pi(double x, double y) {
  double t = std::atan2(y, x);
  if (t < 0) t += kPi;
  return t >= kPi ? t - kPi : t;
}
}  // namespace

Eigen::Matrix4d wedge_form(double th1, double th2, int pair) {
  const double a0 = -std::sin(th1), a1 = std::cos(th1);
  const double b0 = std::sin(th2), b1 = -std::cos(th2);
  const int i = pair == 0 ? 0 : 2, j = i + 1;
  Eigen::Matrix4d C = Eigen::Matrix4d::Zero();
  C(i, i) = a0 * b0;
  C(j, j) = a1 * b1;
  C(i, j) = C(j, i) = 0.5 * (a0 * b1 + a1 * b0);
  return C;
}

int WedgeBox::forms(Eigen::Matrix4d* C) const {
  int k = 0;
  if (a2 - a1 < kPi) C[k++] = wedge_form(a1, a2, 1);
  if (b2 - b1 < kPi) C[k++] = wedge_form(b1, b2, 0);
  const Eigen::Vector4d s2(0, 0, 1, 1);
  if (l > 0) C[k++] = Eigen::Matrix4d(s2.asDiagonal()) - l * Eigen::Matrix4d::Identity();
  if (u < 1) C[k++] = u * Eigen::Matrix4d::Identity() - Eigen::Matrix4d(s2.asDiagonal());
  return k;
}

bool WedgeBox::contains(const Eigen::Vector4d& q) const {
  const double s2 = q[2] * q[2] + q[3] * q[3];
  if (s2 < l || s2 > u) return false;
  const bool in_a =
      a2 - a1 >= kPi || s2 == 0 || (angle_mod_pi(q[2], q[3]) >= a1 && angle_mod_pi(q[2], q[3]) <= a2);
  const bool in_b =
      b2 - b1 >= kPi || s2 == 1 || (angle_mod_pi(q[0], q[1]) >= b1 && angle_mod_pi(q[0], q[1]) <= b2);
  return in_a && in_b;
}

namespace {

struct Leaf {
  WedgeBox box;
  double lb;
  bool stalled;  // its SDP gained under a quarter of its parent's gap to the target
};

// Lengths on S^3 of the box's sides: the (q2, q3) arc at s_max, the (q0, q1) arc at r_max, and
// the arc of the s^2 range (s = sin psi).
int longest_side(const WedgeBox& b) {
  const double la = (b.a2 - b.a1) * std::sqrt(b.u);
  const double lb = (b.b2 - b.b1) * std::sqrt(1 - b.l);
  const double ls = std::asin(std::sqrt(b.u)) - std::asin(std::sqrt(b.l));
  if (la >= lb && la >= ls) return 0;
  return lb >= ls ? 1 : 2;
}

void split(const WedgeBox& b, bool boxes, WedgeBox& lo, WedgeBox& hi) {
  lo = hi = b;
  switch (boxes ? longest_side(b) : 0) {
    case 0: lo.a2 = hi.a1 = 0.5 * (b.a1 + b.a2); break;
    case 1: lo.b2 = hi.b1 = 0.5 * (b.b1 + b.b2); break;
    default: {
      const double psi = 0.5 * (std::asin(std::sqrt(b.l)) + std::asin(std::sqrt(b.u)));
      lo.u = hi.l = std::sin(psi) * std::sin(psi);
    }
  }
}

}  // namespace

WedgeBound wedge_branch_and_bound(const Quartic4& p4, Minima& minima, const WedgeOptions& opt) {
  WedgeBound out;
  const auto tol = [&](double u) { return opt.abs_tolerance + opt.rel_tolerance * std::abs(u); };
  // The bound a leaf must reach (wedges.h: the worst tie within tolerance of U, or U - tol).
  const auto target = [&]() {
    const double U = minima.best();
    double tie = U;
    for (int k = 0; k < minima.count; ++k)
      if (minima.value[k] <= U + tol(U)) tie = std::max(tie, minima.value[k]);
    return std::max(U - tol(U), std::min(tie - tol(tie), U - opt.tie_margin * tol(U)));
  };
  std::vector<Leaf> leaves;  // in creation order (the tie break)
  const auto evaluate = [&](const WedgeBox& box, double parent_lb) {
    const double T = target();
    std::array<Eigen::Matrix4d, 4> C;
    const int K = box.forms(C.data());
    if (opt.negate)
      for (int j = 0; j < K; ++j) C[j] = -C[j];
    const LocalizedOutput r = localized_bound_n(p4, C.data(), K, opt.sdp, T);
    ++out.n_sdps;
    out.iterations += r.iterations;
    const double lb = std::max(r.lower_bound, parent_lb);  // the box lies in its parent
    if (!(lb >= T)) {
      const Candidates c = candidate_minimisers(r.moments);
      for (int k = 0; k < c.count; ++k) minima.add_polished(p4, c.q[k]);
    }
    const bool stalled = std::isfinite(parent_lb) && !(r.lower_bound >= parent_lb + 0.25 * (T - parent_lb));
    leaves.push_back({box, lb, stalled});
  };
  const int m = std::max(opt.initial, 2);
  for (int k = 0; k < m; ++k) {
    WedgeBox b;
    b.a1 = k * kPi / m;
    b.a2 = (k + 1) * kPi / m;
    if (out.n_sdps < opt.max_wedges) {
      evaluate(b, -std::numeric_limits<double>::infinity());
    } else {
      leaves.push_back({b, -std::numeric_limits<double>::infinity(), false});
    }
  }
  // Best first: split the open leaf with the lowest bound (the target can rise when a new tie
  // is found, so every leaf is checked against the current one).
  while (out.n_sdps + 2 <= opt.max_wedges) {
    int worst = -1;
    const double T = target();
    for (int k = 0; k < static_cast<int>(leaves.size()); ++k)
      if (!(leaves[k].lb >= T) && (worst < 0 || leaves[k].lb < leaves[worst].lb)) worst = k;
    if (worst < 0) break;
    const Leaf parent = leaves[worst];
    leaves.erase(leaves.begin() + worst);
    WedgeBox lo, hi;
    // The first family's cut (the slices' wedges) until it stalls; then the longest side.
    split(parent.box, opt.boxes && parent.stalled, lo, hi);
    evaluate(lo, parent.lb);
    evaluate(hi, parent.lb);
  }
  out.upper_bound = minima.best();
  out.closed = true;
  out.lower_bound = std::numeric_limits<double>::infinity();
  const double T = target();
  for (const Leaf& l : leaves) {
    out.lower_bound = std::min(out.lower_bound, l.lb);
    const bool c = l.lb >= T;
    out.closed = out.closed && c;
    out.open_leaves += !c;
  }
  out.leaves = static_cast<int>(leaves.size());
  if (leaves.empty()) out.lower_bound = -std::numeric_limits<double>::infinity();
  return out;
}

}  // namespace sospnp::detail
