#include "sos/relaxation.h"

#include <Eigen/Geometry>
#include <cmath>
#include <limits>

#include "linalg/symmetric_eigen.h"
#include "sos/certificate.h"
#include "sos/twin_certificate.h"

namespace sospnp::detail {

namespace {

using Mat10 = Eigen::Matrix<double, 10, 10>;

using ImageProblem = ImageFormProblem<4>;
const ImageProblem& image_template() { return image_form_template<4>(); }

// Moment form: moments y_a of the 34 quartic monomials other than w^4 (eliminated through
// L(|q|^4) = 1): M(y) = E_0 + sum_a y_a (E_a - h_a E_0) PSD, min L(p4).
using MomentProblem = SdpProblem<10, 34, 4>;
struct MomentTemplate {
  MomentProblem p;
  std::array<int, 34> monomial;  // quartic index of each variable
};
const MomentTemplate& moment_template() {
  static const MomentTemplate m = [] {
    const Basis4& B = Basis4::get();
    MomentTemplate t;
    const int a0 = 0;  // w^4 is the first quartic monomial, and only v_0 v_0 produces it
    t.p.C.setZero();
    t.p.C(0, 0) = 1.0;
    int k = 0;
    for (int a = 0; a < 35; ++a) {
      if (a == a0) continue;
      t.monomial[k] = a;
      for (int i = 0; i < 10; ++i)
        for (int j = i; j < 10; ++j)
          if (B.product[i][j] == a) t.p.A[k].add(i, j, -1.0);
      if (B.h[a] != 0) t.p.A[k].add(0, 0, B.h[a]);
      ++k;
    }
    t.p.b.setZero();
    return t;
  }();
  return m;
}

}  // namespace

double rigorous_lower_bound(const Quartic4& p4, double gamma, const Mat10& B) {
  const Basis4& basis = Basis4::get();
  const auto e = (p4.coefficients() - gamma * basis.h - basis.coefficients(B)).eval();
  const double margin = 1e-13 * B.norm();
  double lmin_term = 0.0;
  Eigen::LLT<Mat10> ch(B - margin * Mat10::Identity());
  if (ch.info() != Eigen::Success) { lmin_term = std::min(0.0, symmetric_eigenvalues<10>(B)[0] - margin); }
  return gamma + lmin_term - e.cwiseAbs().sum();
}

void Minima::add_polished(const Quartic4& p4, const Eigen::Vector4d& q0) {
  double v = 0;
  Eigen::Vector4d qn = sphere_newton(p4, q0, &v);
  if (qn[0] < 0) qn = -qn;
  for (int k = 0; k < count; ++k)
    if (std::abs(q[k].dot(qn)) > 1.0 - 1e-9) return;
  if (count < static_cast<int>(q.size())) {
    q[count] = qn;
    value[count] = v;
    ++count;
  }
}

double Minima::best() const {
  double b = std::numeric_limits<double>::infinity();
  for (int k = 0; k < count; ++k) b = std::min(b, value[k]);
  return b;
}

namespace {

// Early stop for the interior-point method: polish candidates from the moment matrix once
// <X, S> is small, then stop as soon as the rigorous bound certifies the best of them.
// A start for planar scenes (twin axis n), where the cost's linear estimate is ill-posed (P has
// a 3-dimensional kernel): p4 = r^T P r sees only R's columns along the plane, C = R [b1 b2]
// (b1, b2 = n x b1, n orthonormal), so C is taken from the eigenvector of least eigenvalue of the
// 6 x 6 restriction of P, made an orthonormal pair (polar factor) and completed by c1 x c2
// (either sign of the eigenvector: the two signs are the twins). P = Lr^T G Lr with
// Lr = H^-1 L^T / 4 (L H^-1 L^T = 4 I), exact for G = L^T P L. False if C has rank < 2.
bool planar_start(const Quartic4& p4, const Eigen::Vector3d& n, Eigen::Vector4d& q) {
  const Basis4& basis = Basis4::get();
  const Eigen::Matrix<double, 10, 9> Lr =
      0.25 * basis.H.diagonal().cwiseInverse().asDiagonal() * rotation_from_quadratics().transpose();
  const Eigen::Matrix<double, 9, 9> P = Lr.transpose() * p4.G * Lr;
  Eigen::Vector3d b1 = n.unitOrthogonal();
  const Eigen::Vector3d b2 = n.cross(b1);
  Eigen::Matrix<double, 9, 6> Mb = Eigen::Matrix<double, 9, 6>::Zero();
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      Mb(3 * i + j, i) = b1[j];
      Mb(3 * i + j, 3 + i) = b2[j];
    }
  const Eigen::Matrix<double, 6, 6> Pt = Mb.transpose() * P * Mb;
  const SymmetricEigen<6> es = symmetric_eigen<6>(Pt);
  Eigen::Matrix<double, 3, 2> C;
  C << es.vectors.col(0).head<3>(), es.vectors.col(0).tail<3>();
  const SymmetricEigen<2> es2 = symmetric_eigen<2>((C.transpose() * C).eval());
  if (!(es2.values[0] > 1e-12 * es2.values[1])) return false;
  C = C * (es2.vectors * es2.values.cwiseInverse().cwiseSqrt().asDiagonal() * es2.vectors.transpose());
  Eigen::Matrix3d Rc, Rb;
  Rc << C.col(0), C.col(1), C.col(0).cross(C.col(1));
  Rb << b1, b2, n;
  q = rotation_to_quaternion(Rc * Rb.transpose());
  return q.allFinite();
}

// Try to certify the best minimum found so far (and its twin) by projection: from B0 (an
// interior-point iterate, as a Gram matrix of p4 - f |q|^4), or in closed form (B0 null:
// certify_minimum, or for a planar scene's twin pair certify_twin_minimum, twin_certificate.h).
struct ProjectionAttempt {
  const Quartic4& p4;
  CertifyTarget target;
  Minima& minima;
  ProjectionCertificate<4> result;
  double value = 0;  // the certified minimum
  bool operator()(const Mat10* S, double gamma) {
    if (minima.count == 0) return false;
    int b = 0;
    for (int k = 1; k < minima.count; ++k)
      if (minima.value[k] < minima.value[b]) b = k;
    double f = minima.value[b];
    const Eigen::Vector4d q1 = minima.q[b];
    ProjectionCertificate<4> pc;
    if (target.twin_axis) {
      double f2 = 0;
      const Eigen::Vector4d q2 = sphere_newton(p4, twin_map(q1, *target.twin_axis), &f2);
      minima.add_polished(p4, q2);
      f = std::min(f, f2);
      if (S) {
        const std::array<Eigen::Vector4d, 2> qs{q1, q2};
        pc = certify_by_projection<4, 2>(p4, qs, f, (*S + (gamma - f) * Basis4::get().H).eval());
      } else {
        pc = certify_twin_minimum(p4, q1, *target.twin_axis, f);
      }
    } else {
      pc = S ? certify_by_projection<4, 1>(p4, {q1}, f, (*S + (gamma - f) * Basis4::get().H).eval())
             : certify_minimum<4>(p4, q1, f);
    }
    if (!pc.ok || f - pc.lower_bound > target.abs_tolerance + target.rel_tolerance * f) return false;
    result = pc;
    value = f;
    return true;
  }
};

// Early stop for the interior-point method. Image form: after each iteration, polish the
// leading candidate of the moment matrix (again whenever <X, S> has fallen 100-fold) and try the
// projection certificate from the current dual iterate. Both forms: once <X, S> is small, polish
// all candidates and stop as soon as the rigorous bound of the iterate certifies the best.
template <int M>
struct CertificateStop {
  const Quartic4& p4;
  const CertifyTarget& target;
  bool moments_are_primal;  // image form: X is the moment matrix; moment form: S is
  Minima& minima;
  double c0;                             // moment form: gamma = c0 - X(0,0)
  ProjectionAttempt* attempt = nullptr;  // image form
  double extracted_at = std::numeric_limits<double>::infinity();
  bool all_extracted = false;
  bool operator()(const SdpSolution<10, M>& s) {
    const double xs = s.X.cwiseProduct(s.S).sum();
    const Mat10& moments = moments_are_primal ? s.X : s.S;
    if (xs <= 1e-5 && !all_extracted) {
      const Candidates c = candidate_minimisers(moments);
      for (int k = 0; k < c.count; ++k) minima.add_polished(p4, c.q[k]);
      all_extracted = true;
      extracted_at = xs;
    }
    if (attempt) {
      if (xs <= 1e-2 * extracted_at) {
        minima.add_polished(p4, candidate_minimisers(moments).q[0]);
        extracted_at = xs;
      }
      if ((*attempt)(&s.S, s.y[0])) return true;
    }
    if (!all_extracted) return false;
    const double fhat = minima.best();
    const double gamma = moments_are_primal ? s.y[0] : c0 - s.X(0, 0);
    const Mat10& gram = moments_are_primal ? s.S : s.X;
    if (fhat - gamma > target.abs_tolerance + target.rel_tolerance * fhat) return false;
    const double lb = rigorous_lower_bound(p4, gamma, gram);
    return fhat - lb <= target.abs_tolerance + target.rel_tolerance * fhat;
  }
};

// Algorithm 1 in the moment form (the primal of the image form: X the Gram matrix of p4 - gamma,
// S the moments), into out.
void solve_moment_form(const Quartic4& p4, const SdpOptions& options, const CertifyTarget* target,
                       RelaxationOutput& out) {
  const Basis4& basis = Basis4::get();
  const MomentTemplate& t = moment_template();
  MomentProblem prob = t.p;
  const auto c = p4.coefficients();
  for (int k = 0; k < 34; ++k) {
    const int a = t.monomial[k];
    prob.b[k] = -(c[a] - basis.h[a] * c[0]);
  }
  SdpSolver<10, 34, 4> solver(prob);
  Eigen::Matrix<double, 34, 1> y0;
  for (int k = 0; k < 34; ++k) {
    // E[q^a] on S^3 from the centre matrix: any (i, j) with v_i v_j = q^a.
    const int a = t.monomial[k];
    double m = 0;
    for (int i = 0; i < 10 && m == 0; ++i)
      for (int j = 0; j < 10; ++j)
        if (basis.product[i][j] == a) {
          m = basis.centre(i, j);
          break;
        }
    y0[k] = m;
  }
  const Mat10 X0 = p4.G + basis.H;
  SdpSolution<10, 34> sol;
  if (target) {
    sol = solver.solve(X0, y0, options, CertificateStop<34>{p4, *target, false, out.minima, c[0]});
  } else {
    sol = solver.solve(X0, y0, options);
  }
  out.gram = sol.X;
  out.gamma = c[0] - sol.X(0, 0);
  out.moments = sol.S;
  out.iterations = sol.iterations;
  out.status = sol.status;
  out.stopped_early = sol.stopped_early;
}

}  // namespace

