#include "sos/slices.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <thread>

#include "linalg/symmetric_eigen.h"
#include "parallel/interrupt.h"
#include "parallel/thread_pool.h"
#include "sos/certificate.h"
#include "sos/face_certificate.h"
#include "sos/relaxation.h"
#include "sos/sphere_newton.h"

namespace sospnp::detail {

namespace {

using Mat6 = Eigen::Matrix<double, 6, 6>;
using Vec7 = Eigen::Matrix<double, 7, 1>;
using SliceProblem = ImageFormProblem<3>;

const SliceProblem& slice_template() { return image_form_template<3>(); }

Vec7 cold_dual() {
  Vec7 y = Vec7::Zero();
  y[0] = -1.0;
  return y;
}

}  // namespace

std::vector<Eigen::Vector2d> slice_directions(int n_slices, SliceGrid grid) {
  std::vector<Eigen::Vector2d> d;
  if (grid == SliceGrid::kAngle) {
    const int n = std::max(1, n_slices);
    d.reserve(n);
    for (int k = 0; k < n; ++k) {
      const double th = M_PI * k / n;
      d.emplace_back(std::cos(th), std::sin(th));
    }
  } else {
    const int m = std::max(2, n_slices / 2);
    d.reserve(2 * m);
    for (int k = 0; k < m; ++k) {  // family A: q3 = beta q2, beta increasing
      const double beta = -1.0 + 2.0 * k / (m - 1);
      d.emplace_back(Eigen::Vector2d(1.0, beta) / std::sqrt(1.0 + beta * beta));
    }
    for (int k = 0; k < m; ++k) {  // family B: q2 = beta q3, beta decreasing
      const double beta = 1.0 - 2.0 * k / (m - 1);
      d.emplace_back(Eigen::Vector2d(beta, 1.0) / std::sqrt(1.0 + beta * beta));
    }
  }
  return d;
}

double covering_radius(const std::vector<Eigen::Vector2d>& dirs) {
  // A point with (q2, q3) = rho (cos phi, sin phi) is at geodesic distance
  // asin(rho |sin(phi - th)|) from the slice th: the worst case is rho = 1, phi midway.
  if (dirs.empty()) return M_PI / 2;
  std::vector<double> th;
  for (const auto& d : dirs) {
    double a = std::atan2(d[1], d[0]);
    a = std::fmod(a, M_PI);
    if (a < 0) a += M_PI;
    th.push_back(a);
  }
  std::sort(th.begin(), th.end());
  double gap = th.front() + M_PI - th.back();
  for (size_t k = 1; k < th.size(); ++k) gap = std::max(gap, th[k] - th[k - 1]);
  return 0.5 * gap;
}

Eigen::Matrix<double, 4, 3> slice_embedding(const Eigen::Vector2d& d) {
  Eigen::Matrix<double, 4, 3> T = Eigen::Matrix<double, 4, 3>::Zero();
  T(0, 0) = 1.0;
  T(1, 1) = 1.0;
  T(2, 2) = d[0];
  T(3, 2) = d[1];
  return T;
}

Eigen::Matrix<double, 10, 6> quadratic_lift(const Eigen::Matrix<double, 4, 3>& T) {
  // q_a q_b = sum_{i,j} T_ai T_bj s_i s_j; collect s_i s_j (i <= j) into v3.
  const Basis4& B4 = Basis4::get();
  const Basis3& B3 = Basis3::get();
  Eigen::Matrix<double, 10, 6> M;
  for (int r = 0; r < 10; ++r) {
    const int a = B4.quad[r][0], b = B4.quad[r][1];
    for (int c = 0; c < 6; ++c) {
      const int i = B3.quad[c][0], j = B3.quad[c][1];
      M(r, c) = (i == j) ? T(a, i) * T(b, i) : T(a, i) * T(b, j) + T(a, j) * T(b, i);
    }
  }
  return M;
}

Quartic3 restrict_quartic(const Quartic4& p4, const Eigen::Matrix<double, 4, 3>& T) {
  // For a slice embedding (T = [e0 e1 (0, 0, d2, d3)], as slice_embedding makes) every q_a q_b
  // is one s_i s_j times a constant: v4 = (s0^2, s0 s1, d2 s0 s2, d3 s0 s2, s1^2, d2 s1 s2,
  // d3 s1 s2, d2^2 s2^2, d2 d3 s2^2, d3^2 s2^2), so G3 = M^T G M is a weighted sum of G's
  // entries (100 multiply-adds). Any other T: the dense product.
  Mat6 G3;
  const bool slice = T.col(0) == Eigen::Vector4d(1, 0, 0, 0) && T.col(1) == Eigen::Vector4d(0, 1, 0, 0) &&
                     T(0, 2) == 0.0 && T(1, 2) == 0.0;
  if (slice) {
    const double d2 = T(2, 2), d3 = T(3, 2);
    static constexpr std::array<int, 10> col = {0, 1, 2, 2, 3, 4, 4, 5, 5, 5};
    const std::array<double, 10> m = {1.0, 1.0, d2, d3, 1.0, d2, d3, d2 * d2, d2 * d3, d3 * d3};
    G3.setZero();
    for (int j = 0; j < 10; ++j)
      for (int i = 0; i < 10; ++i) G3(col[i], col[j]) += m[i] * m[j] * p4.G(i, j);
  } else {
    const Eigen::Matrix<double, 10, 6> M = quadratic_lift(T);
    G3 = M.transpose() * p4.G * M;
  }
  G3 = 0.5 * (G3 + G3.transpose()).eval();
  return Quartic3(G3);
}

SliceSdp solve_slice(const Quartic3& p3, const SdpOptions& opt, const SliceSdp* warm, double theta,
                     bool certify) {
  const Basis3& B = Basis3::get();
  SliceProblem prob = slice_template();
  prob.C = p3.G;
  SdpSolver<6, 7, 6> solver(prob);
  SliceSdp out;
  SdpSolution<6, 7> sol;
  bool solved = false;
  int warm_iterations = 0;
  if (warm) {
    const Mat6 X0 = (1.0 - theta) * warm->X + theta * B.centre;
    const Vec7 y0 = (1.0 - theta) * warm->y + theta * cold_dual();
    Eigen::LLT<Mat6> chs(solver.dual_slack(y0)), chx(X0);
    if (chs.info() == Eigen::Success && chx.info() == Eigen::Success) {
      sol = solver.solve(X0, y0, opt);
      warm_iterations = sol.iterations;
      // a warm start that fails to converge is retried cold (its iterations still count)
      solved = sol.status == SdpStatus::kConverged;
      out.warm = solved;
    }
  }
  if (!solved && certify) {
    // Certify-first on a cold start: after each iteration, Newton from the moment matrix's
    // leading candidate and a projection certificate from the dual iterate (generically closes
    // after two or three iterations instead of fifteen).
    SliceSdp cert;
    const auto stop = [&](const SdpSolution<6, 7>& it) {
      const SymmetricEigen<3> es = symmetric_eigen<3>(B.second_moments(it.X));
      SliceSdp prev;
      prev.gram = it.S;
      prev.G = p3.G;
      prev.value = it.y[0];  // S = G3 - y0 H3 + N(lambda): a Gram matrix of p3 - y0 |s|^4
      return certify_slice(p3, es.vectors.col(2), &prev, cert, false);
    };
    sol = solver.solve(B.centre, cold_dual(), opt, stop);
    if (sol.stopped_early) {
      cert.iterations = sol.iterations;
      return cert;
    }
    solved = sol.status == SdpStatus::kConverged;
  }
  if (!solved) sol = solver.solve(B.centre, cold_dual(), opt);
  out.gamma = sol.y[0];
  out.X = sol.X;
  out.y = sol.y;
  out.iterations = sol.iterations + (out.warm ? 0 : warm_iterations);
  out.status = sol.status;

  // Candidates: eigenvectors of the 3x3 second moments L(s_a s_b |s|^2) with non-negligible
  // eigenvalue, plus the sum and difference of the leading two when the matrix is not rank one
  // (several minima on the slice); each polished by Newton on S^2, the lowest kept.
  const Eigen::Matrix3d m3 = B.second_moments(sol.X);
  const SymmetricEigen<3> es = symmetric_eigen<3>(m3);
  const double lmax = es.values[2];
  std::array<Eigen::Vector3d, 5> cand;
  int nc = 0;
  for (int k = 2; k >= 0; --k)
    if (k == 2 || es.values[k] > 1e-3 * lmax) cand[nc++] = es.vectors.col(k);
  if (es.values[1] > 1e-3 * lmax) {
    cand[nc++] = es.vectors.col(2) + es.vectors.col(1);
    cand[nc++] = es.vectors.col(2) - es.vectors.col(1);
  }
  out.value = std::numeric_limits<double>::infinity();
  for (int k = 0; k < nc; ++k) {
    double v = 0;
    const Eigen::Vector3d s = sphere_newton<3>(p3, cand[k], &v);
    if (v < out.value) {
      out.value = v;
      out.s = s;
    }
  }
  return out;
}

// S(y) + (gamma - value) H3 = G3 - value H3 + sum lambda_k N3_k.
Mat6 solver_gram(const Quartic3& p3, const SliceSdp& s) {
  SliceProblem prob = slice_template();
  prob.C = p3.G;
  const SdpSolver<6, 7, 6> solver(prob);
  return solver.dual_slack(s.y) + (s.y[0] - s.value) * Basis3::get().H;
}

std::array<Eigen::Vector3d, 5> slice_starts(const Quartic3& p3) {
  const Basis3& B = Basis3::get();
  const Eigen::Matrix<double, 6, 1> d = B.H.diagonal().cwiseSqrt().cwiseInverse();
  Mat6 Gs = d.asDiagonal() * p3.G * d.asDiagonal();
  // Smallest eigenvector by inverse iteration (Gs is PSD: the cost's Gram matrix restricted),
  // from the v-vector of |s|^2; a heuristic start, so a few steps suffice.
  const double shift = 1e-9 * Gs.diagonal().cwiseAbs().maxCoeff() + 1e-300;
  Gs.diagonal().array() += shift;
  const Eigen::LLT<Mat6> llt(Gs);
  Eigen::Matrix<double, 6, 1> v = Eigen::Matrix<double, 6, 1>::Zero();
  for (int a = 0; a < 3; ++a) v[B.quad_index[a][a]] = 1.0 / d[B.quad_index[a][a]];
  if (llt.info() == Eigen::Success) {
    for (int it = 0; it < 6; ++it) v = llt.solve(v).normalized();
  } else {
    v = symmetric_eigen<6>(Gs).vectors.col(0);
  }
  v = d.cwiseProduct(v);
  Eigen::Matrix3d S;
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) S(a, b) = v[B.quad_index[a][b]];
  if (S.trace() < 0) S = -S;
  const Eigen::Matrix3d E = symmetric_eigen<3>(S).vectors;
  return {E.col(2), E.col(1), E.col(0), (E.col(2) + E.col(1)).normalized(),
          (E.col(2) - E.col(1)).normalized()};
}

