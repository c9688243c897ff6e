// nanobind bindings of the real-image API: camera models, P3P, LO-RANSAC, LM refinement and
// the pose covariance. The Python layer (sospnp/camera.py, sospnp/robust.py) checks shapes and
// dtypes; arrays arrive C-contiguous float64, (n, d) row-major = Eigen's d x n column-major.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <optional>

#include "interruptible.h"
#include "numpy_out.h"
#include "parse.h"
#include "sospnp/camera.h"
#include "sospnp/ransac.h"
#include "sospnp/refine.h"
#include "sospnp/rig.h"
#include "sospnp/solve_pnp.h"

namespace nb = nanobind;
using namespace nb::literals;

namespace {

using Rows = nb::ndarray<const double, nb::numpy, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
using Mat3 = nb::ndarray<const double, nb::numpy, nb::shape<3, 3>, nb::c_contig, nb::device::cpu>;
using Vec3 = nb::ndarray<const double, nb::numpy, nb::shape<3>, nb::c_contig, nb::device::cpu>;
using Vec = nb::ndarray<const double, nb::numpy, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using Index = nb::ndarray<const int, nb::numpy, nb::ndim<1>, nb::c_contig, nb::device::cpu>;

// Optional per-point weights (None: all 1), as an Eigen view (size 0 for None).
Eigen::Map<const Eigen::VectorXd> weights_of(const std::optional<Vec>& w) {
  if (!w) return Eigen::Map<const Eigen::VectorXd>(nullptr, 0);
  return Eigen::Map<const Eigen::VectorXd>(w->data(), static_cast<Eigen::Index>(w->shape(0)));
}

Eigen::Map<const Eigen::MatrixXd> cols(const Rows& a) {
  return Eigen::Map<const Eigen::MatrixXd>(a.data(), static_cast<Eigen::Index>(a.shape(1)),
                                           static_cast<Eigen::Index>(a.shape(0)));
}

Eigen::Matrix3Xd cols3(const Rows& a, const char* name) {
  if (a.shape(1) != 3) throw sospnp::InvalidInput(std::string(name) + ": expected shape (n, 3)");
  return cols(a);
}

Eigen::Matrix3d mat3(const Mat3& a) {
  return Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(a.data());
}

// d x n column-major -> (n, d) numpy (or (d,) for n == 1 vectors when as_vector).
nb::ndarray<nb::numpy, double> rows_out(const Eigen::MatrixXd& m) {
  const size_t d = m.rows(), n = m.cols();
  double* buf = new double[std::max<size_t>(d * n, 1)];
  for (size_t j = 0; j < n; ++j)
    for (size_t i = 0; i < d; ++i) buf[j * d + i] = m(i, j);
  nb::capsule owner(buf, [](void* p) noexcept { delete[] static_cast<double*>(p); });
  return nb::ndarray<nb::numpy, double>(buf, {n, d}, owner);
}

using sospnp_py::to_array;

using sospnp_py::refine_options;

}  // namespace

