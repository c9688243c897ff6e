// The NPnP baseline (Jubran et al., IROS 2022): the degree-4 Lasserre relaxation of
//
//   min p4(q)  s.t.  |q|^2 = 1,
//
// with a 15 x 15 moment matrix over z(q) = (1, q_0..q_3, v(q)) (all monomials of degree <= 2)
// and the sphere constraint through a free degree-2 multiplier lambda(q):
//
//   max gamma  s.t.  p4(q) - gamma = z^T B z + lambda(q) (|q|^2 - 1),  B (15 x 15) PSD
//
// (70 coefficient equalities). docs/gram.md: its bound EQUALS Algorithm 1's 10 x 10 bound;
// it is here as the baseline the paper compares against (method "lasserre").
//
// Form on our solver: the IMAGE form, 66 variables y = (gamma, lambda (15), kappa (50)),
//   S = B = B0 - gamma E_00 - sum_m lambda_m Lam_m + sum_k kappa_k K_k,
// B0 = blockdiag(0, 0_4, G0), z^T Lam_m z = m (|q|^2 - 1), K_k a basis of the 50-dimensional
// kernel of B -> coeff(z^T B z); every A_i has at most 5 upper-triangle entries. Primal X = the
// 15 x 15 moment matrix L(z z^T). Why not the 54-variable moment form: every moment matrix
// satisfying L(m (|q|^2 - 1)) = 0 for |m| <= 2 is SINGULAR (u = coefficients of |q|^2 - 1 in z
// gives u^T M u = L((|q|^2 - 1)^2) = 0), so the moment side has no interior point and cannot
// be the solver's strictly feasible side (the uniform sphere moments lie on the boundary).
// The Gram side is strictly feasible: gamma = -1, B = blockdiag(1/2, I/4, G0 + H/4).
#pragma once

#include <Eigen/Core>

#include "sos/quartic.h"
#include "sos/relaxation.h"
#include "sos/sdp.h"

namespace sospnp::detail {

using Mat15 = Eigen::Matrix<double, 15, 15>;

struct LasserreOutput {
  double gamma = 0;                         // SDP objective (normalised units)
  double lower_bound = 0;                   // rigorous: see lasserre_lower_bound
  Eigen::Matrix<double, 10, 10> moments10;  // degree-4 block L(v v^T) of the moment matrix
  Mat15 moments;                            // the 15 x 15 moment matrix L(z z^T) (primal X)
  Mat15 gram;                               // the 15 x 15 Gram matrix B (dual slack S)
  Eigen::Matrix<double, 15, 1> multiplier;  // lambda's coefficients, in the order of z
  int iterations = 0;
  SdpStatus status = SdpStatus::kMaxIterations;
  bool stopped_early = false;
  Minima minima;  // polished candidates (filled when a target is given)
};

// Same contract as solve_relaxation (relaxation.h): with a target, candidates from the
// moment matrix are polished once the gap is small and the solve stops on a certificate.
LasserreOutput solve_lasserre(const Quartic4& p4, const SdpOptions& options,
                              const CertifyTarget* target = nullptr);

// On S^3, |z(q)|^2 = 1 + |q|^2 + |v(q)|^2 <= 3 and |q^a| <= 1, so with the residual
// e = coeff(p4) - gamma - coeff(z^T B z) - coeff(lambda (|q|^2 - 1)) (70 coefficients):
//   p4(q) >= LB = gamma + 3 min(0, lambda_min(B)) - ||e||_1   for every unit q.
double lasserre_lower_bound(const Quartic4& p4, double gamma, const Mat15& B,
                            const Eigen::Matrix<double, 15, 1>& multiplier);

// For the front door: the fields solve_pnp reads (moments = moments10; gram is left zero).
RelaxationOutput to_relaxation_output(const LasserreOutput& l);

}  // namespace sospnp::detail
