// The closed-form certificate for a quartic with a mirror-twin symmetry (planar PnP scenes):
//
//   p(T q) = p(q),  T q = q (x) (0, n)  (Hamilton product, n a unit 3-vector, T^2 = -I),
//   find B = a Gram matrix of p - f |q|^4, PSD, with B v(q1) = B v(T q1) = 0,
//
// for a minimiser q1 with value f of p on S^3 (Algorithm 1 of Keren, Osadchy, Shahar, Sensors
// 2023, certified at its optimum; docs/certificates.md). Planar scenes have this symmetry
// exactly (R X depends on the two columns of R that span the plane, and (R, t) ->
// (R Rot(n, pi), -t) maps X_cam to -X_cam), so both twins are minimisers and the rank-one
// closed form of certificate.h cannot apply.
//
// Construction. In the orthonormal frame s of Q = [q1, T q1, u, T u] (u any unit vector
// orthogonal to q1 and T q1) T becomes J s = (-s1, s0, -s3, s2), i.e. multiplication by i of
// alpha = s0 + i s1 and beta = s2 + i s3. The quadratics split into J's +1 eigenspace
// (|alpha|^2, |beta|^2, alpha conj(beta)) and its -1 eigenspace
//   y(s) = (Re alpha^2, Im alpha^2, Re alpha beta, Im alpha beta, Re beta^2, Im beta^2),
// the entries of the two in-plane columns of R(q), up to a fixed orthogonal change. So p is a
// quadratic form in y alone, p = y^T G_ y; so is |q|^4 = |alpha^2|^2 + 2 |alpha beta|^2 +
// |beta^2|^2 (Gram diag(1, 1, 2, 2, 1, 1)); and the only quadratic forms in y that vanish
// identically are Re and Im of alpha^2 beta^2 - (alpha beta)^2. A Gram matrix of p - f |q|^4
// that lives on y alone is therefore
//   B_ = G_ - f diag(1, 1, 2, 2, 1, 1) + l1 N_re + l2 N_im,
// and B_ y(q1) = 0 (y(q1) = e_0) fixes it uniquely: entries (0, 0..3) of B_ are p - f|q|^4's
// value and gradient at q1 (zero at a critical point with value f, rounding otherwise: dropped,
// the residual of the bound accounts for them), entries (0, 4) and (0, 5) are cleared by l1, l2.
// B = E^T B_ E (E: y as a function of v(q)) vanishes on the whole +1 eigenspace, so v(q1) and
// v(T q1) (whose +1 parts coincide and whose y parts are +-e_0) are in its kernel. No free
// parameter remains: if B_ is not PSD (seen on few-point scenes with large noise, where the
// optimum needs the +1 block) the caller goes on with the interior-point method.
//
// The proof is certificate.h's verify_gram on the 10 x 10 B in q's coordinates: shifted
// Cholesky and LB = f - tau - ||e||_1 with e the coefficient residual of p - f |q|^4 - v^T B v
// against p's own coefficients, so any asymmetry of p (rounding, a nearly planar scene) only
// lowers the bound; nothing here is assumed for the rigour.
// Input: p with the symmetry (up to rounding), q1 unit and polished, n unit, f = p(q1).
// No heap allocation.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "sos/certificate.h"
#include "sos/quartic.h"

namespace sospnp::detail {

// T q = q (x) (0, n): the mirror twin of a planar scene's rotation, R(T q) = R(q) Rot(n, pi).
inline Eigen::Vector4d twin_map(const Eigen::Vector4d& q, const Eigen::Vector3d& n) {
  const Eigen::Vector3d u = q.tail<3>();
  Eigen::Vector4d t;
  t[0] = -u.dot(n);
  t.tail<3>() = q[0] * n + u.cross(n);
  return t;
}

ProjectionCertificate<4> certify_twin_minimum(const Quartic4& p, const Eigen::Vector4d& q1,
                                              const Eigen::Vector3d& n, double f);

}  // namespace sospnp::detail
