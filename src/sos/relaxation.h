// Algorithm 1 of Keren, Osadchy, Shahar (Sensors 2023): the homogeneous SOS relaxation
//
//   max gamma  s.t.  p4(q) - gamma |q|^4 = v(q)^T B v(q),  B (10 x 10) PSD,
//
// a lower bound on min_{|q|=1} p4(q), exact when the optimal moment matrix is rank one.
// Two equivalent SDP forms (docs/gram.md), both on our own interior-point solver:
//   * image form (default): B = G0 - gamma H + sum_k lambda_k N_k, 21 variables, primal side =
//     the moment matrix, started at the sphere's moments C_m and (gamma, lambda) = (-1/2, 0);
//   * moment form (the paper's 34-variable "dual"): M(y) PSD over moments y with L(|q|^4) = 1,
//     started at C_m, primal side = the Gram matrix, started at G0 + H.
// Certify-first (with a CertifyTarget that has a start, certificate.h): the start is polished
// by Newton and certified in closed form before any iteration; otherwise, after each
// iteration, the best polished candidate is certified by projecting the dual iterate. Either
// way the result is an optimal primal-dual pair (v v^T, B) with a rigorous bound.
// Input: a quartic with PSD Gram matrix G0, scaled to O(1) (the cost's is: unit-trace P).
#pragma once

#include <Eigen/Core>

#include "sos/quartic.h"
#include "sos/sdp.h"
#include "sos/sphere_newton.h"

namespace sospnp::detail {

// The image form of "max gamma s.t. p - gamma |q|^4 = v^T B v, B PSD" for forms in V variables:
// B = C - gamma H + sum_k lambda_k N_k with C the form's Gram matrix, i.e. A_0 = H,
// A_k = -N_k, b = e_0 (C is left zero: the caller sets it). The A's do not depend on the data,
// so one template per V is built once. Used at V = 4 (Algorithm 1) and V = 3 (the slices).
template <int V>
using ImageFormProblem = SdpProblem<FormBasis<V>::kQuad, FormBasis<V>::kKernel + 1, FormBasis<V>::kQuad>;

template <int V>
const ImageFormProblem<V>& image_form_template() {
  static const ImageFormProblem<V> p = [] {
    const FormBasis<V>& B = FormBasis<V>::get();
    ImageFormProblem<V> t;
    t.C.setZero();
    for (int i = 0; i < B.kQuad; ++i) t.A[0].add(i, i, B.H(i, i));
    for (int k = 0; k < B.kKernel; ++k) {
      const auto& nk = B.kernel[k];
      for (int e = 0; e < nk.count; ++e) t.A[k + 1].add(nk.row[e], nk.col[e], -nk.val[e]);
    }
    t.b.setZero();
    t.b[0] = 1.0;
    return t;
  }();
  return p;
}

// Up to 8 candidate minimisers from a moment matrix: eigenvectors of the 4x4 second moments
// L(q_a q_b |q|^2) with non-negligible eigenvalue, and sums/differences of the leading two.
struct Candidates {
  std::array<Eigen::Vector4d, 8> q;
  int count = 0;
  void push(const Eigen::Vector4d& v) {
    if (count < static_cast<int>(q.size())) q[count++] = v.normalized();
  }
};
Candidates candidate_minimisers(const Eigen::Matrix<double, 10, 10>& moments);

// Distinct local minima of p4 on S^3 (q and -q identified), polished by Newton on S^3.
struct Minima {
  std::array<Eigen::Vector4d, 32> q;
  std::array<double, 32> value;
  int count = 0;
  // Polish q0 and keep the result unless it is already known.
  void add_polished(const Quartic4& p4, const Eigen::Vector4d& q0);
  double best() const;
};

// Stop the interior-point method as soon as the rigorous bound is within
// abs_tolerance + rel_tolerance * p4(q_hat) of the best polished candidate q_hat
// (normalised units).
struct CertifyTarget {
  double abs_tolerance = 0;
  double rel_tolerance = 0;
  // Image form only (certificate.h). A start for the minimiser (e.g. the cost's linear
  // estimate): when given, it is polished and certified in closed form before any SDP
  // iteration (if closed_form: certificate.h's for one minimiser, twin_certificate.h's for a
  // planar scene's twin pair), and offered to the certificate after each iteration.
  const Eigen::Vector4d* start = nullptr;
  bool closed_form = true;
  // Try the projection certificate from the dual iterate after each interior-point iteration
  // (false: the interior-point method the paper's way, stopped by the extracted minima's
  // rigorous bound only; SolveOptions::fast_certificate = false).
  bool project = true;
  // Planar scenes: every minimum q has an exact mirror twin q (x) (0, n) (n the plane normal),
  // which the certificate must include in its kernel.
  const Eigen::Vector3d* twin_axis = nullptr;
};

struct RelaxationOutput {
  double gamma = 0;                       // SDP objective (normalised units)
  double lower_bound = 0;                 // rigorous bound from (gamma, B): see rigorous_lower_bound
  Eigen::Matrix<double, 10, 10> moments;  // optimal moment matrix L(v v^T)
  Eigen::Matrix<double, 10, 10> gram;     // optimal Gram matrix B
  int iterations = 0;
  SdpStatus status = SdpStatus::kMaxIterations;
  bool stopped_early = false;  // the certificate closed before full convergence
  bool projected = false;      // closed by a projection certificate (certificate.h)
  Minima minima;               // polished candidates (filled when a target is given)
};

// With a target, candidates are extracted and polished once the duality gap is small, and the
// solve stops when the certificate holds; `minima` then holds them. Without, it runs to the
// solver's tolerance and `minima` is empty.
RelaxationOutput solve_relaxation(const Quartic4& p4, const SdpOptions& options,
                                  Formulation formulation = Formulation::kImage,
                                  const CertifyTarget* target = nullptr);

// LB = gamma + min(0, lambda_min(B)) - ||e||_1 with e = coeff(p4) - gamma h - coeff(B):
// on S^3, ||v(q)||^2 <= |q|^4 = 1 and |q^a| <= 1, so p4(q) >= LB for every unit q, whatever
// the solver's accuracy. lambda_min >= 0 is accepted when B - 1e-13 ||B||_F I has a Cholesky
// factor (the margin covers the factorisation's rounding); otherwise it is computed.
double rigorous_lower_bound(const Quartic4& p4, double gamma, const Eigen::Matrix<double, 10, 10>& B);

}  // namespace sospnp::detail
