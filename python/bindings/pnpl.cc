// nanobind binding of the points-and-lines front door (sospnp.solve_pnpl): thin. The Python layer
// (sospnp/__init__.py through sospnp._validation) checks the shapes and converts the arrays to
// C-contiguous float64: points (n, 3), observations (n, d), lines3d (m, 2, 3) = 3 x 2m columns,
// line observations (m, 2, d) end pixels (d x 2m columns) through the camera, or (m, 3) normals
// when there is no camera. Pixels go through Camera::to_bearings, segments through
// sospnp::line_normals; then solve_pnpl with the GIL released.
#include "sospnp/pnpl.h"

#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/pair.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <cmath>
#include <cstdint>
#include <optional>
#include <string>

#include "borrowed.h"
#include "geometry/plane_constraints.h"
#include "interruptible.h"
#include "numpy_out.h"
#include "parse.h"
#include "sospnp/camera.h"
#include "sospnp/minimal_pnpl.h"

namespace nb = nanobind;
using namespace nb::literals;

namespace {

using Arr = nb::ndarray<const double, nb::numpy, nb::c_contig, nb::device::cpu>;

// The columns of a C-contiguous array whose last axis has `rows` entries (all leading axes
// flattened): (n, d) -> d x n, (m, 2, d) -> d x 2m.
Eigen::Map<const Eigen::MatrixXd> columns(const Arr& a, Eigen::Index rows) {
  const Eigen::Index total = static_cast<Eigen::Index>(a.size());
  return Eigen::Map<const Eigen::MatrixXd>(a.data(), rows, rows ? total / rows : 0);
}
Eigen::Map<const Eigen::Matrix3Xd> columns3(const Arr& a) {
  return Eigen::Map<const Eigen::Matrix3Xd>(a.data(), 3, static_cast<Eigen::Index>(a.size() / 3));
}
Eigen::Map<const Eigen::VectorXd> vec(const std::optional<Arr>& a) {
  if (!a) return Eigen::Map<const Eigen::VectorXd>(nullptr, 0);
  return Eigen::Map<const Eigen::VectorXd>(a->data(), static_cast<Eigen::Index>(a->size()));
}

// Pixels (or the bearing camera's bearings) to bearings, the message naming `name`.
Eigen::Matrix3Xd bearings_of(const sospnp::Camera& cam, const Eigen::Ref<const Eigen::MatrixXd>& obs,
                             const char* name) {
  if (!obs.allFinite()) throw sospnp::InvalidInput(std::string(name) + ": contains NaN or infinite values");
  const Eigen::Matrix3Xd U = cam.to_bearings(obs);
  if (!U.allFinite()) throw sospnp::InvalidInput(std::string(name) + ": a pixel could not be undistorted");
  return U;
}

// The arrays of one solve, as C-contiguous float64 buffers: points (n, 3), lines (m, 2, 3), the
// observations (n, d) and (m, 2, d) through the camera or (n, 3) and (m, 3) (camera null), the
// weights (n,) and (m,) or null.
struct PnplArrays {
  const double *X, *obs, *L, *lobs, *w = nullptr, *v = nullptr;
  Eigen::Index n, m;
};

// The one solve of both entries (solve_pnpl, solve_pnpl_as_is): the same code on the same
// buffers, so the same bits and the same messages.
sospnp::PnPResult run_pnpl(const PnplArrays& a, const sospnp::Camera* camera,
                           const sospnp::SolveOptions& options, const sospnp::GravityPrior* gravity) {
  using Map3 = Eigen::Map<const Eigen::Matrix3Xd>;
  using MapV = Eigen::Map<const Eigen::VectorXd>;
  const Map3 X(a.X, 3, a.n), L(a.L, 3, 2 * a.m);
  const MapV w(a.w, a.w ? a.n : 0), v(a.v, a.v ? a.m : 0);
  const sospnp::GravityPrior g = gravity ? *gravity : sospnp::GravityPrior();
  auto run = [&] {
    if (!camera) return sospnp::solve_pnpl(X, Map3(a.obs, 3, a.n), L, Map3(a.lobs, 3, a.m), w, v, g, options);
    const Eigen::Index d = camera->observation_dim();
    using MapD = Eigen::Map<const Eigen::MatrixXd>;
    const Eigen::Matrix3Xd U = bearings_of(*camera, MapD(a.obs, d, a.n), "points2d");
    const Eigen::Matrix3Xd N =
        sospnp::line_normals(bearings_of(*camera, MapD(a.lobs, d, 2 * a.m), "lines2d"));
    return sospnp::solve_pnpl(X, U, L, N, w, v, g, options);
  };
  return sospnp_py::solve_released(options, run);  // Ctrl-C stops method="slices"
}

sospnp::PnPResult solve_pnpl(const Arr& points3d, const Arr& observations, const Arr& lines3d,
                             const Arr& line_observations, const sospnp::Camera* camera,
                             const std::optional<Arr>& weights, const std::optional<Arr>& line_weights,
                             const sospnp::SolveOptions& options, const sospnp::GravityPrior* gravity) {
  PnplArrays a{points3d.data(), observations.data(), lines3d.data(), line_observations.data()};
  a.n = static_cast<Eigen::Index>(points3d.size() / 3);
  a.m = static_cast<Eigen::Index>(lines3d.size() / 6);
  if (weights) a.w = weights->data();
  if (line_weights) a.v = line_weights->data();
  return run_pnpl(a, camera, options, gravity);
}

// sospnp.solve_pnpl's fast path, without gravity, rig or refine: the result when every array
// already is what its rule in sospnp._validation returns (C-contiguous float64 of its shape, as
// the rule would hand it on) and the observations are one of solve_pnpl's forms: bearings and
// line_normals alone, or points2d and lines2d with a CameraNative (`camera`: sospnp passes
// Camera._native) or with a 3x3 K (the pinhole Camera::from_K(K), checked there as
// CameraNative.from_K checks it). Else None, before anything is checked: solve_pnpl then runs the
// rules, which convert the argument or raise naming it. The values are checked by run_pnpl
// either way.
std::optional<sospnp::PnPResult> solve_pnpl_as_is(nb::handle points3d, nb::handle lines3d,
                                                  nb::handle points2d, nb::handle lines2d, nb::handle K,
                                                  nb::handle camera, nb::handle bearings,
                                                  nb::handle line_normals, nb::handle weights,
                                                  nb::handle line_weights,
                                                  const sospnp::SolveOptions& options) {
  sospnp_py::Borrowed X, L, obs, lobs, w, v, Kb;  // released after the GIL is back
  if (!X.take_shape(points3d, {-1, 3}) || !L.take_shape(lines3d, {-1, 2, 3})) return std::nullopt;
  const auto n = static_cast<Py_ssize_t>(X.shape(0)), m = static_cast<Py_ssize_t>(L.shape(0));
  const sospnp::Camera* cam = nullptr;
  if (!bearings.is_none() || !line_normals.is_none()) {
    if (!points2d.is_none() || !lines2d.is_none() || !K.is_none() || !camera.is_none()) return std::nullopt;
    if (!obs.take_shape(bearings, {n, 3}) || !lobs.take_shape(line_normals, {m, 3})) return std::nullopt;
  } else {
    if (!camera.is_none()) {
      if (!K.is_none() || !nb::isinstance<sospnp::Camera>(camera)) return std::nullopt;
      cam = nb::inst_ptr<sospnp::Camera>(camera);
    } else if (K.is_none() || !Kb.take_shape(K, {3, 3})) {
      return std::nullopt;
    }
    const Py_ssize_t d = cam ? cam->observation_dim() : 2;
    if (!obs.take_shape(points2d, {n, d}) || !lobs.take_shape(lines2d, {m, 2, d})) return std::nullopt;
  }
  if (!weights.is_none() && !w.take_shape(weights, {n})) return std::nullopt;
  if (!line_weights.is_none() && !v.take_shape(line_weights, {m})) return std::nullopt;
  sospnp::Camera from_K;
  if (Kb.held()) {
    from_K =
        sospnp::Camera::from_K(Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(Kb.data()));
    cam = &from_K;
  }
  PnplArrays a{X.data(),
               obs.data(),
               L.data(),
               lobs.data(),
               w.held() ? w.data() : nullptr,
               v.held() ? v.data() : nullptr};
  a.n = static_cast<Eigen::Index>(n);
  a.m = static_cast<Eigen::Index>(m);
  return run_pnpl(a, cam, options, nullptr);
}

// The minimal solvers of sospnp/minimal_pnpl.h, for the tests: k points (k, 3) with bearings
// (k, 3) and 3 - k lines (3 - k, 2, 3) with normals (3 - k, 3), k in 0..2 -> every (R, t).
std::vector<std::pair<sospnp_py::NumpyArray, sospnp_py::NumpyArray>> minimal_pnpl(
    const Arr& points3d, const Arr& bearings, const Arr& lines3d, const Arr& normals, bool generic) {
  const auto X = columns3(points3d), U = columns3(bearings), L = columns3(lines3d), N = columns3(normals);
  if (U.cols() != X.cols() || L.cols() != 2 * N.cols() || X.cols() + N.cols() != 3 || X.cols() == 3)
    throw sospnp::InvalidInput(
        "minimal_pnpl: k points with k bearings and 3 - k lines with their normals, k < 3");
  std::vector<sospnp::Pose> poses;
  sospnp::detail::minimal_branches() = 0;  // what this call takes: _minimal_pnpl_branches
  if (generic) {  // the six plane equations by the generic core (an oracle for the closed forms)
    sospnp::detail::PlaneNormals nk;
    sospnp::detail::PlanePoints P;
    int c = 0;
    for (Eigen::Index i = 0; i < X.cols(); ++i, c += 2) {
      nk.middleCols<2>(c) = sospnp::detail::point_plane_normals(U.col(i));
      P.col(c) = P.col(c + 1) = X.col(i);
    }
    for (Eigen::Index j = 0; j < N.cols(); ++j, c += 2) {
      nk.col(c) = nk.col(c + 1) = N.col(j);
      P.middleCols<2>(c) = L.middleCols<2>(2 * j);
    }
    poses = sospnp::detail::solve_plane_constraints(nk, P);
  } else if (X.cols() == 0) {
    poses = sospnp::p3l(L, N);
  } else if (X.cols() == 1) {
    poses = sospnp::p1p2l(X.col(0), U.col(0), L, N);
  } else {
    poses = sospnp::p2p1l(X, U, L, N.col(0));
  }
  std::vector<std::pair<sospnp_py::NumpyArray, sospnp_py::NumpyArray>> out;
  for (const sospnp::Pose& p : poses) out.emplace_back(sospnp_py::to_array(p.R), sospnp_py::to_array(p.t));
  return out;
}

// The rare branches (geometry/plane_constraints.h, MinimalBranch) the last _minimal_pnpl call
// of this thread took, by name, in bit order.
std::vector<std::string> minimal_pnpl_branches() {
  static const char* const names[sospnp::detail::kMinimalBranchCount] = {
      "p3l_frame_turn", "p3l_no_frame",    "p3l_roots",        "p2p1l_setup",      "p2p1l_form",
      "p2p1l_root",     "p1p2l_point_ray", "p1p2l_same_plane", "p1p2l_not_finite", "p1p2l_infinity",
      "p1p2l_root",     "p3l_shared_beta", "p2p1l_empty"};
  std::vector<std::string> out;
  for (int b = 0; b < sospnp::detail::kMinimalBranchCount; ++b)
    if (sospnp::detail::minimal_branches() >> b & 1u) out.emplace_back(names[b]);
  return out;
}

Eigen::Matrix3d mat3(const Arr& a) {
  if (a.size() != 9) throw sospnp::InvalidInput("R: expected a 3x3 matrix");
  return Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(a.data());
}
Eigen::Vector3d vec3(const Arr& a) {
  if (a.size() != 3) throw sospnp::InvalidInput("t: expected 3 entries");
  return Eigen::Vector3d(a.data()[0], a.data()[1], a.data()[2]);
}

sospnp::RansacResult ransac_pnpl(const Arr& points3d, const Arr& observations, const Arr& lines3d,
                                 const Arr& line_observations, const sospnp::Camera& camera, double threshold,
                                 double confidence, int max_iterations, uint64_t seed,
                                 const sospnp::SolveOptions& solve, bool refine, const std::string& loss,
                                 double loss_scale, int min_iterations, int min_inliers) {
  const sospnp::RansacOptions o =
      sospnp_py::ransac_options(threshold, confidence, max_iterations, min_iterations, seed, solve, refine,
                                loss, loss_scale, min_inliers);
  const Eigen::Index d = camera.observation_dim();
  const auto X = columns3(points3d), L = columns3(lines3d);
  const auto obs = columns(observations, d), lobs = columns(line_observations, d);
  sospnp::RansacResult r;
  sospnp_py::call_interruptible(
      [&] { r = sospnp::estimate_pnpl_ransac(X, obs, L, lobs, camera, o); });  // Ctrl-C
  return r;
}

// The Python scalars of estimate_pnpl_ransac's fast path, taken only when they are of the exact
// type (float, int, str, None) and value its rule in sospnp._validation accepts; false otherwise,
// and that rule then runs and raises (or converts) as it always does.
bool real_in(nb::handle o, double lo, double hi, double& out) {
  if (PyFloat_CheckExact(o.ptr())) {
    out = PyFloat_AS_DOUBLE(o.ptr());
  } else if (PyLong_CheckExact(o.ptr())) {
    out = PyLong_AsDouble(o.ptr());
    if (out == -1.0 && PyErr_Occurred()) return PyErr_Clear(), false;
  } else {
    return false;
  }
  return std::isfinite(out) && lo < out && out < hi;
}
bool count_at_least(nb::handle o, long long minimum, int& out) {
  if (!PyLong_CheckExact(o.ptr())) return false;
  int overflow = 0;
  const long long v = PyLong_AsLongLongAndOverflow(o.ptr(), &overflow);
  if (overflow || (v == -1 && PyErr_Occurred())) return PyErr_Clear(), false;
  if (v < minimum || v > 2147483647LL) return false;
  out = static_cast<int>(v);
  return true;
}
bool seed_of(nb::handle o, uint64_t& out) {
  if (!PyLong_CheckExact(o.ptr())) return false;
  const unsigned long long v = PyLong_AsUnsignedLongLong(o.ptr());  // a negative int: an error
  if (v == static_cast<unsigned long long>(-1) && PyErr_Occurred()) return PyErr_Clear(), false;
  out = static_cast<uint64_t>(v);
  return true;
}
bool str_is(nb::handle o, const char* s) {
  if (!PyUnicode_CheckExact(o.ptr())) return false;
  return PyUnicode_CompareWithASCIIString(o.ptr(), s) == 0;
}

// sospnp.estimate_pnpl_ransac's fast path: its result when the arrays are what their rules return
// (C-contiguous float64: points3d (n, 3), points2d (n, 2), lines3d (m, 2, 3), lines2d (m, 2, 2)),
// the camera a 3x3 K (Camera::from_K, checked there as CameraNative.from_K checks it) or a
// non-bearing CameraNative, and the options plain values their rules accept (threshold_rad None,
// refine None or "lm" with loss "none" and loss_scale 1.0, min_inliers None or an int). Else None
// before anything is checked or solved. The arrays' values are checked by the estimator either way.
std::optional<sospnp::RansacResult> ransac_pnpl_as_is(
    nb::handle points3d, nb::handle points2d, nb::handle lines3d, nb::handle lines2d, nb::handle K,
    nb::handle camera, nb::handle threshold_px, nb::handle threshold_rad, nb::handle confidence,
    nb::handle max_iterations, nb::handle min_iterations, nb::handle seed, const sospnp::SolveOptions& solve,
    nb::handle refine, nb::handle loss, nb::handle loss_scale, nb::handle min_inliers) {
  sospnp::RansacOptions o;
  o.solve = solve;
  const bool refine_lm = !refine.is_none();
  if ((refine_lm && !str_is(refine, "lm")) || !str_is(loss, "none") ||
      !PyFloat_CheckExact(loss_scale.ptr()) || PyFloat_AS_DOUBLE(loss_scale.ptr()) != 1.0 ||
      !threshold_rad.is_none() || !real_in(threshold_px, 0.0, HUGE_VAL, o.threshold) ||
      !real_in(confidence, 0.0, 1.0, o.confidence) || !count_at_least(max_iterations, 1, o.max_iterations) ||
      !count_at_least(min_iterations, 0, o.min_iterations) || !seed_of(seed, o.seed))
    return std::nullopt;
  if (min_inliers.is_none()) {
    o.min_inliers = 0;
  } else if (!count_at_least(min_inliers, 3, o.min_inliers)) {
    return std::nullopt;
  }
  o.refine_lm = refine_lm;
  o.refine = sospnp_py::refine_options("none", 1.0, 100);
  sospnp_py::Borrowed X, L, obs, lobs, Kb;  // released after the GIL is back
  if (!X.take_shape(points3d, {-1, 3}) || !L.take_shape(lines3d, {-1, 2, 3})) return std::nullopt;
  const auto n = static_cast<Py_ssize_t>(X.shape(0)), m = static_cast<Py_ssize_t>(L.shape(0));
  const sospnp::Camera* cam = nullptr;
  if (!camera.is_none()) {
    if (!K.is_none() || !nb::isinstance<sospnp::Camera>(camera)) return std::nullopt;
    cam = nb::inst_ptr<sospnp::Camera>(camera);
    if (cam->is_bearing()) return std::nullopt;
  } else if (K.is_none() || !Kb.take_shape(K, {3, 3})) {
    return std::nullopt;
  }
  if (!obs.take_shape(points2d, {n, 2}) || !lobs.take_shape(lines2d, {m, 2, 2})) return std::nullopt;
  sospnp::Camera from_K;
  if (Kb.held()) {
    from_K =
        sospnp::Camera::from_K(Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(Kb.data()));
    cam = &from_K;
  }
  // the maps of ransac_pnpl (the same types, so the same code and bits)
  using Map3 = Eigen::Map<const Eigen::Matrix3Xd>;
  using MapD = Eigen::Map<const Eigen::MatrixXd>;
  const Map3 Xm(X.data(), 3, n), Lm(L.data(), 3, 2 * m);
  const MapD x(obs.data(), 2, n), lx(lobs.data(), 2, 2 * m);
  sospnp::RansacResult r;
  sospnp_py::call_interruptible([&] { r = sospnp::estimate_pnpl_ransac(Xm, x, Lm, lx, *cam, o); });  // Ctrl-C
  return r;
}

sospnp::RefineResult refine_pnpl(const Arr& points3d, const Arr& observations, const Arr& lines3d,
                                 const Arr& line_observations, const sospnp::Camera& camera, const Arr& R,
                                 const Arr& t, const std::string& loss, double loss_scale, int max_iterations,
                                 const std::optional<Arr>& weights, const std::optional<Arr>& line_weights) {
  const sospnp::RefineOptions o = sospnp_py::refine_options(loss, loss_scale, max_iterations);
  const Eigen::Index d = camera.observation_dim();
  const Eigen::Matrix3d R0 = mat3(R);
  const Eigen::Vector3d t0 = vec3(t);
  nb::gil_scoped_release release;
  return sospnp::refine_pnpl_lm(columns3(points3d), columns(observations, d), columns3(lines3d),
                                columns(line_observations, d), camera, R0, t0, o, vec(weights),
                                vec(line_weights));
}

sospnp_py::NumpyArray pnpl_covariance(const Arr& points3d, const Arr& observations, const Arr& lines3d,
                                      const Arr& line_observations, const sospnp::Camera& camera,
                                      const Arr& R, const Arr& t, double sigma,
                                      const std::optional<Arr>& weights,
                                      const std::optional<Arr>& line_weights) {
  const Eigen::Index d = camera.observation_dim();
  return sospnp_py::to_array(sospnp::pnpl_covariance(
      columns3(points3d), columns(observations, d), columns3(lines3d), columns(line_observations, d), camera,
      mat3(R), vec3(t), sigma, vec(weights), vec(line_weights)));
}

}  // namespace

