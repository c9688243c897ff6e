// Many PnP problems in one call, over a native thread pool.
//
// Problems are ragged and stored CSR-style: problem i owns rows offsets[i] .. offsets[i+1]-1
// of the flat point arrays. Every problem is solved independently (a failure is recorded in
// its status and never stops the batch); results are written in place, so they do not depend
// on the number of threads.
#pragma once

#include <cstdint>

#include "sospnp/types.h"

namespace sospnp {

// Caller-owned output buffers, each with room for m problems (row-major where 2-D).
struct BatchOutputView {
  double* R = nullptr;            // m x 9
  double* t = nullptr;            // m x 3
  double* q = nullptr;            // m x 4
  double* cost = nullptr;         // m
  double* lower_bound = nullptr;  // m
  double* gap = nullptr;          // m
  uint8_t* certified = nullptr;   // m
  int8_t* status = nullptr;       // m, values of Status
  int32_t* iterations = nullptr;  // m
};

struct BatchInput {
  const double* points3d = nullptr;      // N x 3, row-major
  const double* observations = nullptr;  // N x 2 pixels, or N x 3 bearings
  bool bearings = false;                 // observations are bearings (no K)
  const int64_t* offsets = nullptr;      // m + 1 entries, offsets[0] = 0, offsets[m] = N
  int64_t m = 0;
  const double* K = nullptr;  // n_K x 3 x 3 row-major; n_K == 1 (shared) or m
  int64_t n_K = 0;
};

// num_threads <= 0: all hardware threads. Throws InvalidInput only for inconsistent batch
// structure (offsets, K count) and for a K that check_camera_matrix (camera.h) rejects, before
// any solve; per-problem problems go to that problem's status.
void solve_pnp_batch(const BatchInput& input, const SolveOptions& options, int num_threads,
                     const BatchOutputView& out);

// Many PnPL problems (sospnp/pnpl.h): problem i owns point rows offsets[i] .. offsets[i+1]-1 and
// line rows line_offsets[i] .. line_offsets[i+1]-1. lines3d: L x 2 x 3; line_observations:
// L x 2 x 2 end pixels through K (as BatchInput's), or L x 3 plane normals when `bearings`.
struct PnplBatchInput {
  const double* points3d = nullptr;
  const double* observations = nullptr;  // N x 2 pixels, or N x 3 bearings
  bool bearings = false;
  const int64_t* offsets = nullptr;  // m + 1
  const double* lines3d = nullptr;
  const double* line_observations = nullptr;
  const int64_t* line_offsets = nullptr;  // m + 1
  int64_t m = 0;
  const double* K = nullptr;  // n_K x 3 x 3 row-major; n_K == 1 or m
  int64_t n_K = 0;
};

// As solve_pnp_batch: per-problem failures to their status; each result equals solve_pnpl's.
void solve_pnpl_batch(const PnplBatchInput& input, const SolveOptions& options, int num_threads,
                      const BatchOutputView& out);

}  // namespace sospnp
