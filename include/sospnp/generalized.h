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

// With a gravity prior (docs/gravity.md): E(R, t) + gravity.weight |R g_w - g_rig|^2, gravity.camera
// = g_rig the vertical measured in the RIG frame (an IMU vector g_k of camera k: R_k^T g_k, for
// cam_from_rig (R_k, t_k)); minimised and certified as one. With weight > 0, n >= 2 and points on
// one line are solved unless the line is parallel to g_w; weight 0 is the call above.
PnPResult solve_generalized_pnp(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                                const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                                const Eigen::Ref<const Eigen::Matrix3Xd>& origins,
                                const Eigen::Ref<const Eigen::VectorXd>& weights, const GravityPrior& gravity,
                                const SolveOptions& options = SolveOptions());

// Points and lines seen by a rig (docs/lines.md, "Rigs"): points as rays (origins, bearings:
// 3 x n, rig frame), line j (lines3d columns 2j, 2j + 1) seen by the camera of centre
// line_origins[j] (3 x m) with the normal of its image plane in the rig frame, line_normals[j]
// (3 x m; R_k^T n for cam_from_rig (R_k, t_k)), and that camera's optical axis in the rig frame,
// line_axes[j] (3 x m, R_k^T e_z; 3 x 0: all e_z), along which the in-front proof measures the
// depths of the line's points. The cost
//   sum_i w_i |(I - u_i u_i^T)(R X_i + t - c_i)|^2 + sum_j v_j sum_k (n_j^T (R P_jk + t - d_j))^2
// is minimised globally and certified as solve_pnpl's (n_points = n + 2m). Without lines the
// result is solve_generalized_pnp's; with one centre c and every axis e_z, solve_pnpl's with the
// translations shifted by c. Degenerate: as solve_pnpl, lines alone all parallel.
PnPResult solve_generalized_pnpl(
    const Eigen::Ref<const Eigen::Matrix3Xd>& points3d, const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
    const Eigen::Ref<const Eigen::Matrix3Xd>& origins, const Eigen::Ref<const Eigen::Matrix3Xd>& lines3d,
    const Eigen::Ref<const Eigen::Matrix3Xd>& line_normals,
    const Eigen::Ref<const Eigen::Matrix3Xd>& line_origins,
    const Eigen::Ref<const Eigen::Matrix3Xd>& line_axes, const Eigen::Ref<const Eigen::VectorXd>& weights,
    const Eigen::Ref<const Eigen::VectorXd>& line_weights, const SolveOptions& options = SolveOptions());

// With a gravity prior in the rig frame (as solve_generalized_pnp's): the cost above plus
// gravity.weight |R g_w - g_rig|^2; with weight > 0 two blocks (points or lines) suffice, as
// for solve_pnpl. Weight 0 is the call above.
PnPResult solve_generalized_pnpl(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                                 const Eigen::Ref<const Eigen::Matrix3Xd>& bearings,
                                 const Eigen::Ref<const Eigen::Matrix3Xd>& origins,
                                 const Eigen::Ref<const Eigen::Matrix3Xd>& lines3d,
                                 const Eigen::Ref<const Eigen::Matrix3Xd>& line_normals,
                                 const Eigen::Ref<const Eigen::Matrix3Xd>& line_origins,
                                 const Eigen::Ref<const Eigen::Matrix3Xd>& line_axes,
                                 const Eigen::Ref<const Eigen::VectorXd>& weights,
                                 const Eigen::Ref<const Eigen::VectorXd>& line_weights,
                                 const GravityPrior& gravity, const SolveOptions& options = SolveOptions());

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

// Many rig PnPL problems (solve_generalized_pnpl), CSR-style: problem i owns point rows
// offsets[i] .. offsets[i+1]-1 of points3d, bearings, origins (N x 3) and line rows
// line_offsets[i] .. line_offsets[i+1]-1 of lines3d (L x 2 x 3), line_normals, line_origins and
// line_axes (L x 3; null: all e_z). Per-problem failures go to that problem's status.
struct GeneralizedPnplBatchInput {
  const double* points3d = nullptr;
  const double* bearings = nullptr;
  const double* origins = nullptr;
  const int64_t* offsets = nullptr;
  const double* lines3d = nullptr;
  const double* line_normals = nullptr;
  const double* line_origins = nullptr;
  const double* line_axes = nullptr;
  const int64_t* line_offsets = nullptr;
  int64_t m = 0;
};

void solve_generalized_pnpl_batch(const GeneralizedPnplBatchInput& input, const SolveOptions& options,
                                  int num_threads, const BatchOutputView& out);

}  // namespace sospnp
