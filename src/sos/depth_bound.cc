// The certified minimum in front of the camera: see depth_bound.h.
#include "sos/depth_bound.h"

#include <Eigen/LU>
#include <algorithm>
#include <array>
#include <cmath>

#include "linalg/symmetric_eigen.h"
#include "sos/localized.h"
#include "sos/relaxation.h"
#include "sos/sphere_newton.h"
#include "sos/wedges.h"

namespace sospnp::detail {

bool all_in_front(const std::vector<Eigen::Matrix4d>& depths, const Eigen::Vector4d& q) {
  const Eigen::Vector4d u = q.normalized();
  for (const Eigen::Matrix4d& M : depths)
    if (u.dot(M * u) < -1e-12 * M.norm()) return false;
  return true;
}

namespace {

// The localized bound with the constraints C (1 <= C.size() <= 8).
LocalizedOutput solve_any(const Quartic4& p4, const std::vector<Eigen::Matrix4d>& C, const SdpOptions& sdp,
                          double stop_at) {
  return localized_bound_n(p4, C.data(), static_cast<int>(C.size()), sdp, stop_at);
}

}  // namespace

Eigen::Vector4d active_depth_polish(const Quartic4& p4, const std::vector<Eigen::Matrix4d>& depths,
                                    const Eigen::Vector4d& q0) {
  constexpr int kMaxActive = 3;
  Eigen::Vector4d q = q0.normalized();
  std::array<int, kMaxActive> act{};
  std::array<double, kMaxActive> dv{};
  int k = 0;
  for (size_t i = 0; i < depths.size(); ++i) {
    const double d = q.dot(depths[i] * q);
    if (d >= 1e-4) continue;
    if (k < kMaxActive) {
      act[k] = static_cast<int>(i);
      dv[k++] = d;
    } else {  // keep the three smallest
      const int j = static_cast<int>(std::max_element(dv.begin(), dv.end()) - dv.begin());
      if (d < dv[j]) act[j] = static_cast<int>(i), dv[j] = d;
    }
  }
  if (k == 0) return q;
  // Newton on the KKT system of min p4 s.t. |q|^2 = 1, d_a(q) = 0 (a active):
  // grad p4 - 2 mu q - sum 2 lam_a M_a q = 0.
  using Mat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 8, 8>;
  using Vec = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, 8, 1>;
  const int m = 5 + k;
  const HessianForm<4> hf(p4);
  Eigen::Vector4d g;
  Eigen::Matrix4d h;
  double mu = 2 * p4.value(q);
  std::array<double, kMaxActive> lam{};
  const double scale = std::max(p4.G.diagonal().cwiseAbs().maxCoeff(), 1e-300);
  for (int it = 0; it < 40; ++it) {
    hf.derivatives(q, g, h);
    Mat J = Mat::Zero(m, m);
    Vec F = Vec::Zero(m);
    Eigen::Vector4d r = g - 2 * mu * q;
    Eigen::Matrix4d Hl = h - 2 * mu * Eigen::Matrix4d::Identity();
    for (int a = 0; a < k; ++a) {
      const Eigen::Vector4d Mq = depths[act[a]] * q;
      r -= 2 * lam[a] * Mq;
      Hl -= 2 * lam[a] * depths[act[a]];
      J.block<4, 1>(0, 5 + a) = -2 * Mq;
      J.block<1, 4>(5 + a, 0) = 2 * Mq.transpose();
      F[5 + a] = q.dot(Mq);
    }
    J.topLeftCorner<4, 4>() = Hl;
    J.block<4, 1>(0, 4) = -2 * q;
    J.block<1, 4>(4, 0) = 2 * q.transpose();
    F.head<4>() = r;
    F[4] = q.squaredNorm() - 1;
    if (F.cwiseAbs().maxCoeff() <= 1e-15 * scale) break;
    const Eigen::FullPivLU<Mat> lu(J);
    if (lu.rank() < m) return q0.normalized();
    const Vec dx = lu.solve(-F);
    if (!dx.allFinite()) return q0.normalized();
    q += dx.head<4>();
    mu += dx[4];
    for (int a = 0; a < k; ++a) lam[a] += dx[5 + a];
    if (dx.head<4>().norm() < 1e-15) break;
  }
  if (!q.allFinite()) return q0.normalized();
  return q.normalized();
}

DepthBound depth_bound(const Quartic4& p4, const std::vector<Eigen::Matrix4d>& depths,
                       const Eigen::Vector4d& start, const std::vector<Eigen::Vector4d>& front,
                       const DepthBoundOptions& opt) {
  DepthBound out;
  // Unit spectral norm per point: the bound's term lambda_min(S_i) max d_i stays O(1).
  std::vector<Eigen::Matrix4d> scaled;
  scaled.reserve(depths.size());
  for (const Eigen::Matrix4d& M : depths) {
    const Eigen::Vector4d ev = symmetric_eigenvalues<4>(M);
    const double s = std::max(std::abs(ev[0]), std::abs(ev[3]));
    scaled.push_back(s > 0 ? (M / s).eval() : M);
  }
  // Above every value of p4 on S^3 (header: p4 <= lambda_max(G) there), with a margin for the
  // eigenvalue's rounding: a bound past it proves its region empty of F.
  const double cap = symmetric_eigenvalues<10>(p4.G)[9] + 1e-9 * std::max(p4.G.norm(), 1.0) + 1e-12;
  const auto offer = [&](const Eigen::Vector4d& q0) {
    const Eigen::Vector4d q = q0.normalized();
    if (!q.allFinite() || !all_in_front(scaled, q)) return;
    const double v = p4.value(q);
    if (v < out.value) {
      out.value = v;
      out.q = q[0] < 0 ? (-q).eval() : q;
      out.found = true;
    }
  };
  const auto offer_all = [&](const LocalizedOutput& r) {
    const Candidates c = candidate_minimisers(r.moments);
    for (int k = 0; k < c.count; ++k) {
      offer(c.q[k]);
      offer(active_depth_polish(p4, scaled, c.q[k]));
      double v = 0;
      offer(sphere_newton(p4, c.q[k], &v));
    }
    return c;
  };
  for (const Eigen::Vector4d& q : front) offer(q);
  const auto tol = [&](double u) { return opt.abs_tolerance + opt.rel_tolerance * std::abs(u); };
  const auto stop_at = [&] { return out.found ? std::min(cap, out.value - tol(out.value)) : cap; };
  const auto closes = [&](double lb) { return out.found && lb >= out.value - tol(out.value); };
  // The solves that prove nothing unless they reach stop_at (which they check at every
  // iteration) need not converge to the last digits: a duality gap of a tenth of the closing
  // tolerance (or 1e-7 of cap while no point of F is known) leaves their bound within that of
  // the optimum and their moments good enough to pick the next cut (docs/in_front.md). This halves
  // their iterations; every bound stays rigorous (any dual iterate is feasible, localized.h).
  const auto loose = [&] {
    SdpOptions s = opt.sdp;
    const double gap = out.found ? 0.1 * tol(out.value) : 1e-7 * cap;
    s.gap_tolerance = std::max(s.gap_tolerance, gap);
    return s;
  };

  // Phase 1: the cutting plane.
  std::vector<Eigen::Matrix4d> imposed;
  Eigen::Vector4d cur = start.normalized();
  const int kmax = std::clamp(opt.max_constraints, 0, 7);
  while (static_cast<int>(out.constraints.size()) < kmax) {
    // The most negative depth at the current point, among those not imposed yet.
    int worst = -1;
    double dmin = 0;
    for (size_t i = 0; i < scaled.size(); ++i) {
      if (std::find(out.constraints.begin(), out.constraints.end(), static_cast<int>(i)) !=
          out.constraints.end())
        continue;
      const double d = cur.dot(scaled[i] * cur);
      if (d < dmin) {
        dmin = d;
        worst = static_cast<int>(i);
      }
    }
    if (worst < 0) break;  // cur is in F: no cut left
    out.constraints.push_back(worst);
    imposed.push_back(scaled[worst]);
    const LocalizedOutput r = solve_any(p4, imposed, loose(), stop_at());
    ++out.n_sdps;
    out.iterations += r.iterations;
    out.lower_bound = std::max(out.lower_bound, r.lower_bound);
    if (r.lower_bound >= cap) {
      out.empty = true;
      out.found = false;  // (cannot have been: F is empty)
      return out;
    }
    if (closes(out.lower_bound)) break;
    const Candidates c = offer_all(r);
    if (closes(out.lower_bound) || c.count == 0) break;
    cur = c.q[0];
  }
  if (closes(out.lower_bound) || imposed.empty() || opt.max_wedges <= 0) {
    out.closed = closes(out.lower_bound);
    return out;
  }

  // Phase 2: wedges, each with the imposed constraints (wedges.h for the wedge and its split).
  struct Leaf {
    double th1, th2, lb;
  };
  const double kPi = 3.14159265358979323846;
  std::vector<Leaf> todo, open;
  for (int k = 0; k < 4; ++k) todo.push_back({k * kPi / 4, (k + 1) * kPi / 4, out.lower_bound});
  std::vector<Leaf> done;  // closed or empty
  std::vector<Eigen::Matrix4d> C = imposed;
  C.push_back(Eigen::Matrix4d::Zero());
  while (!todo.empty()) {
    const Leaf w = todo.front();
    todo.erase(todo.begin());
    if (out.n_wedges >= opt.max_wedges) {
      open.push_back(w);
      continue;
    }
    C.back() = wedge_form(w.th1, w.th2);
    const LocalizedOutput r = solve_any(p4, C, loose(), stop_at());
    ++out.n_sdps;
    ++out.n_wedges;
    out.iterations += r.iterations;
    const double lb = std::max(r.lower_bound, w.lb);
    if (lb >= cap) {  // no point of F in this wedge
      done.push_back({w.th1, w.th2, std::numeric_limits<double>::infinity()});
      continue;
    }
    if (!closes(lb)) offer_all(r);
    if (closes(lb)) {
      done.push_back({w.th1, w.th2, lb});
    } else if (out.n_wedges + static_cast<int>(todo.size()) + 2 <= opt.max_wedges) {
      const double mid = 0.5 * (w.th1 + w.th2);
      todo.push_back({w.th1, mid, lb});
      todo.push_back({mid, w.th2, lb});
    } else {
      open.push_back({w.th1, w.th2, lb});
    }
  }
  // The bound over F: the least over the leaves (the wedges cover S^3).
  double lb = std::numeric_limits<double>::infinity();
  for (const Leaf& l : done) lb = std::min(lb, l.lb);
  for (const Leaf& l : open) lb = std::min(lb, l.lb);
  if (open.empty() && !std::isfinite(lb)) {  // every wedge empty of F
    out.empty = true;
    out.found = false;
    return out;
  }
  // Leaves closed against an older U stay closed against the final one (U only falls).
  out.lower_bound = std::max(out.lower_bound, lb);
  out.closed = open.empty() && closes(out.lower_bound);
  return out;
}

}  // namespace sospnp::detail
