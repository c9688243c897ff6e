// Certificate for a candidate minimiser of a ternary quartic on S^2, searched over the whole face
// of its Gram spectrahedron (the slices' certificate, slices.h):
//
//   given p (ternary quartic), s1 a unit critical point and f = p(s1), find a Gram matrix B of
//   p - f |s|^4 with B v(s1) = 0 and B PSD  (v: the 6 quadratic monomials).
//
// In coordinates s = Q s' (Q the Householder reflection with Q e0 = s1) v(s1) becomes e_00, so
// every such B is, in s', zero in the row and column of e_00, and its other 5x5 block is
//
//   B5(mu) = B5_0 + mu_1 F_1 + mu_2 F_2 + mu_3 F_3,
//
// B5_0 the closed-form start of certify_minimum (certificate.h, there its only candidate), F_j
// the three kernel directions (v^T F v = 0) that do not touch e_00: s1^2 s2^2 (e11 e22 against
// e12 e12), s0 s1^2 s2 (e11 e02 against e01 e12) and s0 s1 s2^2 (e22 e01 against e02 e12).
// By complementary slackness every optimal Gram matrix of the slice SDP has this form when f is
// the slice minimum, so "is f the minimum" is the 5x5 LMI in three variables
//
//   max t  s.t.  B5(mu) - t I PSD,
//
// solved by a short barrier path-following method: Newton on -kappa t - log det(B5(mu) - t I)
// (Nesterov, Nemirovskii 1994; Boyd, Vandenberghe, "Convex Optimization", 2004, s. 11.3), kappa
// times 4 after every step, from given multipliers (the previous slice's, or 0: the closed form).
// It stops as soon as t >= 1e-6 of B5's scale (a certificate with a margin, whose multipliers
// the next slice starts from), and gives up when t stalls below that, or when the barrier's
// bound shows max t < 0 (f is then not the minimum: a search failure, or rounding). The B found
// is mapped back to q; its PSD proof is the factorisation in s' with a rounding bound for the
// way back, and bound_from_gram (certificate.h) gives the rigorous bound, whatever the search
// did.
// Input: s1 unit and polished (Newton), f = p(s1). No heap allocation.
#pragma once

#include <Eigen/Core>

#include "sos/certificate.h"
#include "sos/quartic.h"

namespace sospnp::detail {

// mu: in, the multipliers to start from (the previous slice's, whose frame is close); out, those
// of the certificate found.
ProjectionCertificate<3> certify_on_face(const QuarticForm<3>& p, const Eigen::Vector3d& s1, double f,
                                         Eigen::Vector3d& mu, int max_steps = 30);

}  // namespace sospnp::detail