static void bind_camera(nb::module_& m) {
  nb::class_<sospnp::Camera>(m, "CameraNative", "Native camera model (use sospnp.Camera).")
      .def(
          "__init__",
          [](sospnp::Camera* self, const std::string& model, double fx, double fy, double cx, double cy,
             double skew, const std::vector<double>& dist) {
            new (self) sospnp::Camera(sospnp::Camera::make(model, fx, fy, cx, cy, skew, dist));
          },
          "model"_a, "fx"_a = 1.0, "fy"_a = 1.0, "cx"_a = 0.0, "cy"_a = 0.0, "skew"_a = 0.0,
          "dist"_a = std::vector<double>())
      .def_prop_ro("model", &sospnp::Camera::model_name)
      .def_ro("fx", &sospnp::Camera::fx)
      .def_ro("fy", &sospnp::Camera::fy)
      .def_ro("cx", &sospnp::Camera::cx)
      .def_ro("cy", &sospnp::Camera::cy)
      .def_ro("skew", &sospnp::Camera::skew)
      .def_ro("dist", &sospnp::Camera::dist)
      .def_prop_ro("K", [](const sospnp::Camera& c) { return to_array(c.K()); })
      .def(
          "to_bearings",
          [](const sospnp::Camera& c, Rows obs) {
            // straight into the (n, 3) output buffer; the checks (finite pixels, non-zero
            // bearings) are the library's, compiled -O3 (this module is built for size)
            const auto o = cols(obs);
            const size_t n = o.cols();
            double* buf = new double[std::max<size_t>(3 * n, 1)];
            nb::capsule owner(buf, [](void* p) noexcept { delete[] static_cast<double*>(p); });
            {
              nb::gil_scoped_release release;
              c.to_bearings(o, buf);
            }
            return nb::ndarray<nb::numpy, double>(buf, {n, 3}, owner);
          },
          // automatic, not move: the capsule owns the buffer and numpy takes it as it is (move
          // made nanobind return numpy.copy of it: about 15 ns per point at n = 1e4)
          "observations"_a)
      .def(
          "project",
          [](const sospnp::Camera& c, Rows pts) {
            const Eigen::Matrix3Xd P = cols3(pts, "points_cam");
            return rows_out(c.project_all(P));
          },
          "points_cam"_a)
      .def_static(
          "from_K",
          [](Mat3 K, const std::vector<double>& dist) { return sospnp::Camera::from_K(mat3(K), dist); },
          "K"_a, "dist"_a = std::vector<double>(), "Camera::from_K: K checked by check_camera_matrix.")
      .def_static(
          "from_colmap",
          [](const std::string& model, int width, int height, const std::vector<double>& params) {
            return sospnp::Camera::from_colmap(model, width, height, params);
          },
          "model"_a, "width"_a, "height"_a, "params"_a)
      .def(
          "time_to_bearings",
          [](const sospnp::Camera& c, Rows px, int repeats) {
            // Benchmark path (not a test): the best of `repeats` runs of the C++ pixel -> bearing
            // conversion of the (n, 2) pixels, in nanoseconds per point.
            if (px.shape(1) != 2 || c.is_bearing()) throw sospnp::InvalidInput("px: expected (n, 2) pixels");
            const Eigen::Index n = static_cast<Eigen::Index>(px.shape(0));
            std::vector<double> out(3 * std::max<Eigen::Index>(n, 1));
            double best = 1e300;
            nb::gil_scoped_release release;
            for (int r = 0; r < std::max(repeats, 1); ++r) {
              const auto t0 = std::chrono::steady_clock::now();
              c.pixels_to_bearings(px.data(), n, out.data());
              const auto t1 = std::chrono::steady_clock::now();
              best = std::min(best, std::chrono::duration<double, std::nano>(t1 - t0).count());
            }
            return best / std::max<Eigen::Index>(n, 1);
          },
          "px"_a, "repeats"_a = 20);
}

static void bind_p3p_ransac(nb::module_& m) {
  m.def(
      "p3p",
      [](Mat3 points3d, Mat3 bearings) {
        // rows are points / bearings
        const std::vector<sospnp::Pose> sols =
            sospnp::p3p(mat3(points3d).transpose(), mat3(bearings).transpose());
        nb::list out;
        for (const auto& p : sols) out.append(nb::make_tuple(to_array(p.R), to_array(p.t)));
        return out;
      },
      "points3d"_a, "bearings"_a, "All P3P poses (R, t), x_cam = R X + t, for 3 points (rows).");

  nb::class_<sospnp::RansacResult>(m, "RansacResultNative")
      .def_prop_ro("R", [](const sospnp::RansacResult& r) { return to_array(r.R); })
      .def_prop_ro("t", [](const sospnp::RansacResult& r) { return to_array(r.t); })
      .def_prop_ro("q", [](const sospnp::RansacResult& r) { return to_array(r.q); })
      .def_prop_ro(
          "inliers",
          [](const sospnp::RansacResult& r) {
            const size_t n = r.inliers.size();
            bool* buf = new bool[std::max<size_t>(n, 1)];
            for (size_t i = 0; i < n; ++i) buf[i] = r.inliers[i] != 0;
            nb::capsule owner(buf, [](void* p) noexcept { delete[] static_cast<bool*>(p); });
            return nb::ndarray<nb::numpy, bool>(buf, {n}, owner);
          },
          // automatic, not move: numpy takes the capsule's buffer as it is (move copied it)
          nb::rv_policy::automatic)
      .def_ro("n_inliers", &sospnp::RansacResult::n_inliers)
      .def_ro("iterations", &sospnp::RansacResult::iterations)
      .def_ro("n_local_optimisations", &sospnp::RansacResult::n_local_optimisations)
      .def_ro("success", &sospnp::RansacResult::success)
      .def_prop_ro(
          "reason",
          [](const sospnp::RansacResult& r) { return std::string(sospnp::ransac_outcome_name(r.outcome)); })
      .def_ro("min_inliers", &sospnp::RansacResult::min_inliers)
      .def_ro("best_support", &sospnp::RansacResult::best_support)
      .def_ro("score", &sospnp::RansacResult::score)
      .def_ro("reprojection_rms", &sospnp::RansacResult::reprojection_rms)
      .def_ro("refined", &sospnp::RansacResult::refined)
      .def_prop_ro(
          "certificate", [](const sospnp::RansacResult& r) { return r.certificate; }, nb::rv_policy::move,
          "PnPResult of the certified solve on the final inlier set (a copy)");

  m.def(
      "ransac",
      [](Rows points3d, Rows observations, nb::handle camera_or_K, double threshold, double confidence,
         int max_iterations, uint64_t seed, const sospnp::SolveOptions& solve, bool refine,
         const std::string& loss, double loss_scale, int min_iterations, int min_inliers) {
        // camera_or_K: a CameraNative, or a C-contiguous float64 3x3 K (sospnp.robust has
        // checked its layout), the pinhole Camera::from_K(K) made here (checked there): no
        // Python Camera object for the K path.
        sospnp::Camera from_K;
        const sospnp::Camera* cam_ptr = nullptr;
        if (nb::isinstance<sospnp::Camera>(camera_or_K)) {
          cam_ptr = nb::inst_ptr<sospnp::Camera>(camera_or_K);
        } else {
          from_K = sospnp::Camera::from_K(mat3(nb::cast<Mat3>(camera_or_K)));
          cam_ptr = &from_K;
        }
        const sospnp::Camera& camera = *cam_ptr;
        const sospnp::RansacOptions o =
            sospnp_py::ransac_options(threshold, confidence, max_iterations, min_iterations, seed, solve,
                                      refine, loss, loss_scale, min_inliers);
        const Eigen::Matrix3Xd X = cols3(points3d, "points3d");
        const auto obs = cols(observations);
        // (points3d's values: checked by estimate_pose_ransac, the same message)
        if (!obs.allFinite()) throw sospnp::InvalidInput("points2d: contains NaN or infinite values");
        decltype(sospnp::estimate_pose_ransac(X, obs, camera, o)) r;
        sospnp_py::call_interruptible(
            [&] { r = sospnp::estimate_pose_ransac(X, obs, camera, o); });  // Ctrl-C
        return r;
      },
      "points3d"_a, "observations"_a, "camera"_a, "threshold"_a, "confidence"_a, "max_iterations"_a, "seed"_a,
      "options"_a, "refine"_a = false, "loss"_a = "none", "loss_scale"_a = 1.0, "min_iterations"_a = 0,
      "min_inliers"_a = 0);
}

