// The batch runner of every geometry (detail::run_batch, stages.h): the persistent thread pool
// (parallel/thread_pool.h) takes chunks of problems from its counter; each problem is mapped (no copy of the
// points) and solved by its front door (solve_pnp here, solve_generalized_pnp in solve_generalized_pnp.cc).
#include "sospnp/batch.h"

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <string>
#include <thread>
#include <vector>

#include "parallel/interrupt.h"
#include "parallel/thread_pool.h"
#include "sospnp/camera.h"
#include "sospnp/solve_pnp.h"
#include "stages.h"

namespace sospnp {

namespace {

void write_failure(const BatchOutputView& out, int64_t i, Status s) {
  const double nan = std::nan("");
  std::fill(out.R + 9 * i, out.R + 9 * i + 9, nan);
  std::fill(out.t + 3 * i, out.t + 3 * i + 3, nan);
  std::fill(out.q + 4 * i, out.q + 4 * i + 4, nan);
  out.cost[i] = out.lower_bound[i] = out.gap[i] = nan;
  out.certified[i] = 0;
  out.status[i] = static_cast<int8_t>(s);
  out.iterations[i] = 0;
}

void write_result(const BatchOutputView& out, int64_t i, const PnPResult& r) {
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) out.R[9 * i + 3 * a + b] = r.R(a, b);
  for (int a = 0; a < 3; ++a) out.t[3 * i + a] = r.t[a];
  for (int a = 0; a < 4; ++a) out.q[4 * i + a] = r.q[a];
  out.cost[i] = r.cost;
  out.lower_bound[i] = r.lower_bound;
  out.gap[i] = r.gap;
  out.certified[i] = r.certified ? 1 : 0;
  out.status[i] = static_cast<int8_t>(r.status);
  out.iterations[i] = r.iterations;
}

}  // namespace

namespace detail {

void check_offsets(const int64_t* offsets, int64_t m) {
  if (m < 0) throw InvalidInput("offsets: need at least one entry");
  if (m > 0 && offsets[0] != 0) throw InvalidInput("offsets: must start at 0");
  for (int64_t i = 0; i < m; ++i)
    if (offsets[i + 1] < offsets[i]) throw InvalidInput("offsets: must be non-decreasing");
}

void run_batch(const int64_t* offsets, int64_t m, int num_threads, const BatchSolve& solve_one,
               const BatchOutputView& out) {
  check_offsets(offsets, m);
  if (num_threads <= 0) num_threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  // Chunks of problems on the persistent pool (parallel/thread_pool.h), which takes them in order
  // from its counter; a result does not depend on the thread that solves it. Cancellation
  // (interrupt.h): the caller's token reaches the pool's threads; a cancelled batch stops within
  // one problem per thread and parallel_for throws Interrupted once they have all left.
  const int64_t chunk = 32;
  const int64_t n_chunks = (m + chunk - 1) / chunk;
  const int threads = static_cast<int>(std::min<int64_t>(num_threads, std::max<int64_t>(n_chunks, 1)));
  parallel_for(static_cast<int>(n_chunks), threads, [&](int c) {
    Eigen::Matrix3Xd scratch;
    const int64_t end = std::min(m, (c + 1) * chunk);
    for (int64_t i = c * chunk; i < end; ++i) {
      interruption_point();  // Interrupted leaves the loop: the whole call stops
      try {
        write_result(out, i, solve_one(i, offsets[i], offsets[i + 1] - offsets[i], scratch));
      } catch (const Interrupted&) {
        throw;  // not a status of this problem
      } catch (const InvalidInput&) { write_failure(out, i, Status::kInvalidInput); } catch (...) {
        write_failure(out, i, Status::kNumericalError);
      }
    }
  });
}

std::vector<Camera> batch_cameras(const double* K, int64_t n_K, int64_t m, bool bearings) {
  std::vector<Camera> cameras;
  if (bearings) return cameras;
  if (!(n_K == 1 || n_K == m)) throw InvalidInput("K: expected one 3x3 matrix or one per problem");
  cameras.reserve(static_cast<size_t>(n_K));
  for (int64_t k = 0; k < n_K; ++k) {
    const Eigen::Matrix3d Kk = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(K + 9 * k);
    check_camera_matrix(Kk, n_K == 1 ? "K" : "K[" + std::to_string(k) + "]");
    cameras.push_back(Camera::from_K(Kk));
  }
  return cameras;
}

}  // namespace detail

void solve_pnp_batch(const BatchInput& in, const SolveOptions& batch_options, int num_threads,
                     const BatchOutputView& out) {
  // Parallelism is over problems: any slices inside one problem run on its thread.
  SolveOptions options = batch_options;
  options.num_threads = 1;
  detail::check_offsets(in.offsets, in.m);
  const std::vector<Camera> cameras = detail::batch_cameras(in.K, in.n_K, in.m, in.bearings);
  detail::run_batch(
      in.offsets, in.m, num_threads,
      [&](int64_t i, int64_t begin, int64_t n, Eigen::Matrix3Xd& bearing_buffer) {
        const Eigen::Map<const Eigen::Matrix3Xd> X(in.points3d + 3 * begin, 3, n);
        if (in.bearings)
          return solve_pnp(X, Eigen::Map<const Eigen::Matrix3Xd>(in.observations + 3 * begin, 3, n), options);
        const Eigen::Map<const Eigen::Matrix2Xd> px(in.observations + 2 * begin, 2, n);
        bearing_buffer = cameras[in.n_K == 1 ? 0 : i].to_bearings(px);
        return solve_pnp(X, bearing_buffer, options);
      },
      out);
}

}  // namespace sospnp
