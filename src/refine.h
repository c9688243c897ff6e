// Local minimisation of a quartic form on the unit sphere S^{V-1} by Riemannian Newton steps
// with a Levenberg shift and backtracking (Absil, Mahony, Sepulchre, "Optimization Algorithms
// on Matrix Manifolds", 2008, ch. 6). Used to polish the minimisers extracted from the SDP
// to machine precision. Input: any non-zero start q.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <cmath>

#include "quartic.h"

namespace sospnp::detail {

// Orthonormal basis of the tangent space of S^{V-1} at the unit vector q. On S^3 the
// quaternion products q*i, q*j, q*k are one in closed form, on S^2 two cross products;
// otherwise a Householder QR.
template <int V>
Eigen::Matrix<double, V, V - 1> tangent_basis(const Eigen::Matrix<double, V, 1>& q) {
  if constexpr (V == 4) {
    const double w = q[0], x = q[1], y = q[2], z = q[3];
    Eigen::Matrix<double, 4, 3> U;
    U << -x, -y, -z, w, -z, y, z, w, -x, -y, x, w;
    return U;
  } else if constexpr (V == 3) {
    // e_a (a: the smallest |q_a|) made orthogonal to q, and q x that.
    int a = 0;
    q.cwiseAbs().minCoeff(&a);
    Eigen::Vector3d e = -q[a] * q;
    e[a] += 1.0;
    e.normalize();
    Eigen::Matrix<double, 3, 2> U;
    U.col(0) = e;
    U.col(1) = q.cross(e);
    return U;
  } else {
    Eigen::HouseholderQR<Eigen::Matrix<double, V, 1>> qr(q);
    const Eigen::Matrix<double, V, V> Qfull = qr.householderQ() * Eigen::Matrix<double, V, V>::Identity();
    return Qfull.template rightCols<V - 1>();
  }
}

template <int V>
Eigen::Matrix<double, V, 1> sphere_newton(const QuarticForm<V>& f, Eigen::Matrix<double, V, 1> q,
                                          double* value_out = nullptr, int max_iterations = 60) {
  using Vec = Eigen::Matrix<double, V, 1>;
  using Mat = Eigen::Matrix<double, V, V>;
  using Tan = Eigen::Matrix<double, V, V - 1>;
  using TMat = Eigen::Matrix<double, V - 1, V - 1>;
  using TVec = Eigen::Matrix<double, V - 1, 1>;
  q.normalize();
  Vec g;
  Mat h;
  double fq = f.derivatives(q, g, h);
  const double scale = std::max(f.G.diagonal().cwiseAbs().maxCoeff(), 1e-300);
  for (int it = 0; it < max_iterations; ++it) {
    const Tan U = tangent_basis(q);
    const TVec gt = U.transpose() * g;
    if (gt.norm() <= 1e-15 * scale) break;
    // Riemannian Hessian of f restricted to S: U^T (hess - (q.grad) I) U
    TMat Ht = U.transpose() * h * U - (q.dot(g)) * TMat::Identity();
    // Plain Newton where the Hessian is safely positive definite, else a Levenberg shift.
    double shift = 0.0;
    if (Eigen::LLT<TMat>(Ht - 1e-12 * scale * TMat::Identity()).info() != Eigen::Success) {
      Eigen::SelfAdjointEigenSolver<TMat> es(Ht, Eigen::EigenvaluesOnly);
      shift = -es.eigenvalues()[0] + 1e-6 * scale + gt.norm();
    }
    bool accepted = false;
    for (int ls = 0; ls < 40; ++ls) {
      const TVec step = -(Ht + shift * TMat::Identity()).ldlt().solve(gt);
      Vec qn = q + U * step;
      qn.normalize();
      Vec gn;
      Mat hn;
      const double fn = f.derivatives(qn, gn, hn);
      if (fn <= fq + 1e-15 * scale) {
        const bool tiny = (qn - q).norm() < 1e-15;
        q = qn;
        g = gn;
        h = hn;
        fq = fn;
        accepted = true;
        if (tiny) it = max_iterations;
        break;
      }
      shift = std::max(4.0 * shift, 1e-8 * scale + gt.norm());
    }
    if (!accepted) break;
  }
  if (value_out) *value_out = fq;
  return q;
}

}  // namespace sospnp::detail