RelaxationOutput solve_relaxation(const Quartic4& p4, const SdpOptions& options, Formulation formulation,
                                  const CertifyTarget* target) {
  const Basis4& basis = Basis4::get();
  RelaxationOutput out;
  if (formulation == Formulation::kImage) {
    ImageProblem prob = image_template();
    prob.C = p4.G;
    SdpSolver<10, 21, 10> solver(prob);
    Eigen::Matrix<double, 21, 1> y0 = Eigen::Matrix<double, 21, 1>::Zero();
    y0[0] = -0.5;  // S = G0 + H/2 is positive definite; measured: fewer iterations than -1
    SdpSolution<10, 21> sol;
    ProjectionAttempt attempt{p4, target ? *target : CertifyTarget{}, out.minima, {}, 0.0};
    const auto certified_by_projection = [&] {
      // The certified minimum is the SDP optimum; its moment matrix is v v^T.
      out.gamma = attempt.value;
      out.gram = attempt.result.B;
      out.lower_bound = attempt.result.lower_bound;
      out.stopped_early = out.projected = true;
      out.status = SdpStatus::kConverged;
      int b = 0;
      for (int k = 1; k < out.minima.count; ++k)
        if (out.minima.value[k] < out.minima.value[b]) b = k;
      const Eigen::Matrix<double, 10, 1> v = basis.quadratics(out.minima.q[b]);
      out.moments = v * v.transpose();
      return out;
    };
    if (target && target->start) {
      Eigen::Vector4d qp;
      if (target->closed_form && target->twin_axis && planar_start(p4, *target->twin_axis, qp)) {
        out.minima.add_polished(p4, qp);
        if (attempt(nullptr, 0.0)) {
          out.iterations = 0;
          return certified_by_projection();
        }
      }
      out.minima.add_polished(p4, *target->start);
      if (target->closed_form && attempt(nullptr, 0.0)) {
        out.iterations = 0;
        return certified_by_projection();
      }
    }
    if (target) {
      sol = solver.solve(
          basis.centre, y0, options,
          CertificateStop<21>{p4, *target, true, out.minima, 0.0, target->project ? &attempt : nullptr});
    } else {
      sol = solver.solve(basis.centre, y0, options);
    }
    out.gamma = sol.y[0];
    out.gram = sol.S;
    out.moments = sol.X;
    out.iterations = sol.iterations;
    out.status = sol.status;
    out.stopped_early = sol.stopped_early;
    if (attempt.result.ok) return certified_by_projection();
  } else {
    solve_moment_form(p4, options, target, out);
  }
  out.lower_bound = rigorous_lower_bound(p4, out.gamma, out.gram);
  return out;
}

Candidates candidate_minimisers(const Mat10& moments) {
  const Eigen::Matrix4d m4 = Basis4::get().second_moments(moments);
  const SymmetricEigen<4> es = symmetric_eigen<4>(m4);
  Candidates c;
  const double lmax = es.values[3];
  for (int k = 3; k >= 0; --k)
    if (k == 3 || es.values[k] > 1e-3 * lmax) c.push(es.vectors.col(k));
  if (es.values[2] > 1e-3 * lmax) {
    c.push(es.vectors.col(3) + es.vectors.col(2));
    c.push(es.vectors.col(3) - es.vectors.col(2));
  }
  return c;
}

}  // namespace sospnp::detail