Eigen::Vector3d slice_start(const Quartic3& p3) { return slice_starts(p3)[0]; }

bool certify_slice(const Quartic3& p3, const Eigen::Vector3d& start, const SliceSdp* prev, SliceSdp& out,
                   bool search) {
  const double scale = p3.G.diagonal().cwiseAbs().maxCoeff();
  const auto closes = [&](const ProjectionCertificate<3>& pc, double f) {
    return pc.ok && f - pc.lower_bound <= 1e-10 * scale;
  };
  // A last step below 1e-6 is taken on a value check only: it leaves a gradient of order 1e-12
  // of the scale, which the certificate's residual absorbs (closing tolerance 1e-10), and saves
  // one derivative evaluation of the usual four.
  double f = 0;
  Eigen::Vector3d s = sphere_newton<3>(p3, start, &f, 60, 1e-6);
  // The previous slice's face multipliers (or the closed form's, 0) first; the projection of
  // its Gram matrix where it has none (an interior-point certificate).
  Eigen::Vector3d mu = prev && prev->has_mu ? prev->mu : Eigen::Vector3d::Zero();
  ProjectionCertificate<3> pc;
  if (prev && !prev->has_mu) {
    const Mat6 B0 = prev->gram + p3.G - prev->G - (f - prev->value) * Basis3::get().H;
    pc = certify_by_projection<3, 1>(p3, {s}, f, B0);
  }
  bool has_mu = prev && prev->has_mu;
  if (!closes(pc, f)) {
    pc = certify_on_face(p3, s, f, mu);
    has_mu = true;
  }
  if (!closes(pc, f) && search) {
    // Newton may have found a local minimum that is not the slice's (in a chain: the slice
    // minimum moved to another basin): restart it from the eigenvector candidates of
    // slice_starts, in order, and certify the first point found lower than the best so far.
    const std::array<Eigen::Vector3d, 5> starts = slice_starts(p3);
    for (const Eigen::Vector3d& c : starts) {
      if (std::abs(c.dot(start)) >= (1.0 - 1e-12) * start.norm()) continue;  // the start tried
      double fc = 0;
      const Eigen::Vector3d sc = sphere_newton<3>(p3, c, &fc, 60, 1e-6);
      if (!(fc < f - 1e-12 * scale)) continue;
      f = fc;
      s = sc;
      mu.setZero();
      pc = certify_on_face(p3, s, f, mu);
      has_mu = true;
      if (closes(pc, f)) break;
    }
  }
  if (!closes(pc, f)) return false;
  out.gamma = f;
  out.s = s;
  out.value = f;
  out.iterations = 0;
  out.status = SdpStatus::kConverged;
  out.warm = false;
  out.projected = true;
  out.gram = pc.B;
  out.G = p3.G;
  out.mu = mu;
  out.has_mu = has_mu;
  return true;
}

