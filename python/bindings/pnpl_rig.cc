// nanobind bindings of the rig's points-and-lines front door (sospnp.solve_generalized_pnpl,
// sospnp.Rig.solve_pnpl) and of the PnPL batch (sospnp.solve_pnpl_batch): thin. The Python layer
// (sospnp/pnpl_rig.py through sospnp._validation) checks the shapes and makes every array
// C-contiguous float64: (n, 3) rows = 3 x n columns, lines3d (m, 2, 3) = 3 x 2m.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/optional.h>

#include <optional>

#include "batch_arrays.h"
#include "interruptible.h"
#include "sospnp/batch.h"
#include "sospnp/generalized.h"

namespace nb = nanobind;
using namespace nb::literals;

namespace {

using Arr = nb::ndarray<const double, nb::numpy, nb::c_contig, nb::device::cpu>;
using Offsets = nb::ndarray<const int64_t, nb::numpy, nb::shape<-1>, nb::c_contig, nb::device::cpu>;

Eigen::Map<const Eigen::Matrix3Xd> columns3(const Arr& a) {
  return Eigen::Map<const Eigen::Matrix3Xd>(a.data(), 3, static_cast<Eigen::Index>(a.size() / 3));
}
Eigen::Map<const Eigen::VectorXd> vec(const std::optional<Arr>& a) {
  if (!a) return Eigen::Map<const Eigen::VectorXd>(nullptr, 0);
  return Eigen::Map<const Eigen::VectorXd>(a->data(), static_cast<Eigen::Index>(a->size()));
}

sospnp::PnPResult solve_generalized_pnpl(const Arr& points3d, const Arr& bearings, const Arr& origins,
                                         const Arr& lines3d, const Arr& line_normals, const Arr& line_origins,
                                         const Arr& line_axes, const std::optional<Arr>& weights,
                                         const std::optional<Arr>& line_weights,
                                         const sospnp::SolveOptions& options,
                                         const sospnp::GravityPrior* gravity) {
  const sospnp::GravityPrior g = gravity ? *gravity : sospnp::GravityPrior();
  auto run = [&] {
    return sospnp::solve_generalized_pnpl(columns3(points3d), columns3(bearings), columns3(origins),
                                          columns3(lines3d), columns3(line_normals), columns3(line_origins),
                                          columns3(line_axes), vec(weights), vec(line_weights), g, options);
  };
  return sospnp_py::solve_released(options, run);  // Ctrl-C stops method="slices"
}

nb::dict solve_pnpl_batch(const Arr& points3d, const Arr& observations, const Offsets& offsets,
                          const Arr& lines3d, const Arr& line_observations, const Offsets& line_offsets,
                          const std::optional<Arr>& K, const sospnp::SolveOptions& options, int num_threads) {
  sospnp::PnplBatchInput in;
  in.points3d = points3d.data();
  in.observations = observations.data();
  in.bearings = !K;
  in.offsets = offsets.data();
  in.lines3d = lines3d.data();
  in.line_observations = line_observations.data();
  in.line_offsets = line_offsets.data();
  in.m = static_cast<int64_t>(offsets.shape(0)) - 1;
  if (in.m < 0 || line_offsets.shape(0) != offsets.shape(0))
    throw sospnp::InvalidInput("line_offsets: expected as many entries as offsets");
  if (K) {
    in.K = K->data();
    in.n_K = static_cast<int64_t>(K->size() / 9);
  }
  sospnp_py::BatchArrays out(static_cast<size_t>(in.m));
  sospnp_py::call_interruptible(
      [&] { sospnp::solve_pnpl_batch(in, options, num_threads, out.view); });  // Ctrl-C
  return out.arrays;
}

nb::dict solve_generalized_pnpl_batch(const Arr& points3d, const Arr& bearings, const Arr& origins,
                                      const Offsets& offsets, const Arr& lines3d, const Arr& line_normals,
                                      const Arr& line_origins, const std::optional<Arr>& line_axes,
                                      const Offsets& line_offsets, const sospnp::SolveOptions& options,
                                      int num_threads) {
  sospnp::GeneralizedPnplBatchInput in;
  in.points3d = points3d.data();
  in.bearings = bearings.data();
  in.origins = origins.data();
  in.offsets = offsets.data();
  in.lines3d = lines3d.data();
  in.line_normals = line_normals.data();
  in.line_origins = line_origins.data();
  in.line_axes = line_axes ? line_axes->data() : nullptr;
  in.line_offsets = line_offsets.data();
  in.m = static_cast<int64_t>(offsets.shape(0)) - 1;
  if (in.m < 0 || line_offsets.shape(0) != offsets.shape(0))
    throw sospnp::InvalidInput("line_offsets: expected as many entries as offsets");
  sospnp_py::BatchArrays out(static_cast<size_t>(in.m));
  sospnp_py::call_interruptible(
      [&] { sospnp::solve_generalized_pnpl_batch(in, options, num_threads, out.view); });  // Ctrl-C
  return out.arrays;
}

}  // namespace

void bind_pnpl_rig(nb::module_& m) {
  m.def("solve_generalized_pnpl", &solve_generalized_pnpl, "points3d"_a, "bearings"_a, "origins"_a,
        "lines3d"_a, "line_normals"_a, "line_origins"_a, "line_axes"_a, "weights"_a.none(),
        "line_weights"_a.none(), "options"_a, "gravity"_a.none() = nb::none(),
        "Certified rig PnPL (sospnp/generalized.h): points (n, 3) with rig-frame bearings and origins "
        "(n, 3); lines3d (m, 2, 3) with rig-frame plane normals, camera centres and optical axes (m, 3; "
        "axes (0, 3): all z); gravity: a GravityPriorNative in the rig frame, or None. Arrays: "
        "C-contiguous float64 (sospnp._validation converts them).");
  m.def("solve_pnpl_batch", &solve_pnpl_batch, "points3d"_a, "observations"_a, "offsets"_a, "lines3d"_a,
        "line_observations"_a, "line_offsets"_a, "K"_a.none(), "options"_a, "num_threads"_a,
        "PnPL batch (sospnp/batch.h): pixels (N, 2) and end pixels (L, 2, 2) through K ((3, 3) or "
        "(m, 3, 3)), or bearings (N, 3) and normals (L, 3) when K is None.");
  m.def("solve_generalized_pnpl_batch", &solve_generalized_pnpl_batch, "points3d"_a, "bearings"_a,
        "origins"_a, "offsets"_a, "lines3d"_a, "line_normals"_a, "line_origins"_a, "line_axes"_a.none(),
        "line_offsets"_a, "options"_a, "num_threads"_a,
        "Rig PnPL batch (sospnp/generalized.h): rows (N, 3) and lines (L, 2, 3) with (L, 3) normals, "
        "centres and axes (None: all z), CSR offsets of both.");
}
