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

#include <optional>
#include <string>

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

sospnp::PnPResult solve_pnpl(const Arr& points3d, const Arr& observations, const Arr& lines3d,
                             const Arr& line_observations, const sospnp::Camera* camera,
                             const std::optional<Arr>& weights, const std::optional<Arr>& line_weights,
                             const sospnp::SolveOptions& options, const sospnp::GravityPrior* gravity) {
  const auto X = columns3(points3d);
  const auto L = columns3(lines3d);
  const auto w = vec(weights), v = vec(line_weights);
  const sospnp::GravityPrior g = gravity ? *gravity : sospnp::GravityPrior();
  auto run = [&] {
    if (!camera)
      return sospnp::solve_pnpl(X, columns3(observations), L, columns3(line_observations), w, v, g, options);
    const Eigen::Index d = camera->observation_dim();
    const Eigen::Matrix3Xd U = bearings_of(*camera, columns(observations, d), "points2d");
    const Eigen::Matrix3Xd N =
        sospnp::line_normals(bearings_of(*camera, columns(line_observations, d), "lines2d"));
    return sospnp::solve_pnpl(X, U, L, N, w, v, g, options);
  };
  return sospnp_py::solve_released(options, run);  // Ctrl-C stops method="slices"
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
  m.def("_minimal_pnpl", &minimal_pnpl, "points3d"_a, "bearings"_a, "lines3d"_a, "normals"_a,
        "generic"_a = false,
        "The minimal solvers P3L, P1P2L, P2P1L (for the tests): k points (k, 3) with bearings (k, 3), "
        "3 - k lines (3 - k, 2, 3) with plane normals (3 - k, 3) -> every pose (R, t) of the six plane "
        "equations, points behind the camera included; generic: by the generic six-plane solver "
        "(geometry/plane_constraints.h) instead of the mix's own. Arrays: C-contiguous float64.");
  m.def("ransac_pnpl", &ransac_pnpl, "points3d"_a, "observations"_a, "lines3d"_a, "line_observations"_a,
        "camera"_a, "threshold"_a, "confidence"_a, "max_iterations"_a, "seed"_a, "options"_a,
        "refine"_a = false, "loss"_a = "none", "loss_scale"_a = 1.0, "min_iterations"_a = 0,
        "min_inliers"_a = 0,
        "LO-RANSAC over points and lines (sospnp/pnpl.h); inliers: the n points then the m lines.");
  m.def("refine_pnpl_lm", &refine_pnpl, "points3d"_a, "observations"_a, "lines3d"_a, "line_observations"_a,
        "camera"_a, "R"_a, "t"_a, "loss"_a = "none", "loss_scale"_a = 1.0, "max_iterations"_a = 100,
        "weights"_a.none() = nb::none(), "line_weights"_a.none() = nb::none(),
        "LM on the points' reprojection error and the lines' endpoint distances (sospnp/pnpl.h).");
  m.def("pnpl_covariance", &pnpl_covariance, "points3d"_a, "observations"_a, "lines3d"_a,
        "line_observations"_a, "camera"_a, "R"_a, "t"_a, "sigma"_a, "weights"_a.none() = nb::none(),
        "line_weights"_a.none() = nb::none(),
        "Covariance of (w, t) over the residuals of refine_pnpl_lm (sospnp/pnpl.h).");
}
