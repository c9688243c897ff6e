// nanobind bindings of the multi-camera (generalized) API: solve_generalized_pnp and its batch,
// gP3P, the rig (cameras + cam_from_rig), its LO-RANSAC, LM refinement and covariance. The
// Python layer (sospnp/rig.py through sospnp._validation) checks every argument; arrays arrive
// C-contiguous float64 ((n, d) row-major = Eigen's d x n column-major), camera indices as int32,
// the options as a SolveOptionsNative.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <algorithm>
#include <optional>
#include <utility>

#include "batch_arrays.h"
#include "interruptible.h"
#include "parse.h"
#include "sospnp/generalized.h"
#include "sospnp/gp3p.h"
#include "sospnp/rig.h"

namespace nb = nanobind;
using namespace nb::literals;

namespace {

using Rows = nb::ndarray<const double, nb::numpy, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
using RowsX3 = nb::ndarray<const double, nb::numpy, nb::shape<-1, 3>, nb::c_contig, nb::device::cpu>;
using Vec = nb::ndarray<const double, nb::numpy, nb::shape<-1>, nb::c_contig, nb::device::cpu>;
using Index = nb::ndarray<const int32_t, nb::numpy, nb::shape<-1>, nb::c_contig, nb::device::cpu>;
using Mat3 = nb::ndarray<const double, nb::numpy, nb::shape<3, 3>, nb::c_contig, nb::device::cpu>;
using Vec3 = nb::ndarray<const double, nb::numpy, nb::shape<3>, nb::c_contig, nb::device::cpu>;
using Mats = nb::ndarray<const double, nb::numpy, nb::shape<-1, 3, 3>, nb::c_contig, nb::device::cpu>;
using Offsets = nb::ndarray<const int64_t, nb::numpy, nb::shape<-1>, nb::c_contig, nb::device::cpu>;

Eigen::Map<const Eigen::Matrix3Xd> cols3(const RowsX3& a) {
  return Eigen::Map<const Eigen::Matrix3Xd>(a.data(), 3, static_cast<Eigen::Index>(a.shape(0)));
}
Eigen::Map<const Eigen::MatrixXd> cols(const Rows& a) {
  return Eigen::Map<const Eigen::MatrixXd>(a.data(), static_cast<Eigen::Index>(a.shape(1)),
                                           static_cast<Eigen::Index>(a.shape(0)));
}
Eigen::Map<const Eigen::VectorXi> index(const Index& a) {
  return Eigen::Map<const Eigen::VectorXi>(a.data(), static_cast<Eigen::Index>(a.shape(0)));
}
Eigen::Matrix3d mat3(const double* p) {
  return Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(p);
}

template <class M>
nb::ndarray<nb::numpy, double> mat_out(const M& m) {  // row-major copy, (rows, cols) or (rows,)
  const size_t r = m.rows(), c = m.cols();
  double* buf = new double[std::max<size_t>(r * c, 1)];
  for (size_t i = 0; i < r; ++i)
    for (size_t j = 0; j < c; ++j) buf[i * c + j] = m(i, j);
  nb::capsule owner(buf, [](void* p) noexcept { delete[] static_cast<double*>(p); });
  if (c == 1) return nb::ndarray<nb::numpy, double>(buf, {r}, owner);
  return nb::ndarray<nb::numpy, double>(buf, {r, c}, owner);
}

nb::ndarray<nb::numpy, double> rows_out(const Eigen::Matrix3Xd& m) {  // 3 x n -> (n, 3)
  const size_t n = m.cols();
  double* buf = new double[std::max<size_t>(3 * n, 1)];
  for (size_t j = 0; j < n; ++j)
    for (size_t i = 0; i < 3; ++i) buf[3 * j + i] = m(i, j);
  nb::capsule owner(buf, [](void* p) noexcept { delete[] static_cast<double*>(p); });
  return nb::ndarray<nb::numpy, double>(buf, {n, 3}, owner);
}

}  // namespace

