// nanobind module sospnp._core: thin wrappers over the C++ API. The arrays arrive as
// sospnp._validation's rules return them (C-contiguous float64 of the right shape; the options as
// a SolveOptionsNative); the values are checked in C++ and the solve runs with the GIL released.
// The benchmark loops are in bench.cc (sospnp._bench).
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/pair.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <algorithm>
#include <initializer_list>
#include <stdexcept>
#include <utility>

#include "batch_arrays.h"
#include "borrowed.h"
#include "interruptible.h"
#include "numpy_out.h"
#include "parse.h"
#include "sospnp/sospnp.h"
// Test hook only (_localized_bound): the localized SOS bound of the in-front and wedge proofs.
#include "geometry/cost.h"
#include "simd/dispatch.h"
#include "sos/localized.h"
#include "sos/wedges.h"

namespace nb = nanobind;
using namespace nb::literals;

namespace {

using RowsX3 = nb::ndarray<const double, nb::numpy, nb::shape<-1, 3>, nb::c_contig, nb::device::cpu>;
using Vec = nb::ndarray<const double, nb::numpy, nb::shape<-1>, nb::c_contig, nb::device::cpu>;

Eigen::Map<const Eigen::Matrix3Xd> as_cols(const RowsX3& a) {
  return Eigen::Map<const Eigen::Matrix3Xd>(a.data(), 3, static_cast<Eigen::Index>(a.shape(0)));
}

}  // namespace

namespace sospnp_py {
NumpyArray numpy_from_rowmajor(const double* data, size_t rows, size_t cols) {
  static PyObject* const empty = nb::object(nb::module_::import_("numpy").attr("empty")).release().ptr();
  nb::object shape = cols ? nb::object(nb::make_tuple(rows, cols)) : nb::object(nb::int_(rows));
  PyObject* args[] = {nullptr, shape.ptr()};
  nb::object arr =
      nb::steal(PyObject_Vectorcall(empty, args + 1, 1 | PY_VECTORCALL_ARGUMENTS_OFFSET, nullptr));
  if (!arr.is_valid()) throw nb::python_error();
  Py_buffer view;
  if (PyObject_GetBuffer(arr.ptr(), &view, PyBUF_WRITABLE | PyBUF_C_CONTIGUOUS) != 0)
    throw nb::python_error();
  std::copy(data, data + rows * (cols ? cols : 1), static_cast<double*>(view.buf));
  PyBuffer_Release(&view);
  return {std::move(arr)};
}
}  // namespace sospnp_py

