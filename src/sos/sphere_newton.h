// Local minimisation of a quartic form on the unit sphere S^{V-1} by Riemannian Newton steps
// with a Levenberg shift and backtracking (Absil, Mahony, Sepulchre, "Optimization Algorithms
// on Matrix Manifolds", 2008, ch. 6). Used to polish the minimisers extracted from the SDP
// to machine precision. Input: any non-zero start q.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <Eigen/QR>
#include <cmath>

#include "linalg/symmetric_eigen.h"
#include "sos/quartic.h"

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

// Solves (Ht + shift I) x = gt for the small tangent systems; returns false when shift = 0 and
// Ht - eps I is not positive definite (the caller then shifts). 2x2 in closed form.
template <int T>
bool tangent_solve(const Eigen::Matrix<double, T, T>& Ht, double shift, double eps,
                   const Eigen::Matrix<double, T, 1>& gt, Eigen::Matrix<double, T, 1>& x) {
  if constexpr (T == 2) {
    const double a = Ht(0, 0) + shift, b = Ht(0, 1), c = Ht(1, 1) + shift;
    if (shift == 0.0 && !(a > eps && (a - eps) * (c - eps) - b * b > 0.0)) return false;
    const double det = a * c - b * b;
    x << (c * gt[0] - b * gt[1]) / det, (a * gt[1] - b * gt[0]) / det;
    return std::isfinite(x[0]) && std::isfinite(x[1]);
  } else {
    using TMat = Eigen::Matrix<double, T, T>;
    if (shift == 0.0 && Eigen::LLT<TMat>(Ht - eps * TMat::Identity()).info() != Eigen::Success) return false;
    x = (Ht + shift * TMat::Identity()).ldlt().solve(gt);
    return x.allFinite();
  }
}

// final_step: a plain Newton step shorter than this is the last one, taken after checking the
// value only (no further derivatives). The gradient it leaves is of order final_step^2 times
// the form's scale (the third derivatives of a quartic on the sphere are bounded by that scale),
// at 1e-8 rounding level.
template <int V>
Eigen::Matrix<double, V, 1> sphere_newton(const QuarticForm<V>& f, Eigen::Matrix<double, V, 1> q,
                                          double* value_out = nullptr, int max_iterations = 60,
                                          double final_step = 1e-8) {
  using Vec = Eigen::Matrix<double, V, 1>;
  using Mat = Eigen::Matrix<double, V, V>;
  using Tan = Eigen::Matrix<double, V, V - 1>;
  using TMat = Eigen::Matrix<double, V - 1, V - 1>;
  using TVec = Eigen::Matrix<double, V - 1, 1>;
  q.normalize();
  Vec g;
  Mat h;
  const HessianForm<V> hf(f);
  double fq = hf.derivatives(q, g, h);
  const double scale = std::max(f.G.diagonal().cwiseAbs().maxCoeff(), 1e-300);
  for (int it = 0; it < max_iterations; ++it) {
    const Tan U = tangent_basis(q);
    const TVec gt = U.transpose() * g;
    const double gnorm = gt.norm();
    if (gnorm <= 1e-15 * scale) break;
    // Riemannian Hessian of f restricted to S: U^T (hess - (q.grad) I) U
    const TMat Ht = U.transpose() * h * U - (q.dot(g)) * TMat::Identity();
    // Plain Newton where the Hessian is safely positive definite, else a Levenberg shift.
    double shift = 0.0;
    TVec step;
    if (tangent_solve<V - 1>(Ht, 0.0, 1e-12 * scale, gt, step)) {
      step = -step;
      if (step.norm() < final_step) {
        Vec qn = q + U * step;
        qn.normalize();
        const double fn = f.value(qn);
        if (fn <= fq + 1e-15 * scale) {
          q = qn;
          fq = fn;
        }
        break;
      }
    } else {
      shift = -symmetric_eigenvalues<V - 1>(Ht)[0] + 1e-6 * scale + gnorm;
      if (!tangent_solve<V - 1>(Ht, shift, 0.0, gt, step)) break;
      step = -step;
    }
    bool accepted = false;
    for (int ls = 0; ls < 40; ++ls) {
      Vec qn = q + U * step;
      qn.normalize();
      Vec gn;
      Mat hn;
      const double fn = hf.derivatives(qn, gn, hn);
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
      shift = std::max(4.0 * shift, 1e-8 * scale + gnorm);
      if (!tangent_solve<V - 1>(Ht, shift, 0.0, gt, step)) break;
      step = -step;
    }
    if (!accepted) break;
  }
  if (value_out) *value_out = fq;
  return q;
}

// V = 4 (S^3: Algorithm 1) and V = 3 (S^2: the slices) are compiled once, in sos/sphere_newton.cc.
extern template Eigen::Matrix<double, 4, 1> sphere_newton<4>(const QuarticForm<4>&,
                                                             Eigen::Matrix<double, 4, 1>, double*, int,
                                                             double);
extern template Eigen::Matrix<double, 3, 1> sphere_newton<3>(const QuarticForm<3>&,
                                                             Eigen::Matrix<double, 3, 1>, double*, int,
                                                             double);

}  // namespace sospnp::detail