static void bind_refine(nb::module_& m) {
  nb::class_<sospnp::RefineResult>(m, "RefineResultNative")
      .def_prop_ro("R", [](const sospnp::RefineResult& r) { return to_array(r.R); })
      .def_prop_ro("t", [](const sospnp::RefineResult& r) { return to_array(r.t); })
      .def_prop_ro("q", [](const sospnp::RefineResult& r) { return to_array(r.q); })
      .def_ro("initial_rms", &sospnp::RefineResult::initial_rms)
      .def_ro("rms", &sospnp::RefineResult::rms)
      .def_ro("iterations", &sospnp::RefineResult::iterations)
      .def_ro("converged", &sospnp::RefineResult::converged)
      .def_prop_ro("status",
                   [](const sospnp::RefineResult& r) { return sospnp::refine_status_name(r.status); })
      .def_prop_ro(
          "refined",
          [](const sospnp::RefineResult& r) { return r.status != sospnp::RefineStatus::kNothingToRefine; })
      .def_ro("n_used", &sospnp::RefineResult::n_used)
      .def_ro("n_skipped", &sospnp::RefineResult::n_skipped)
      .def_ro("cost", &sospnp::RefineResult::cost)
      .def("__repr__", [](const sospnp::RefineResult& r) {
        char buf[200];
        std::snprintf(
            buf, sizeof buf, "RefineResult(status='%s', rms=%.6g, iterations=%d, n_used=%d, n_skipped=%d)",
            sospnp::refine_status_name(r.status).c_str(), r.rms, r.iterations, r.n_used, r.n_skipped);
        return std::string(buf);
      });

  m.def(
      "refine_lm",
      [](Rows points3d, Rows observations, const sospnp::Camera& camera, Mat3 R, Vec3 t,
         const std::string& loss, double loss_scale, int max_iterations, std::optional<Vec> weights) {
        const auto o = refine_options(loss, loss_scale, max_iterations);
        const Eigen::Matrix3Xd X = cols3(points3d, "points3d");
        const auto obs = cols(observations);
        const Eigen::Matrix3d R0 = mat3(R);
        const Eigen::Vector3d t0(t.data()[0], t.data()[1], t.data()[2]);
        const auto w = weights_of(weights);
        nb::gil_scoped_release release;
        return sospnp::refine_pose_lm(X, obs, camera, R0, t0, o, w);
      },
      "points3d"_a, "observations"_a, "camera"_a, "R"_a, "t"_a, "loss"_a = "none", "loss_scale"_a = 1.0,
      "max_iterations"_a = 100, "weights"_a = nb::none());

  m.def(
      "pose_covariance",
      [](Rows points3d, Rows observations, const sospnp::Camera& camera, Mat3 R, Vec3 t, double sigma,
         std::optional<Vec> weights) {
        const Eigen::Matrix3Xd X = cols3(points3d, "points3d");
        const Eigen::Vector3d tv(t.data()[0], t.data()[1], t.data()[2]);
        return to_array(
            sospnp::pose_covariance(X, cols(observations), camera, mat3(R), tv, sigma, weights_of(weights)));
      },
      "points3d"_a, "observations"_a, "camera"_a, "R"_a, "t"_a, "sigma"_a, "weights"_a = nb::none());
}

