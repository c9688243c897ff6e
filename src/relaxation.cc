#include "relaxation.h"

#include <Eigen/Eigenvalues>
#include <cmath>

namespace sospnp::detail {

namespace {

using Mat10 = Eigen::Matrix<double, 10, 10>;

// Image form: max gamma s.t. G0 - gamma H + sum lambda_k N_k PSD, i.e. C = G0, A_0 = H,
// A_k = -N_k, b = e_0. The A's do not depend on the data: built once.
using ImageProblem = SdpProblem<10, 21, 10>;
const ImageProblem& image_template() {
  static const ImageProblem p = [] {
    const Basis4& B = Basis4::get();
    ImageProblem t;
    t.C.setZero();
    for (int i = 0; i < 10; ++i) t.A[0].add(i, i, B.H(i, i));
    for (int k = 0; k < 20; ++k) {
      const auto& nk = B.kernel[k];
      for (int e = 0; e < nk.count; ++e) t.A[k + 1].add(nk.row[e], nk.col[e], -nk.val[e]);
    }
    t.b.setZero();
    t.b[0] = 1.0;
    return t;
  }();
  return p;
}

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
  Eigen::SelfAdjointEigenSolver<Mat10> es(B, Eigen::EigenvaluesOnly);
  const double lmin = es.eigenvalues()[0] - 1e-14 * B.norm();
  return gamma + std::min(0.0, lmin) - e.cwiseAbs().sum();
}

RelaxationOutput solve_relaxation(const Quartic4& p4, const SdpOptions& options,
                                  Formulation formulation) {
  const Basis4& basis = Basis4::get();
  RelaxationOutput out;
  if (formulation == Formulation::kImage) {
    ImageProblem prob = image_template();
    prob.C = p4.G;
    SdpSolver<10, 21, 10> solver(prob);
    Eigen::Matrix<double, 21, 1> y0 = Eigen::Matrix<double, 21, 1>::Zero();
    y0[0] = -1.0;
    const auto sol = solver.solve(basis.centre, y0, options);
    out.gamma = sol.y[0];
    out.gram = sol.S;
    out.moments = sol.X;
    out.iterations = sol.iterations;
    out.status = sol.status;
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
          if (basis.product[i][j] == a) { m = basis.centre(i, j); break; }
      y0[k] = m;
    }
    const Mat10 X0 = p4.G + basis.H;
    const auto sol = solver.solve(X0, y0, options);
    out.gram = sol.X;
    out.gamma = c[0] - sol.X(0, 0);
    out.moments = sol.S;
    out.iterations = sol.iterations;
    out.status = sol.status;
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
