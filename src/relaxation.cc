#include "relaxation.h"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <limits>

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
  if (ch.info() != Eigen::Success) {
    Eigen::SelfAdjointEigenSolver<Mat10> es(B, Eigen::EigenvaluesOnly);
    lmin_term = std::min(0.0, es.eigenvalues()[0] - margin);
  }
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
template <int M>
struct CertificateStop {
  const Quartic4& p4;
  const CertifyTarget& target;
  bool moments_are_primal;  // image form: X is the moment matrix; moment form: S is
  Minima& minima;
  double c0;  // moment form: gamma = c0 - X(0,0)
  bool operator()(const SdpSolution<10, M>& s) {
    const double xs = s.X.cwiseProduct(s.S).sum();
    if (xs > 1e-5) return false;
    if (minima.count == 0) {
      const Candidates c = candidate_minimisers(moments_are_primal ? s.X : s.S);
      for (int k = 0; k < c.count; ++k) minima.add_polished(p4, c.q[k]);
    }
    const double fhat = minima.best();
    const double gamma = moments_are_primal ? s.y[0] : c0 - s.X(0, 0);
    const Mat10& gram = moments_are_primal ? s.S : s.X;
    if (fhat - gamma > target.abs_tolerance + target.rel_tolerance * fhat) return false;
    const double lb = rigorous_lower_bound(p4, gamma, gram);
    return fhat - lb <= target.abs_tolerance + target.rel_tolerance * fhat;
  }
};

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
    if (target) {
      sol = solver.solve(basis.centre, y0, options, CertificateStop<21>{p4, *target, true, out.minima, 0.0});
    } else {
      sol = solver.solve(basis.centre, y0, options);
    }
    out.gamma = sol.y[0];
    out.gram = sol.S;
    out.moments = sol.X;
    out.iterations = sol.iterations;
    out.status = sol.status;
    out.stopped_early = sol.stopped_early;
  } else {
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
  out.lower_bound = rigorous_lower_bound(p4, out.gamma, out.gram);
  return out;
}

Candidates candidate_minimisers(const Mat10& moments) {
  const Eigen::Matrix4d m4 = Basis4::get().second_moments(moments);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> es(m4);
  Candidates c;
  const double lmax = es.eigenvalues()[3];
  for (int k = 3; k >= 0; --k)
    if (k == 3 || es.eigenvalues()[k] > 1e-3 * lmax) c.push(es.eigenvectors().col(k));
  if (es.eigenvalues()[2] > 1e-3 * lmax) {
    c.push(es.eigenvectors().col(3) + es.eigenvectors().col(2));
    c.push(es.eigenvectors().col(3) - es.eigenvectors().col(2));
  }
  return c;
}

}  // namespace sospnp::detail
