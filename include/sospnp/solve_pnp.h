// The front door: certified PnP from 3D points and bearings (or pixels and K).
#pragma once

#include <Eigen/Core>

#include "sospnp/errors.h"
#include "sospnp/types.h"

namespace sospnp {

// points3d: 3 x n world points; bearings: 3 x n directions (any non-zero length, normalised
// internally); weights: n non-negative weights, or empty for all ones. n >= 3.
PnPResult solve_pnp(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                    const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                    const Eigen::Ref<const Eigen::VectorXd>& weights,
                    const SolveOptions& options = SolveOptions());

PnPResult solve_pnp(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                    const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                    const SolveOptions& options = SolveOptions());

// With a gravity prior (docs/gravity.md): E(R, t) + gravity.weight |R g_w - g_c|^2 minimised and
// certified; the result's cost and bounds include the prior's term. With weight > 0, n >= 2 and
// collinear points are solved unless their line is parallel to g_w (the prior fixes the rotation
// about it). Weight 0: the result of the overloads above.
PnPResult solve_pnp(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                    const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                    const Eigen::Ref<const Eigen::VectorXd>& weights, const GravityPrior& gravity,
                    const SolveOptions& options = SolveOptions());

// Pixels (2 x n) through a pinhole camera matrix K to unit bearings, in double precision.
Eigen::Matrix3Xd pixels_to_bearings(const Eigen::Ref<const Eigen::Matrix2Xd>& pixels,
                                    const Eigen::Matrix3d& K);

PnPResult solve_pnp_pixels(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                           const Eigen::Ref<const Eigen::Matrix2Xd>& pixels, const Eigen::Matrix3d& K,
                           const SolveOptions& options = SolveOptions());

}  // namespace sospnp