void bind_pnpl(nb::module_& m) {
  m.def("solve_pnpl", &solve_pnpl, "points3d"_a, "observations"_a, "lines3d"_a, "line_observations"_a,
        "camera"_a.none(), "weights"_a.none(), "line_weights"_a.none(), "options"_a,
        "gravity"_a.none() = nb::none(),
        "Certified PnPL (sospnp/pnpl.h): points (n, 3) with observations (n, d) pixels through the "
        "camera or (n, 3) bearings (camera None); lines3d (m, 2, 3) with line_observations (m, 2, d) "
        "end pixels of the image segments, or (m, 3) plane normals (camera None); gravity: a "
        "GravityPriorNative or None. Arrays: C-contiguous float64 (sospnp._validation converts them).");
  m.def("solve_pnpl_as_is", &solve_pnpl_as_is, "points3d"_a.none(), "lines3d"_a.none(), "points2d"_a.none(),
        "lines2d"_a.none(), "K"_a.none(), "camera"_a.none(), "bearings"_a.none(), "line_normals"_a.none(),
        "weights"_a.none(), "line_weights"_a.none(), "options"_a,
        "sospnp.solve_pnpl's fast path (no gravity, rig or refine): its arguments as solve_pnpl takes "
        "them (camera: a CameraNative) -> the result of solve_pnpl, or None (nothing checked or solved) "
        "when an argument is not what sospnp._validation's rule returns (C-contiguous float64 of its "
        "shape) or the observations are not one of its forms.");
  m.def("_minimal_pnpl", &minimal_pnpl, "points3d"_a, "bearings"_a, "lines3d"_a, "normals"_a,
        "generic"_a = false,
        "The minimal solvers P3L, P1P2L, P2P1L (for the tests): k points (k, 3) with bearings (k, 3), "
        "3 - k lines (3 - k, 2, 3) with plane normals (3 - k, 3) -> every pose (R, t) of the six plane "
        "equations, points behind the camera included; generic: by the generic six-plane solver "
        "(geometry/plane_constraints.h) instead of the mix's own. Arrays: C-contiguous float64.");
  m.def("_minimal_pnpl_branches", &minimal_pnpl_branches,
        "The rare branches the last _minimal_pnpl call of this thread took (for the tests): "
        "p3l_frame_turn, and each minimal solver's hand-over to the generic core "
        "(geometry/plane_constraints.h, MinimalBranch), by name.");
  m.def("ransac_pnpl", &ransac_pnpl, "points3d"_a, "observations"_a, "lines3d"_a, "line_observations"_a,
        "camera"_a, "threshold"_a, "confidence"_a, "max_iterations"_a, "seed"_a, "options"_a,
        "refine"_a = false, "loss"_a = "none", "loss_scale"_a = 1.0, "min_iterations"_a = 0,
        "min_inliers"_a = 0,
        "LO-RANSAC over points and lines (sospnp/pnpl.h); inliers: the n points then the m lines.");
  m.def("ransac_pnpl_as_is", &ransac_pnpl_as_is, "points3d"_a.none(), "points2d"_a.none(), "lines3d"_a.none(),
        "lines2d"_a.none(), "K"_a.none(), "camera"_a.none(), "threshold_px"_a.none(),
        "threshold_rad"_a.none(), "confidence"_a.none(), "max_iterations"_a.none(), "min_iterations"_a.none(),
        "seed"_a.none(), "options"_a, "refine"_a.none(), "loss"_a.none(), "loss_scale"_a.none(),
        "min_inliers"_a.none(),
        "sospnp.estimate_pnpl_ransac's fast path: its arguments as it takes them (camera: a CameraNative) "
        "-> the native result of ransac_pnpl, or None (nothing checked or solved) when an argument is not "
        "what sospnp._validation's rule returns or accepts as it is (see pnpl.cc).");
  m.def("refine_pnpl_lm", &refine_pnpl, "points3d"_a, "observations"_a, "lines3d"_a, "line_observations"_a,
        "camera"_a, "R"_a, "t"_a, "loss"_a = "none", "loss_scale"_a = 1.0, "max_iterations"_a = 100,
        "weights"_a.none() = nb::none(), "line_weights"_a.none() = nb::none(),
        "LM on the points' reprojection error and the lines' endpoint distances (sospnp/pnpl.h).");
  m.def("pnpl_covariance", &pnpl_covariance, "points3d"_a, "observations"_a, "lines3d"_a,
        "line_observations"_a, "camera"_a, "R"_a, "t"_a, "sigma"_a, "weights"_a.none() = nb::none(),
        "line_weights"_a.none() = nb::none(),
        "Covariance of (w, t) over the residuals of refine_pnpl_lm (sospnp/pnpl.h).");
}
