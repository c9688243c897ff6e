// The PnPL batches (sospnp/batch.h, sospnp/generalized.h): solve_pnpl (solve_generalized_pnpl) on every
// problem of CSR offsets over the batch runner of every geometry (detail::run_batch, src/batch.cc: the
// persistent pool, results in place whatever the threads, Ctrl-C). Pixels through K as solve_pnp_batch; line
// segments' end pixels to plane normals by line_normals (sospnp/pnpl.h).
#include <string>
#include <vector>

#include "sospnp/batch.h"
#include "sospnp/camera.h"
#include "sospnp/generalized.h"
#include "sospnp/pnpl.h"
#include "stages.h"

namespace sospnp {

namespace {
// Both offsets of a PnPL batch, checked before any solve (the points' again in run_batch).
void check_both_offsets(const int64_t* offsets, const int64_t* line_offsets, int64_t m) {
  detail::check_offsets(offsets, m);
  try {
    detail::check_offsets(line_offsets, m);
  } catch (const InvalidInput& e) { throw InvalidInput("line_" + std::string(e.what())); }
}
}  // namespace

void solve_pnpl_batch(const PnplBatchInput& in, const SolveOptions& batch_options, int num_threads,
                      const BatchOutputView& out) {
  SolveOptions options = batch_options;
  options.num_threads = 1;  // parallel over problems
  check_both_offsets(in.offsets, in.line_offsets, in.m);
  const std::vector<Camera> cameras = detail::batch_cameras(in.K, in.n_K, in.m, in.bearings);
  const Eigen::VectorXd none;
  detail::run_batch(
      in.offsets, in.m, num_threads,
      [&](int64_t i, int64_t begin, int64_t n, Eigen::Matrix3Xd& bearing_buffer) {
        const int64_t lb = in.line_offsets[i], nl = in.line_offsets[i + 1] - lb;
        const Eigen::Map<const Eigen::Matrix3Xd> X(in.points3d + 3 * begin, 3, n);
        const Eigen::Map<const Eigen::Matrix3Xd> L(in.lines3d + 6 * lb, 3, 2 * nl);
        if (in.bearings)
          return solve_pnpl(X, Eigen::Map<const Eigen::Matrix3Xd>(in.observations + 3 * begin, 3, n), L,
                            Eigen::Map<const Eigen::Matrix3Xd>(in.line_observations + 3 * lb, 3, nl), none,
                            none, options);
        const Camera& cam = cameras[in.n_K == 1 ? 0 : i];
        const Eigen::Map<const Eigen::Matrix2Xd> px(in.observations + 2 * begin, 2, n);
        const Eigen::Map<const Eigen::Matrix2Xd> lpx(in.line_observations + 4 * lb, 2, 2 * nl);
        if (!px.allFinite()) throw InvalidInput("points2d: contains NaN or infinite values");
        bearing_buffer = cam.to_bearings(px);
        const Eigen::Matrix3Xd N = line_normals(cam.to_bearings(lpx));
        return solve_pnpl(X, bearing_buffer, L, N, none, none, options);
      },
      out);
}

void solve_generalized_pnpl_batch(const GeneralizedPnplBatchInput& in, const SolveOptions& batch_options,
                                  int num_threads, const BatchOutputView& out) {
  SolveOptions options = batch_options;
  options.num_threads = 1;  // parallel over problems
  check_both_offsets(in.offsets, in.line_offsets, in.m);
  using Map = Eigen::Map<const Eigen::Matrix3Xd>;
  const Eigen::VectorXd none;
  detail::run_batch(
      in.offsets, in.m, num_threads,
      [&](int64_t i, int64_t begin, int64_t n, Eigen::Matrix3Xd&) {
        const int64_t lb = in.line_offsets[i], nl = in.line_offsets[i + 1] - lb;
        const Map A = in.line_axes ? Map(in.line_axes + 3 * lb, 3, nl) : Map(nullptr, 3, 0);
        return solve_generalized_pnpl(Map(in.points3d + 3 * begin, 3, n), Map(in.bearings + 3 * begin, 3, n),
                                      Map(in.origins + 3 * begin, 3, n), Map(in.lines3d + 6 * lb, 3, 2 * nl),
                                      Map(in.line_normals + 3 * lb, 3, nl),
                                      Map(in.line_origins + 3 * lb, 3, nl), A, none, none, options);
      },
      out);
}

}  // namespace sospnp