namespace {

using sospnp_py::to_array;

using sospnp_py::Borrowed;  // borrowed.h: the arrays taken as they are
using Flat = nb::ndarray<const double, nb::numpy, nb::ndim<2>, nb::c_contig, nb::device::cpu>;

// The one solve of the Python API: bearings (camera None), or pixels / observations through a
// camera model (a CameraNative, or a 3x3 K: the pinhole camera Camera::from_K(K), checked there):
// Camera::to_bearings, then solve_pnp, which checks the values (finite, weights >= 0, ...).
// The arrays are taken as they are when they are what the rules of sospnp._validation return
// (C-contiguous float64: points3d (n, 3) with n >= 3, observations (n, dim), K (3, 3), weights
// (n,)); otherwise nothing is checked or solved, the result is empty and `*bad` names the first
// such argument: sospnp.solve_pnp then runs those rules (which convert the argument or raise
// naming it) and calls again. So each argument is checked once, by its rule or by the C++ that
// reads it.
// With a gravity prior (solve_gravity), points3d may have n >= 2 rows.
std::optional<sospnp::PnPResult> solve_as_is(nb::handle points3d, nb::handle observations, nb::handle camera,
                                             nb::handle weights, const sospnp::SolveOptions& options,
                                             const char** bad = nullptr,
                                             const sospnp::GravityPrior* gravity = nullptr) {
  auto not_as_is = [&](const char* name) {
    if (bad) *bad = name;
    return std::nullopt;
  };
  Borrowed X, obs, w, K;  // released after the GIL is back (declared before `release`)
  if (!X.take(points3d, 2, 3) || X.shape(0) < (gravity ? 2 : 3)) return not_as_is("points3d");
  const auto n = static_cast<Py_ssize_t>(X.shape(0));
  const sospnp::Camera* cam = nullptr;
  if (camera.is_none()) {
  } else if (nb::isinstance<sospnp::Camera>(camera)) {
    cam = nb::inst_ptr<sospnp::Camera>(camera);
  } else if (!K.take(camera, 2, 3, 3)) {
    return not_as_is("K");
  }
  const int dim = cam ? cam->observation_dim() : K.held() ? 2 : 3;
  if (!obs.take(observations, 2, dim, n)) return not_as_is(cam || K.held() ? "points2d" : "bearings");
  const bool has_w = !weights.is_none();
  if (has_w && !w.take(weights, 1, -1, n)) return not_as_is("weights");
  sospnp::Camera storage;
  if (K.held()) {
    storage =
        sospnp::Camera::from_K(Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(K.data()));
    cam = &storage;
  }
  const auto N = static_cast<Eigen::Index>(n);
  const Eigen::Map<const Eigen::Matrix3Xd> Xm(X.data(), 3, N);
  const Eigen::Map<const Eigen::VectorXd> wm(has_w ? w.data() : nullptr, has_w ? N : 0);
  auto pnp = [&](const Eigen::Ref<const Eigen::Matrix3Xd>& U) {
    return gravity ? sospnp::solve_pnp(Xm, U, wm, *gravity, options) : sospnp::solve_pnp(Xm, U, wm, options);
  };
  auto run = [&] {
    if (!cam) return pnp(Eigen::Map<const Eigen::Matrix3Xd>(obs.data(), 3, N));
    const Eigen::Matrix3Xd U = cam->to_bearings(Eigen::Map<const Eigen::MatrixXd>(obs.data(), dim, N));
    return pnp(U);
  };
  return sospnp_py::solve_released(options, run);  // Ctrl-C stops method="slices"
}

// solve_as_is for callers that convert their arrays themselves (sospnp.cv): an array that is
// not as is, a TypeError naming it.
sospnp::PnPResult solve(nb::handle points3d, nb::handle observations, nb::handle camera, nb::handle weights,
                        const sospnp::SolveOptions& options, const sospnp::GravityPrior* gravity = nullptr) {
  const char* bad = "";
  std::optional<sospnp::PnPResult> r =
      solve_as_is(points3d, observations, camera, weights, options, &bad, gravity);
  if (!r)
    throw nb::type_error(
        (std::string(bad) +
         ": expected a C-contiguous float64 array of its shape (sospnp._validation converts it)")
            .c_str());
  return std::move(*r);
}

using Offsets = nb::ndarray<const int64_t, nb::numpy, nb::shape<-1>, nb::c_contig, nb::device::cpu>;
using Ks = nb::ndarray<const double, nb::numpy, nb::shape<-1, 3, 3>, nb::c_contig, nb::device::cpu>;

nb::dict solve_batch(RowsX3 points3d, Flat observations, Offsets offsets, std::optional<Ks> K,
                     const sospnp::SolveOptions& opt, int num_threads) {
  sospnp::BatchInput in;
  in.points3d = points3d.data();
  in.observations = observations.data();
  in.bearings = observations.shape(1) == 3;
  in.offsets = offsets.data();
  in.m = static_cast<int64_t>(offsets.shape(0)) - 1;
  if (K) {
    in.K = K->data();
    in.n_K = static_cast<int64_t>(K->shape(0));
  }
  if (in.m < 0) throw std::invalid_argument("offsets: need at least one entry");
  if (offsets.data()[in.m] != static_cast<int64_t>(points3d.shape(0)))
    throw std::invalid_argument("offsets: last entry must equal the number of points");
  sospnp_py::BatchArrays out(static_cast<size_t>(in.m));
  sospnp_py::call_interruptible([&] { sospnp::solve_pnp_batch(in, opt, num_threads, out.view); });  // Ctrl-C
  return out.arrays;
}

// The pose of a Solution or a PnPResult: R, t, q as numpy arrays.
template <class T>
nb::class_<T>& def_pose(nb::class_<T>& c) {
  return c.def_prop_ro(
              "R", [](const T& s) { return to_array(s.R); }, "rotation (3, 3), world to camera")
      .def_prop_ro(
          "t", [](const T& s) { return to_array(s.t); }, "translation (3,)")
      .def_prop_ro("q", [](const T& s) { return to_array(s.q); }, "quaternion (w, x, y, z), Hamilton");
}

void bind_results(nb::module_& m) {
  nb::class_<sospnp::Solution> solution(m, "Solution", "One local minimum of Eq. (1) over rotations.");
  def_pose(solution)
      .def_ro("cost", &sospnp::Solution::cost, "Eq. (1) at this pose")
      .def_ro("n_positive_depth", &sospnp::Solution::n_positive_depth, "points in front of the camera")
      .def("__repr__", [](const sospnp::Solution& s) {
        return "Solution(cost=" + std::to_string(s.cost) +
               ", n_positive_depth=" + std::to_string(s.n_positive_depth) + ")";
      });

  nb::class_<sospnp::PnPResult> result(m, "PnPResult", "Result of sospnp.solve_pnp.");
  def_pose(result)
      .def_ro("cost", &sospnp::PnPResult::cost, "Eq. (1) at (R, t), input units")
      .def_ro("gamma", &sospnp::PnPResult::gamma, "SDP objective (not rigorous)")
      .def_ro("lower_bound", &sospnp::PnPResult::lower_bound, "rigorous lower bound on the global minimum")
      .def_ro("upper_bound", &sospnp::PnPResult::upper_bound,
              "lowest cost found: an upper bound on the global minimum")
      .def_ro("slice_bound", &sospnp::PnPResult::slice_bound,
              "Algorithm 2's raw minimum over the slices (NaN if none ran)")
      .def_ro("slice_iterations", &sospnp::PnPResult::slice_iterations,
              "interior-point iterations over all slices (most slices need none)")
      .def_ro("n_slices", &sospnp::PnPResult::n_slices,
              "slices solved by Algorithm 2 (0 if they did not run)")
      .def_ro("gap", &sospnp::PnPResult::gap, "cost - lower_bound")
      .def_ro("rel_gap", &sospnp::PnPResult::rel_gap, "gap / max(cost, 1e-12 cost_scale)")
      .def_ro("cost_scale", &sospnp::PnPResult::cost_scale, "mean of Eq. (1) over all rotations")
      .def_ro("certified", &sospnp::PnPResult::certified, "True iff the bound proves global optimality")
      .def_prop_ro("status",
                   [](const sospnp::PnPResult& r) { return std::string(sospnp::status_name(r.status)); })
      .def_prop_ro(
          "certificate",
          [](const sospnp::PnPResult& r) { return std::string(sospnp::certificate_name(r.certificate)); },
          "Which proof closed: 'relaxation' (Algorithm 1), 'wedges' (wedge branch and bound), "
          "'in_front' (no pose (R, t) with every depth >= 0 has a lower cost; docs/in_front.md), "
          "or 'none'")
      .def_ro("n_sdps", &sospnp::PnPResult::n_sdps,
              "SDPs solved for the bound (Algorithm 1, wedges, in-front constraints; slices: n_slices)")
      .def_ro("iterations", &sospnp::PnPResult::iterations, "interior-point iterations")
      .def_ro("n_points", &sospnp::PnPResult::n_points)
      .def_ro("n_positive_depth", &sospnp::PnPResult::n_positive_depth,
              "points in front of the camera at (R, t)")
      .def_ro("solutions", &sospnp::PnPResult::solutions,
              "the distinct minima found: solutions[0] the pose returned, the others by cost")
      .def("__repr__", [](const sospnp::PnPResult& r) {
        char buf[256];
        std::snprintf(buf, sizeof buf,
                      "PnPResult(status='%s', cost=%.6g, lower_bound=%.6g, gap=%.3g, iterations=%d)",
                      sospnp::status_name(r.status), r.cost, r.lower_bound, r.gap, r.iterations);
        return std::string(buf);
      });
}

void bind_solve_options(nb::module_& m) {
  // Every field of the C++ struct (include/sospnp/types.h); the values are checked by name in
  // sospnp.options (SolveOptions), the enumerations parsed once here (parse.h).
  nb::class_<sospnp::SolveOptions>(m, "SolveOptionsNative",
                                   "C++ sospnp::SolveOptions (use sospnp.SolveOptions).")
      .def(
          "__init__",
          [](sospnp::SolveOptions* self, const std::string& method, const std::string& formulation,
             int n_slices, int num_threads, bool fast_certificate, double certify_abs_tolerance,
             double certify_rel_tolerance, int max_wedges, int max_depth_constraints, int sdp_max_iterations,
             double sdp_gap_tolerance, double sdp_stall_tolerance, double sdp_step_fraction) {
            sospnp::SolveOptions o;
            o.method = sospnp_py::parse_method(method);
            o.formulation = sospnp_py::parse_formulation(formulation);
            o.n_slices = n_slices;
            o.num_threads = num_threads;
            o.fast_certificate = fast_certificate;
            o.certify_abs_tolerance = certify_abs_tolerance;
            o.certify_rel_tolerance = certify_rel_tolerance;
            o.max_wedges = max_wedges;
            o.max_depth_constraints = max_depth_constraints;
            o.sdp.max_iterations = sdp_max_iterations;
            o.sdp.gap_tolerance = sdp_gap_tolerance;
            o.sdp.stall_tolerance = sdp_stall_tolerance;
            o.sdp.step_fraction = sdp_step_fraction;
            new (self) sospnp::SolveOptions(o);
          },
          "method"_a, "formulation"_a, "n_slices"_a, "num_threads"_a, "fast_certificate"_a,
          "certify_abs_tolerance"_a, "certify_rel_tolerance"_a, "max_wedges"_a, "max_depth_constraints"_a,
          "sdp_max_iterations"_a, "sdp_gap_tolerance"_a, "sdp_stall_tolerance"_a, "sdp_step_fraction"_a)
      .def_prop_ro(
          "fields",
          [](const sospnp::SolveOptions& o) {
            nb::dict d;
            d["n_slices"] = o.n_slices;
            d["num_threads"] = o.num_threads;
            d["fast_certificate"] = o.fast_certificate;
            d["certify_abs_tolerance"] = o.certify_abs_tolerance;
            d["certify_rel_tolerance"] = o.certify_rel_tolerance;
            d["max_wedges"] = o.max_wedges;
            d["max_depth_constraints"] = o.max_depth_constraints;
            d["sdp_max_iterations"] = o.sdp.max_iterations;
            d["sdp_gap_tolerance"] = o.sdp.gap_tolerance;
            d["sdp_stall_tolerance"] = o.sdp.stall_tolerance;
            d["sdp_step_fraction"] = o.sdp.step_fraction;
            return d;
          },
          "The numeric fields as the C++ struct holds them (method, formulation: enumerations).");
}

void bind_solve(nb::module_& m) {
  m.def(
      "solve_as_is",
      [](nb::handle points3d, nb::handle observations, nb::handle camera, nb::handle weights,
         const sospnp::SolveOptions& options) {
        return solve_as_is(points3d, observations, camera, weights, options);
      },
      "points3d"_a, "observations"_a, "camera"_a.none(), "weights"_a.none(), "options"_a,
      "One certified solve: observations are bearings (camera None) or go through the camera "
      "(a CameraNative, or a 3x3 K: a pinhole camera) to bearings; then solve_pnp. None (nothing checked "
      "or solved) when an array is not C-contiguous float64 of its shape (points3d (n >= 3, 3), "
      "observations (n, dim), K (3, 3), weights (n,)): sospnp._validation's rules convert it.");
  m.def("solve", &solve, "points3d"_a, "observations"_a, "camera"_a.none(), "weights"_a.none(), "options"_a,
        "gravity"_a.none() = nb::none(),
        "solve_as_is, with a TypeError naming an array that is not as it takes it; gravity: a "
        "GravityPriorNative (sospnp/types.h GravityPrior; points3d then n >= 2) or None.");
  nb::class_<sospnp::GravityPrior>(m, "GravityPriorNative",
                                   "C++ sospnp::GravityPrior (use sospnp.GravityPrior).")
      .def(
          "__init__",
          [](sospnp::GravityPrior* self, double wx, double wy, double wz, double cx, double cy, double cz,
             double weight) {
            new (self) sospnp::GravityPrior{Eigen::Vector3d(wx, wy, wz), Eigen::Vector3d(cx, cy, cz), weight};
          },
          "wx"_a, "wy"_a, "wz"_a, "cx"_a, "cy"_a, "cz"_a, "weight"_a)
      .def_prop_ro("weight", [](const sospnp::GravityPrior& g) { return g.weight; });
  m.def("solve_batch", &solve_batch, "points3d"_a, "observations"_a, "offsets"_a, "K"_a.none(), "options"_a,
        "num_threads"_a);
  m.def(
      "status_names",
      []() {
        std::vector<std::string> names;
        for (int k = 0; k <= static_cast<int>(sospnp::Status::kDepthNearZero); ++k)
          names.emplace_back(sospnp::status_name(static_cast<sospnp::Status>(k)));
        return names;
      },
      "Status names indexed by the integer codes of batch results.");
  m.def(
      "_localized_bound",
      [](const RowsX3& points3d, const RowsX3& bearings, const std::vector<int>& depth_points,
         std::optional<std::pair<double, double>> wedge) {
        // Test hook (tests/python/test_nontight_fixtures.py: a generic-solver oracle of the block
        // SDP): the localized bound of src/sos/localized.h on Eq. (1)'s quartic (normalised
        // units) with the depth constraints of the given points and optionally the wedge
        // [th1, th2] of src/sos/wedges.h. Returns (gamma, lower_bound, iterations, status, units).
        const Eigen::Index n = static_cast<Eigen::Index>(points3d.shape(0));
        if (n < 3 || static_cast<Eigen::Index>(bearings.shape(0)) != n)
          throw std::invalid_argument("points3d, bearings: need n >= 3 rows each, the same n");
        const int k = static_cast<int>(depth_points.size()) + (wedge ? 1 : 0);
        if (k < 1 || k > sospnp::detail::kLocalizedMaxConstraints)
          throw std::invalid_argument("depth_points, wedge: 1 to 8 constraints in all");
        const auto X = as_cols(points3d);
        const auto U = as_cols(bearings);
        const sospnp::detail::Cost c = sospnp::detail::build_cost(X, U, Eigen::VectorXd());
        std::vector<Eigen::Matrix4d> C;
        for (int i : depth_points) {
          if (i < 0 || i >= n) throw std::invalid_argument("depth_points: index out of range");
          C.push_back(sospnp::detail::depth_form(c, X.col(i), U.col(i)));
        }
        if (wedge) C.push_back(sospnp::detail::wedge_form(wedge->first, wedge->second));
        const sospnp::detail::LocalizedOutput r =
            sospnp::detail::localized_bound_n(c.quartic, C.data(), k, sospnp::SdpOptions());
        return nb::make_tuple(r.gamma, r.lower_bound, r.iterations, static_cast<int>(r.status),
                              c.to_input_units());
      },
      "points3d"_a, "bearings"_a, "depth_points"_a, "wedge"_a = nb::none(),
      "Test hook: the localized SOS bound (src/sos/localized.h) with the depth constraints of "
      "depth_points and an optional wedge (th1, th2), normalised units: (gamma, lower_bound, "
      "iterations, status code, factor to input units).");
}

}  // namespace

void bind_robust(nb::module_& m);
void bind_rig(nb::module_& m);       // rigs.cc
void bind_pnpl(nb::module_& m);      // pnpl.cc
void bind_pnpl_rig(nb::module_& m);  // pnpl_rig.cc

NB_MODULE(_core, m) {
  m.doc() = "sospnp native core (use the sospnp package, not this module, directly)";
  m.attr("__version__") = SOSPNP_VERSION;
  m.def("_simd_name", &sospnp::detail::simd_name,
        "The copy of the per-point kernels this CPU runs: avx512, avx2 or portable (simd/dispatch.h).");
  m.def("_set_simd_limit", &sospnp::detail::set_simd_limit, "limit"_a,
        "Test and benchmark hook: caps the copy of the per-point kernels (2 avx512, 1 avx2, 0 portable) "
        "in this module; returns the previous cap. sospnp._bench has its own copy of the library "
        "(its own cap).");

  bind_results(m);
  bind_solve_options(m);
  bind_solve(m);
  bind_robust(m);
  bind_rig(m);
  bind_pnpl(m);
  bind_pnpl_rig(m);
}
