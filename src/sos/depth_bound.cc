// The certified minimum in front of the camera: see depth_bound.h.
#include "sos/depth_bound.h"

#include <Eigen/LU>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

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

// The localized bound with the constraints C (1 <= C.size() <= 8), translation coefficients b,
// the translation free (localized.h).
LocalizedOutput solve_any(const Quartic4& p4, const std::vector<Eigen::Matrix4d>& C,
                          const std::vector<Eigen::Vector3d>& b, const FreeTranslation& ft,
                          const SdpOptions& sdp, double stop_at) {
  return localized_bound_n(p4, C.data(), static_cast<int>(C.size()), sdp, stop_at, &ft, b.data());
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

namespace {

// depth_bound's search state: the scaled depth forms, the best point of F found (in out), and
// the rules every solve shares (when a bound closes, where a solve may stop, how loosely).
class DepthSearch {
 public:
  DepthSearch(const Quartic4& p4, const std::vector<Eigen::Matrix4d>& depths,
              const std::vector<Eigen::Vector3d>& shifts, const FreeTranslation& ft,
              const DepthBoundOptions& opt, DepthBound& out)
      : p4_(p4), ft_(ft), opt_(opt), out_(out) {
    // Unit spectral norm per point (depth form and its translation coefficient alike: the sign
    // and zero set of the depth are kept): the bound's term lambda_min(S_i) max d_i stays O(1).
    scaled_.reserve(depths.size());
    bs_.reserve(depths.size());
    for (size_t i = 0; i < depths.size(); ++i) {
      const Eigen::Vector4d ev = symmetric_eigenvalues<4>(depths[i]);
      const double s = std::max(std::abs(ev[0]), std::abs(ev[3]));
      scaled_.push_back(s > 0 ? (depths[i] / s).eval() : depths[i]);
      bs_.push_back(s > 0 ? (shifts[i] / s).eval() : shifts[i]);
    }
    // p4's largest value on S^3 (p4 <= lambda_max(G) there): the scale of the loose solves' gap.
    cap_ = symmetric_eigenvalues<10>(p4.G)[9] + 1e-9 * std::max(p4.G.norm(), 1.0) + 1e-12;
  }

  void offer(const Eigen::Vector4d& q0) {
    const Eigen::Vector4d q = q0.normalized();
    if (!q.allFinite() || !all_in_front(scaled_, q)) return;
    const double v = p4_.value(q);
    if (v < out_.value) {
      out_.value = v;
      out_.q = q[0] < 0 ? (-q).eval() : q;
      out_.found = true;
    }
  }
  Candidates offer_all(const LocalizedOutput& r) {
    const Candidates c = candidate_minimisers(r.moments);
    for (int k = 0; k < c.count; ++k) {
      offer(c.q[k]);
      offer(active_depth_polish(p4_, scaled_, c.q[k]));
      double v = 0;
      offer(sphere_newton(p4_, c.q[k], &v));
    }
    return c;
  }
  bool closes(double lb) const { return out_.found && lb >= out_.value - tol(out_.value); }

  // Phase 1: the cutting plane; the constraints imposed (and their translation coefficients).
  void cutting_plane(const Eigen::Vector4d& start, std::vector<Eigen::Matrix4d>& imposed,
                     std::vector<Eigen::Vector3d>& imposed_b);
  // Phase 2: wedges, each with the imposed constraints (wedges.h for the wedge and its split).
  void wedges(const std::vector<Eigen::Matrix4d>& imposed, const std::vector<Eigen::Vector3d>& imposed_b);

  // Each bound holds over the poses with E <= the U of its solve (localized.h), each such set
  // containing E <= the final U: min over F of E >= min(LB, U).
  void finish() {
    if (out_.found) out_.lower_bound = std::min(out_.lower_bound, out_.value);
    out_.closed = closes(out_.lower_bound);
  }

 private:
  double tol(double u) const { return opt_.abs_tolerance + opt_.rel_tolerance * std::abs(u); }
  // No point of F known: nothing can close (and the bound's multipliers are not bounded by U).
  double stop_at() const {
    return out_.found ? out_.value - tol(out_.value) : std::numeric_limits<double>::infinity();
  }
  // The bound of each solve holds over the poses with E <= U (localized.h): U at its start.
  FreeTranslation translation() {
    ft_.upper = out_.found ? out_.value : std::numeric_limits<double>::infinity();
    return ft_;
  }
  // The solves that prove nothing unless they reach stop_at (which they check at every
  // iteration) need not converge to the last digits: a duality gap of a tenth of the closing
  // tolerance (or 1e-7 of cap while no point of F is known) leaves their bound within that of
  // the optimum and their moments good enough to pick the next cut (docs/in_front.md). This
  // halves their iterations; every bound stays rigorous (any dual iterate is feasible,
  // localized.h).
  SdpOptions loose() const {
    SdpOptions s = opt_.sdp;
    const double gap = out_.found ? 0.1 * tol(out_.value) : 1e-7 * cap_;
    s.gap_tolerance = std::max(s.gap_tolerance, gap);
    return s;
  }
  LocalizedOutput solve(const std::vector<Eigen::Matrix4d>& C, const std::vector<Eigen::Vector3d>& b) {
    const FreeTranslation fti = translation();
    const LocalizedOutput r = solve_any(p4_, C, b, fti, loose(), stop_at());
    ++out_.n_sdps;
    out_.iterations += r.iterations;
    return r;
  }

  const Quartic4& p4_;
  FreeTranslation ft_;
  const DepthBoundOptions& opt_;
  DepthBound& out_;
  std::vector<Eigen::Matrix4d> scaled_;
  std::vector<Eigen::Vector3d> bs_;
  double cap_ = 0;
};

void DepthSearch::cutting_plane(const Eigen::Vector4d& start, std::vector<Eigen::Matrix4d>& imposed,
                                std::vector<Eigen::Vector3d>& imposed_b) {
  Eigen::Vector4d cur = start.normalized();
  const int kmax = std::clamp(opt_.max_constraints, 0, 7);
  while (static_cast<int>(out_.constraints.size()) < kmax) {
    // The most negative depth at the current point, among those not imposed yet.
    int worst = -1;
    double dmin = 0;
    for (size_t i = 0; i < scaled_.size(); ++i) {
      if (std::find(out_.constraints.begin(), out_.constraints.end(), static_cast<int>(i)) !=
          out_.constraints.end())
        continue;
      const double d = cur.dot(scaled_[i] * cur);
      if (d < dmin) {
        dmin = d;
        worst = static_cast<int>(i);
      }
    }
    if (worst < 0) break;  // cur is in F: no cut left
    out_.constraints.push_back(worst);
    imposed.push_back(scaled_[worst]);
    imposed_b.push_back(bs_[worst]);
    const LocalizedOutput r = solve(imposed, imposed_b);
    out_.lower_bound = std::max(out_.lower_bound, r.lower_bound);
    if (closes(out_.lower_bound)) break;
    const Candidates c = offer_all(r);
    if (closes(out_.lower_bound) || c.count == 0) break;
    cur = c.q[0];
  }
}

void DepthSearch::wedges(const std::vector<Eigen::Matrix4d>& imposed,
                         const std::vector<Eigen::Vector3d>& imposed_b) {
  struct Leaf {
    double th1, th2, lb;
  };
  const double kPi = 3.14159265358979323846;
  std::vector<Leaf> todo, open;
  for (int k = 0; k < 4; ++k) todo.push_back({k * kPi / 4, (k + 1) * kPi / 4, out_.lower_bound});
  std::vector<Leaf> done;  // closed
  std::vector<Eigen::Matrix4d> C = imposed;
  std::vector<Eigen::Vector3d> Cb = imposed_b;
  C.push_back(Eigen::Matrix4d::Zero());
  Cb.push_back(Eigen::Vector3d::Zero());  // a wedge constrains q only
  while (!todo.empty()) {
    const Leaf w = todo.front();
    todo.erase(todo.begin());
    if (out_.n_wedges >= opt_.max_wedges) {
      open.push_back(w);
      continue;
    }
    C.back() = wedge_form(w.th1, w.th2);
    const LocalizedOutput r = solve(C, Cb);
    ++out_.n_wedges;
    const double lb = std::max(r.lower_bound, w.lb);
    if (!closes(lb)) offer_all(r);
    if (closes(lb)) {
      done.push_back({w.th1, w.th2, lb});
    } else if (out_.n_wedges + static_cast<int>(todo.size()) + 2 <= opt_.max_wedges) {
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
  // Leaves closed against an older U stay closed against the final one (U only falls; a leaf's
  // bound holds over E <= its U, which contains E <= the final U).
  out_.lower_bound = std::max(out_.lower_bound, lb);
  finish();
  out_.closed = open.empty() && out_.closed;
}

}  // namespace

DepthBound depth_bound(const Quartic4& p4, const std::vector<Eigen::Matrix4d>& depths,
                       const std::vector<Eigen::Vector3d>& shifts, const Eigen::Matrix3d& M_tt,
                       const Eigen::Vector4d& start, const std::vector<Eigen::Vector4d>& front,
                       const DepthBoundOptions& opt) {
  DepthBound out;
  FreeTranslation ft;
  if (depths.size() != shifts.size() || !make_free_translation(M_tt, ft)) return out;  // nothing proven
  DepthSearch search(p4, depths, shifts, ft, opt, out);
  for (const Eigen::Vector4d& q : front) search.offer(q);
  std::vector<Eigen::Matrix4d> imposed;
  std::vector<Eigen::Vector3d> imposed_b;
  search.cutting_plane(start, imposed, imposed_b);
  if (search.closes(out.lower_bound) || imposed.empty() || opt.max_wedges <= 0) {
    search.finish();
    return out;
  }
  search.wedges(imposed, imposed_b);
  return out;
}

}  // namespace sospnp::detail
