// The generalized (multi-camera, non-central) front door: certified PnP from rays.
//
// Ray i leaves origins[i] (the centre of the camera that saw point i, in the rig frame) along
// bearings[i] (rig frame); the pose is rig-from-world, x_rig = R X + t (pycolmap's and PoseLib's
// rig_from_world). The cost is Eq. (1) with origins, sum_i w_i |(I - u_i u_i^T)(R X_i + t - c_i)|^2,
// minimised globally and certified exactly as by solve_pnp (docs/rigs.md): the result's fields
// mean what they mean there, with "in front of the camera" meaning u_i^T (R X_i + t - c_i) > 0.
// When all origins coincide the result is solve_pnp's (translation shifted by the origin).
// Cameras with their cam-from-rig poses turn pixels into these rays: sospnp/rig.h.
#pragma once

#include <Eigen/Core>
#include <cstdint>

#include "sospnp/batch.h"
#include "sospnp/errors.h"
#include "sospnp/types.h"

namespace sospnp {

// points3d, bearings, origins: 3 x n; weights: n non-negative, or empty for all ones. n >= 3.
PnPResult solve_generalized_pnp(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                                const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                                const Eigen::Ref<const Eigen::Matrix3Xd>& origins,
                                const Eigen::Ref<const Eigen::VectorXd>& weights,
                                const SolveOptions& options = SolveOptions());

// Many rig problems, CSR-style as solve_pnp_batch (sospnp/batch.h): problem i owns rows
// offsets[i] .. offsets[i+1]-1 of points3d, bearings and origins (each N x 3, row-major).
// Per-problem failures go to that problem's status.
struct GeneralizedBatchInput {
  const double* points3d = nullptr;
  const double* bearings = nullptr;
  const double* origins = nullptr;
  const int64_t* offsets = nullptr;
  int64_t m = 0;
};

void solve_generalized_pnp_batch(const GeneralizedBatchInput& input, const SolveOptions& options,
                                 int num_threads, const BatchOutputView& out);

}  // namespace sospnp
