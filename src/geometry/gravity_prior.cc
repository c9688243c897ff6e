// The gravity prior of gravity_prior.h: E_g(R) = w_g || R g_w - g_c ||^2 as a PSD quadratic form
// in r = vec(R) added to the cost's P (docs/gravity.md).
#include "geometry/gravity_prior.h"

#include <Eigen/Geometry>
#include <cmath>

#include "sos/gram.h"
#include "sospnp/errors.h"

namespace sospnp::detail {

namespace {

using Mat9 = Eigen::Matrix<double, 9, 9>;

// A right-handed rotation U with U e3 = g (g unit).
Eigen::Matrix3d frame_of(const Eigen::Vector3d& g) {
  // The axis least aligned with g, made orthogonal to it.
  int k = 0;
  g.cwiseAbs().minCoeff(&k);
  const Eigen::Vector3d e1 = (Eigen::Vector3d::Unit(k) - g[k] * g).normalized();
  Eigen::Matrix3d U;
  U << e1, g.cross(e1), g;
  return U;
}

bool usable(const Eigen::Vector3d& v) { return v.allFinite() && v.cwiseAbs().maxCoeff() > 0; }

}  // namespace

void check_gravity(const GravityPrior& gravity) {
  if (!usable(gravity.world)) throw InvalidInput("gravity: world must be 3 finite values, not all zero");
  if (!usable(gravity.camera)) throw InvalidInput("gravity: camera must be 3 finite values, not all zero");
  if (!std::isfinite(gravity.weight) || !(gravity.weight >= 0))
    throw InvalidInput("gravity: weight must be finite and >= 0");
}

Mat9 gravity_form(const Eigen::Vector3d& world, const Eigen::Vector3d& camera) {
  const Eigen::Matrix3d Uw = frame_of(unit(world)), Uc = frame_of(unit(camera));
  // r' = vec(Uc^T R Uw) = T r, T(3i + j, 3a + b) = Uc(a, i) Uw(b, j).
  Mat9 T;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b) T(3 * i + j, 3 * a + b) = Uc(a, i) * Uw(b, j);
  // The four linear forms of r': R'13, R'23, R'11 - R'22, R'12 + R'21.
  Eigen::Matrix<double, 4, 9> F = Eigen::Matrix<double, 4, 9>::Zero();
  F(0, 2) = 1;
  F(1, 5) = 1;
  F(2, 0) = 1, F(2, 4) = -1;
  F(3, 1) = 1, F(3, 3) = 1;
  const Eigen::Matrix<double, 4, 9> FT = F * T;
  return FT.transpose() * FT;
}

void add_gravity_prior(Cost& cost, const GravityPrior& gravity) {
  if (!(gravity.weight > 0)) return;
  cost.gravity_world = unit(gravity.world);
  cost.gravity_camera = unit(gravity.camera);
  cost.gravity_weight = gravity.weight;
  // E = to_input_units() r^T P r (+ the rig's affine part): the prior enters P divided by that
  // factor, and the quartic's Gram by L^T dP L (so a rig's b, k terms stay as they are).
  Mat9 dP = (gravity.weight / cost.to_input_units()) * gravity_form(gravity.world, gravity.camera);
  dP = 0.5 * (dP + dP.transpose()).eval();
  // The matrix of the quartic had unit trace (P's, or [[P, b], [b^T, k]]'s for a rig): again.
  const double f = 1 + dP.trace();
  const auto& L = rotation_from_quadratics();
  cost.P = (cost.P + dP) / f;
  cost.quartic.G = (cost.quartic.G + L.transpose() * (dP * L)) / f;
  cost.quartic.G = 0.5 * (cost.quartic.G + cost.quartic.G.transpose()).eval();
  cost.trace_norm *= f;
}

bool gravity_fixes_line(const Eigen::Ref<const Eigen::Matrix3Xd>& points,
                        const Eigen::Ref<const Eigen::VectorXd>& weights, const Eigen::Vector3d& world) {
  const bool weighted = weights.size() == points.cols();
  auto counts = [&](Eigen::Index i) { return !weighted || weights[i] > 0; };
  Eigen::Index first = 0;
  while (first < points.cols() && !counts(first)) ++first;
  if (first == points.cols()) return false;
  // The line's direction: from the first point that counts to the farthest one.
  Eigen::Vector3d d = Eigen::Vector3d::Zero();
  for (Eigen::Index i = first + 1; i < points.cols(); ++i) {
    const Eigen::Vector3d e = points.col(i) - points.col(first);
    if (counts(i) && e.squaredNorm() > d.squaredNorm()) d = e;
  }
  if (!(d.squaredNorm() > 0)) return false;
  const Eigen::Vector3d g = unit(world), u = unit(d);
  return u.cross(g).squaredNorm() > 1e-6;
}

double gravity_cost(const Cost& cost, const Eigen::Matrix3d& R) {
  if (!(cost.gravity_weight > 0)) return 0;
  return cost.gravity_weight * (R * cost.gravity_world - cost.gravity_camera).squaredNorm();
}

}  // namespace sospnp::detail