SliceResult solve_slices(const Quartic4& p4, const SliceOptions& opt) {
  const std::vector<Eigen::Vector2d> dirs = slice_directions(opt.n_slices, opt.grid);
  const int n = static_cast<int>(dirs.size());
  SliceResult res;
  res.n_slices = n;
  // The angle grid's gaps are all pi / n (covering_radius() computes it from the directions).
  res.covering_radius = opt.grid == SliceGrid::kAngle ? M_PI / (2.0 * n) : covering_radius(dirs);
  res.slice_minima.assign(n, {0.0, Eigen::Vector4d::Zero()});
  res.slice_gamma.assign(n, 0.0);
  res.slice_iterations.assign(n, 0);
  std::vector<char> warm_used(n, 0);

  const int chunk = slice_chunk_length(n);
  const int n_chunks = (n + chunk - 1) / chunk;
  auto run_chunk = [&](int c) {
    const int begin = c * chunk, end = std::min(n, begin + chunk);
    SliceSdp prev, ipm;  // the previous slice; the last one solved by the interior-point method
    Eigen::Vector3d prev2 = Eigen::Vector3d::UnitX();
    bool have_ipm = false;
    for (int k = begin; k < end; ++k) {
      interruption_point();  // Ctrl-C (parallel/interrupt.h): a chain can be long
      const Eigen::Matrix<double, 4, 3> T = slice_embedding(dirs[k]);
      const Quartic3 p3 = restrict_quartic(p4, T);
      // Certify-first from the previous slice's minimiser (consecutive slices are close, and
      // share the (s0, s1) plane); an interior-point solve where the certificate does not close,
      // warm-started from the last slice it solved.
      SliceSdp cur;
      // Newton's start: the minimiser extrapolated linearly from the two previous slices (with
      // the short last step of certify_slice, 5% less time per sweep than starting from the
      // previous minimiser, in the harness of slices.h); the chain's first slice starts from
      // slice_start's heuristic.
      Eigen::Vector3d start;
      if (k == begin) {
        start = slice_start(p3);
      } else if (k >= begin + 2) {
        start = 2.0 * prev.s - (prev2.dot(prev.s) < 0 ? Eigen::Vector3d(-prev2) : prev2);
      } else {
        start = prev.s;
      }
      if (k > begin) prev2 = prev.s;
      const bool certified =
          opt.fast_certificate && certify_slice(p3, start, k > begin ? &prev : nullptr, cur);
      if (!certified) {
        const bool use_warm = opt.warm_start && have_ipm;
        cur = solve_slice(p3, opt.sdp, use_warm ? &ipm : nullptr, opt.warm_theta, opt.fast_certificate);
        if (!cur.projected) {
          // The final dual iterate as a Gram matrix of p3 - value |s|^4, for the next projection.
          cur.gram = solver_gram(p3, cur);
          cur.G = p3.G;
          ipm = cur;
          have_ipm = true;
        }
      }
      prev = cur;
      Eigen::Vector4d q = T * prev.s;
      q.normalize();
      if (q[0] < 0) q = -q;
      res.slice_minima[k] = {p4.value(q), q};
      res.slice_gamma[k] = prev.gamma;
      res.slice_iterations[k] = prev.iterations;
      warm_used[k] = prev.warm;
    }
  };

  const int threads =
      opt.num_threads > 0 ? opt.num_threads : static_cast<int>(std::thread::hardware_concurrency());
  parallel_for(n_chunks, std::max(1, threads), run_chunk);

  res.slice_warm.assign(warm_used.begin(), warm_used.end());
  res.upper_bound = std::numeric_limits<double>::infinity();
  for (int k = 0; k < n; ++k) {
    res.total_iterations += res.slice_iterations[k];
    if (res.slice_minima[k].first < res.upper_bound) {
      res.upper_bound = res.slice_minima[k].first;
      res.q_best = res.slice_minima[k].second;
    }
  }
  return res;
}

}  // namespace sospnp::detail