static void bind_weighted_rig(nb::module_& m) {
  // The rig LM with weights (the rig bindings, rigs.cc, keep the unweighted entry).
  m.def(
      "refine_generalized_lm_weighted",
      [](Rows points3d, Rows observations, Index camera_index, const sospnp::Rig& rig, Mat3 R, Vec3 t,
         const std::string& loss, double loss_scale, int max_iterations, std::optional<Vec> weights) {
        const auto o = refine_options(loss, loss_scale, max_iterations);
        const Eigen::Matrix3Xd X = cols3(points3d, "points3d");
        const auto obs = cols(observations);
        const Eigen::Map<const Eigen::VectorXi> idx(camera_index.data(),
                                                    static_cast<Eigen::Index>(camera_index.shape(0)));
        const Eigen::Matrix3d R0 = mat3(R);
        const Eigen::Vector3d t0(t.data()[0], t.data()[1], t.data()[2]);
        const auto w = weights_of(weights);
        nb::gil_scoped_release release;
        return sospnp::refine_generalized_pose_lm(X, obs, idx, rig, R0, t0, o, w);
      },
      "points3d"_a, "observations"_a, "camera_index"_a, "rig"_a, "R"_a, "t"_a, "loss"_a = "none",
      "loss_scale"_a = 1.0, "max_iterations"_a = 100, "weights"_a = nb::none());

  m.def(
      "generalized_pose_covariance_weighted",
      [](Rows points3d, Rows observations, Index camera_index, const sospnp::Rig& rig, Mat3 R, Vec3 t,
         double sigma, std::optional<Vec> weights) {
        const Eigen::Matrix3Xd X = cols3(points3d, "points3d");
        const Eigen::Map<const Eigen::VectorXi> idx(camera_index.data(),
                                                    static_cast<Eigen::Index>(camera_index.shape(0)));
        const Eigen::Vector3d tv(t.data()[0], t.data()[1], t.data()[2]);
        return to_array(sospnp::generalized_pose_covariance(X, cols(observations), idx, rig, mat3(R), tv,
                                                            sigma, weights_of(weights)));
      },
      "points3d"_a, "observations"_a, "camera_index"_a, "rig"_a, "R"_a, "t"_a, "sigma"_a,
      "weights"_a = nb::none());
}

static void bind_camera_checks(nb::module_& m) {
  m.def(
      "in_domain",
      [](const sospnp::Camera& c, Rows pts) {
        const Eigen::Matrix3Xd P = cols3(pts, "points_cam");
        const size_t n = P.cols();
        bool* buf = new bool[std::max<size_t>(n, 1)];
        for (size_t i = 0; i < n; ++i) buf[i] = c.in_domain(P.col(i));
        nb::capsule owner(buf, [](void* p) noexcept { delete[] static_cast<bool*>(p); });
        return nb::ndarray<nb::numpy, bool>(buf, {n}, owner);
      },
      "camera"_a, "points_cam"_a, nb::rv_policy::automatic,
      "Camera::in_domain of each (n, 3) camera-frame point.");

  m.def(
      "reprojection_rms",
      [](Rows points3d, Rows observations, const sospnp::Camera& camera, Mat3 R, Vec3 t) {
        const Eigen::Matrix3Xd X = cols3(points3d, "points3d");
        const Eigen::Vector3d tv(t.data()[0], t.data()[1], t.data()[2]);
        return sospnp::reprojection_rms(X, cols(observations), camera, mat3(R), tv);
      },
      "points3d"_a, "observations"_a, "camera"_a, "R"_a, "t"_a);
}

void bind_robust(nb::module_& m) {
  bind_camera(m);
  bind_p3p_ransac(m);
  bind_refine(m);
  bind_weighted_rig(m);
  bind_camera_checks(m);
}
