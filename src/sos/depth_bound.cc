// The certified minimum in front of the camera: see depth_bound.h.
#include "sos/depth_bound.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>

#include "sos/localized.h"
#include "sos/relaxation.h"
#include "sos/sphere_newton.h"

namespace sospnp::detail {

bool all_in_front(const std::vector<Eigen::Matrix4d>& depths, const Eigen::Vector4d& q) {
  const Eigen::Vector4d u = q.normalized();
  for (const Eigen::Matrix4d& M : depths)
    if (u.dot(M * u) < -1e-12 * M.norm()) return false;
  return true;
}

namespace {

template <int K>
LocalizedOutput solve_k(const Quartic4& p4, const std::vector<Eigen::Matrix4d>& scaled,
                        const std::vector<int>& idx, const SdpOptions& sdp, double stop_at) {
  std::array<Eigen::Matrix4d, K> C;
  for (int j = 0; j < K; ++j) C[j] = scaled[idx[j]];
  return localized_bound<K>(p4, C, sdp, stop_at);
}

}  // namespace

DepthBound depth_bound(const Quartic4& p4, const std::vector<Eigen::Matrix4d>& depths,
                       const Eigen::Vector4d& start, const std::vector<Eigen::Vector4d>& front,
                       const DepthBoundOptions& opt) {
  DepthBound out;
  // Unit spectral norm per point: the bound's term lambda_min(S_i) max d_i stays O(1).
  std::vector<Eigen::Matrix4d> scaled;
  scaled.reserve(depths.size());
  for (const Eigen::Matrix4d& M : depths) {
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> es(M, Eigen::EigenvaluesOnly);
    const double s = std::max(std::abs(es.eigenvalues()[0]), std::abs(es.eigenvalues()[3]));
    scaled.push_back(s > 0 ? (M / s).eval() : M);
  }
  const auto offer = [&](const Eigen::Vector4d& q0) {
    const Eigen::Vector4d q = q0.normalized();
    if (!all_in_front(scaled, q)) return;
    const double v = p4.value(q);
    if (v < out.value) {
      out.value = v;
      out.q = q[0] < 0 ? (-q).eval() : q;
      out.found = true;
    }
  };
  for (const Eigen::Vector4d& q : front) offer(q);
  const auto tol = [&](double u) { return opt.abs_tolerance + opt.rel_tolerance * std::abs(u); };
  Eigen::Vector4d cur = start.normalized();
  const int kmax = std::min(opt.max_constraints, 3);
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
    const double stop_at = out.found ? out.value - tol(out.value) : std::numeric_limits<double>::infinity();
    LocalizedOutput r;
    switch (out.constraints.size()) {
      case 1: r = solve_k<1>(p4, scaled, out.constraints, opt.sdp, stop_at); break;
      case 2: r = solve_k<2>(p4, scaled, out.constraints, opt.sdp, stop_at); break;
      default: r = solve_k<3>(p4, scaled, out.constraints, opt.sdp, stop_at); break;
    }
    ++out.n_sdps;
    out.iterations += r.iterations;
    out.lower_bound = std::max(out.lower_bound, r.lower_bound);
    if (out.found && out.lower_bound >= out.value - tol(out.value)) break;
    const Candidates c = candidate_minimisers(r.moments);
    for (int k = 0; k < c.count; ++k) {
      offer(c.q[k]);
      double v = 0;
      offer(sphere_newton(p4, c.q[k], &v));
    }
    if (out.found && out.lower_bound >= out.value - tol(out.value)) break;
    if (c.count == 0) break;
    cur = c.q[0];
  }
  out.closed = out.found && out.lower_bound >= out.value - tol(out.value);
  return out;
}

}  // namespace sospnp::detail