static void bind_generalized_solve(nb::module_& m) {
  m.def(
      "solve_generalized",
      [](RowsX3 points3d, RowsX3 bearings, RowsX3 origins, std::optional<Vec> weights,
         const sospnp::SolveOptions& opt, const sospnp::GravityPrior* gravity) {
        const auto X = cols3(points3d);
        const auto U = cols3(bearings);
        const auto C = cols3(origins);
        const sospnp::GravityPrior g = gravity ? *gravity : sospnp::GravityPrior();
        nb::gil_scoped_release release;
        if (weights) {
          const Eigen::Map<const Eigen::VectorXd> w(weights->data(),
                                                    static_cast<Eigen::Index>(weights->shape(0)));
          return sospnp::solve_generalized_pnp(X, U, C, w, g, opt);
        }
        return sospnp::solve_generalized_pnp(X, U, C, Eigen::VectorXd(), g, opt);
      },
      "points3d"_a, "bearings"_a, "origins"_a, "weights"_a.none(), "options"_a,
      "gravity"_a.none() = nb::none(),
      "solve_generalized_pnp; gravity: a GravityPriorNative in the rig frame (points3d then n >= 2) or "
      "None.");

  m.def(
      "gp3p",
      [](Mat3 points3d, Mat3 bearings, Mat3 origins) {  // rows are points / bearings / origins
        const auto sols = sospnp::gp3p(mat3(points3d.data()).transpose(), mat3(bearings.data()).transpose(),
                                       mat3(origins.data()).transpose());
        nb::list out;
        for (const auto& p : sols) out.append(nb::make_tuple(mat_out(p.R), mat_out(p.t)));
        return out;
      },
      "points3d"_a, "bearings"_a, "origins"_a,
      "All gP3P poses (R, t), x_rig = R X + t, for 3 points and 3 rays (rows).");
}

static void bind_rig_class(nb::module_& m) {
  nb::class_<sospnp::Rig>(m, "RigNative", "Native camera rig (use sospnp.Rig).")
      .def(
          "__init__",
          [](sospnp::Rig* self, const std::vector<sospnp::Camera>& cameras, Mats R, RowsX3 t) {
            sospnp::Rig rig;
            rig.cameras = cameras;
            const size_t k = R.shape(0);
            if (t.shape(0) != k)
              throw sospnp::InvalidInput("cam_from_rig: as many rotations as translations");
            for (size_t j = 0; j < k; ++j) {
              sospnp::Pose p;
              p.R = mat3(R.data() + 9 * j);
              p.t = Eigen::Vector3d(t.data()[3 * j], t.data()[3 * j + 1], t.data()[3 * j + 2]);
              rig.cam_from_rig.push_back(p);
            }
            rig.validate();
            new (self) sospnp::Rig(std::move(rig));
          },
          "cameras"_a, "R"_a, "t"_a)
      .def("__len__", &sospnp::Rig::size)
      .def_prop_ro("observation_dim", &sospnp::Rig::observation_dim)
      .def(
          "rays",
          [](const sospnp::Rig& rig, Rows observations, Index camera_index) {
            Eigen::Matrix3Xd C, U;
            {
              const auto obs = cols(observations);
              const auto idx = index(camera_index);
              nb::gil_scoped_release release;
              rig.rays(obs, idx, C, U);
            }
            return nb::make_tuple(rows_out(C), rows_out(U));
          },
          "observations"_a, "camera_index"_a, "(origins, bearings) in the rig frame, each (n, 3).");

  m.def(
      "solve_rig",
      [](RowsX3 points3d, Rows observations, Index camera_index, const sospnp::Rig& rig,
         const sospnp::SolveOptions& opt, const sospnp::GravityPrior* gravity) {
        const auto X = cols3(points3d);
        const auto obs = cols(observations);
        const auto idx = index(camera_index);
        const sospnp::GravityPrior g = gravity ? *gravity : sospnp::GravityPrior();
        nb::gil_scoped_release release;
        return sospnp::solve_rig_pnp(X, obs, idx, rig, g, opt);
      },
      "points3d"_a, "observations"_a, "camera_index"_a, "rig"_a, "options"_a, "gravity"_a.none() = nb::none(),
      "solve_rig_pnp: the rays of the rig's cameras, then solve_generalized_pnp (gravity: a "
      "GravityPriorNative in the rig frame, or None).");
}

