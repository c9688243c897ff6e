// Algorithm 1 of Keren, Osadchy, Shahar (Sensors 2023): the homogeneous SOS relaxation
//
//   max gamma  s.t.  p4(q) - gamma |q|^4 = v(q)^T B v(q),  B (10 x 10) PSD,
//
// a lower bound on min_{|q|=1} p4(q), exact when the optimal moment matrix is rank one.
// Two equivalent SDP forms (NOTES.md section 3), both on our own interior-point solver:
//   * image form (default): B = G0 - gamma H + sum_k lambda_k N_k, 21 variables, primal side =
//     the moment matrix, started at the sphere's moments C_m and (gamma, lambda) = (-1, 0);
//   * moment form (the paper's 34-variable "dual"): M(y) PSD over moments y with L(|q|^4) = 1,
//     started at C_m, primal side = the Gram matrix, started at G0 + H.
// Input: a quartic with PSD Gram matrix G0, scaled to O(1) (the cost's is: unit-trace P).
#pragma once

#include <Eigen/Core>

#include "quartic.h"
#include "sdp.h"

namespace sospnp::detail {

struct RelaxationOutput {
  double gamma = 0;             // SDP objective (normalised units)
  double lower_bound = 0;       // rigorous bound from (gamma, B): see rigorous_lower_bound
  Eigen::Matrix<double, 10, 10> moments;  // optimal moment matrix L(v v^T)
  Eigen::Matrix<double, 10, 10> gram;     // optimal Gram matrix B
  int iterations = 0;
  SdpStatus status = SdpStatus::kMaxIterations;
};

RelaxationOutput solve_relaxation(const Quartic4& p4, const SdpOptions& options,
                                  Formulation formulation = Formulation::kImage);

// LB = gamma + min(0, lambda_min(B)) - ||e||_1 with e = coeff(p4) - gamma h - coeff(B):
// on S^3, ||v(q)||^2 <= |q|^4 = 1 and |q^a| <= 1, so p4(q) >= LB for every unit q, whatever
// the solver's accuracy. lambda_min is lowered by a rounding margin of 1e-14 ||B||_F.
double rigorous_lower_bound(const Quartic4& p4, double gamma,
                            const Eigen::Matrix<double, 10, 10>& B);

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

}  // namespace sospnp::detail
