// Wedge branch and bound: see wedges.h.
#include "sos/wedges.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "sos/localized.h"

namespace sospnp::detail {

Eigen::Matrix4d wedge_form(double th1, double th2) {
  const double a0 = -std::sin(th1), a1 = std::cos(th1);
  const double b0 = std::sin(th2), b1 = -std::cos(th2);
  Eigen::Matrix4d C = Eigen::Matrix4d::Zero();
  C(2, 2) = a0 * b0;
  C(3, 3) = a1 * b1;
  C(2, 3) = C(3, 2) = 0.5 * (a0 * b1 + a1 * b0);
  return C;
}

WedgeBound wedge_branch_and_bound(const Quartic4& p4, Minima& minima, const WedgeOptions& opt) {
  WedgeBound out;
  struct Leaf {
    double th1, th2, lb;
    bool closed;
  };
  const auto tol = [&](double u) { return opt.abs_tolerance + opt.rel_tolerance * std::abs(u); };
  std::vector<Leaf> todo, leaves;
  const int m = std::max(opt.initial, 2);
  const double kPi = 3.14159265358979323846;
  for (int k = 0; k < m; ++k) todo.push_back({k * kPi / m, (k + 1) * kPi / m, 0.0, false});
  // Breadth first (the widest wedge next), so that the budget is spread evenly.
  while (!todo.empty()) {
    const Leaf w = todo.front();
    todo.erase(todo.begin());
    if (out.n_sdps >= opt.max_wedges) {
      leaves.push_back({w.th1, w.th2, w.lb, false});  // the parent's bound stands
      continue;
    }
    const double U = minima.best();
    Eigen::Matrix4d g = wedge_form(w.th1, w.th2);
    if (opt.negate) g = -g;
    const LocalizedOutput r = localized_bound<1>(p4, {g}, opt.sdp, U - tol(U));
    ++out.n_sdps;
    out.iterations += r.iterations;
    double lb = std::max(r.lower_bound, w.lb);
    if (!(lb >= U - tol(U))) {
      const Candidates c = candidate_minimisers(r.moments);
      for (int k = 0; k < c.count; ++k) minima.add_polished(p4, c.q[k]);
    }
    const double U2 = minima.best();
    if (lb >= U2 - tol(U2)) {
      leaves.push_back({w.th1, w.th2, lb, true});
    } else if (out.n_sdps + static_cast<int>(todo.size()) + 2 <= opt.max_wedges) {
      const double mid = 0.5 * (w.th1 + w.th2);
      todo.push_back({w.th1, mid, lb, false});
      todo.push_back({mid, w.th2, lb, false});
    } else {
      leaves.push_back({w.th1, w.th2, lb, false});
    }
  }
  out.upper_bound = minima.best();
  out.closed = true;
  out.lower_bound = std::numeric_limits<double>::infinity();
  for (const Leaf& l : leaves) {
    out.lower_bound = std::min(out.lower_bound, l.lb);
    out.closed = out.closed && l.lb >= out.upper_bound - tol(out.upper_bound);
  }
  out.leaves = static_cast<int>(leaves.size());
  if (leaves.empty()) out.lower_bound = -std::numeric_limits<double>::infinity();
  return out;
}

}  // namespace sospnp::detail