static void bind_rig_estimation(nb::module_& m) {
  m.def(
      "generalized_ransac",
      [](RowsX3 points3d, Rows observations, Index camera_index, const sospnp::Rig& rig, double threshold,
         double confidence, int max_iterations, uint64_t seed, const sospnp::SolveOptions& solve, bool refine,
         const std::string& loss, double loss_scale, int min_iterations, int min_inliers) {
        const sospnp::RansacOptions o =
            sospnp_py::ransac_options(threshold, confidence, max_iterations, min_iterations, seed, solve,
                                      refine, loss, loss_scale, min_inliers);
        const auto X = cols3(points3d);
        const auto obs = cols(observations);
        const auto idx = index(camera_index);
        decltype(sospnp::estimate_generalized_pose_ransac(X, obs, idx, rig, o)) r;
        sospnp_py::call_interruptible(
            [&] { r = sospnp::estimate_generalized_pose_ransac(X, obs, idx, rig, o); });  // Ctrl-C
        return r;
      },
      "points3d"_a, "observations"_a, "camera_index"_a, "rig"_a, "threshold"_a, "confidence"_a,
      "max_iterations"_a, "seed"_a, "options"_a, "refine"_a = false, "loss"_a = "none", "loss_scale"_a = 1.0,
      "min_iterations"_a = 0, "min_inliers"_a = 0);

  m.def(
      "refine_generalized_lm",
      [](RowsX3 points3d, Rows observations, Index camera_index, const sospnp::Rig& rig, Mat3 R, Vec3 t,
         const std::string& loss, double loss_scale, int max_iterations) {
        const auto o = sospnp_py::refine_options(loss, loss_scale, max_iterations);
        const auto X = cols3(points3d);
        const auto obs = cols(observations);
        const auto idx = index(camera_index);
        const Eigen::Matrix3d R0 = mat3(R.data());
        const Eigen::Vector3d t0(t.data()[0], t.data()[1], t.data()[2]);
        nb::gil_scoped_release release;
        return sospnp::refine_generalized_pose_lm(X, obs, idx, rig, R0, t0, o);
      },
      "points3d"_a, "observations"_a, "camera_index"_a, "rig"_a, "R"_a, "t"_a, "loss"_a = "none",
      "loss_scale"_a = 1.0, "max_iterations"_a = 100);

  m.def(
      "generalized_pose_covariance",
      [](RowsX3 points3d, Rows observations, Index camera_index, const sospnp::Rig& rig, Mat3 R, Vec3 t,
         double sigma) {
        const Eigen::Vector3d tv(t.data()[0], t.data()[1], t.data()[2]);
        return mat_out(sospnp::generalized_pose_covariance(
            cols3(points3d), cols(observations), index(camera_index), rig, mat3(R.data()), tv, sigma));
      },
      "points3d"_a, "observations"_a, "camera_index"_a, "rig"_a, "R"_a, "t"_a, "sigma"_a,
      nb::rv_policy::move);

  m.def(
      "generalized_reprojection_rms",
      [](RowsX3 points3d, Rows observations, Index camera_index, const sospnp::Rig& rig, Mat3 R, Vec3 t) {
        const Eigen::Vector3d tv(t.data()[0], t.data()[1], t.data()[2]);
        return sospnp::generalized_reprojection_rms(cols3(points3d), cols(observations), index(camera_index),
                                                    rig, mat3(R.data()), tv);
      },
      "points3d"_a, "observations"_a, "camera_index"_a, "rig"_a, "R"_a, "t"_a);
}

static void bind_rig_batch(nb::module_& m) {
  m.def(
      "solve_generalized_batch",
      [](RowsX3 points3d, RowsX3 bearings, RowsX3 origins, Offsets offsets, const sospnp::SolveOptions& opt,
         int num_threads) {
        const size_t N = points3d.shape(0);
        if (bearings.shape(0) != N || origins.shape(0) != N)
          throw sospnp::InvalidInput("bearings, origins: one row per point");
        sospnp::GeneralizedBatchInput in;
        in.points3d = points3d.data();
        in.bearings = bearings.data();
        in.origins = origins.data();
        in.offsets = offsets.data();
        in.m = static_cast<int64_t>(offsets.shape(0)) - 1;
        if (in.m < 0) throw sospnp::InvalidInput("offsets: need at least one entry");
        if (offsets.data()[in.m] != static_cast<int64_t>(N))
          throw sospnp::InvalidInput("offsets: last entry must equal the number of points");
        sospnp_py::BatchArrays out(static_cast<size_t>(in.m));
        sospnp_py::call_interruptible(
            [&] { sospnp::solve_generalized_pnp_batch(in, opt, num_threads, out.view); });  // Ctrl-C
        return out.arrays;
      },
      "points3d"_a, "bearings"_a, "origins"_a, "offsets"_a, "options"_a, "num_threads"_a);
}

void bind_rig(nb::module_& m) {
  bind_generalized_solve(m);
  bind_rig_class(m);
  bind_rig_estimation(m);
  bind_rig_batch(m);
}
