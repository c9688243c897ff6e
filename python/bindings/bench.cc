// nanobind module sospnp._bench: the native timing loops of bench/ (not part of the API). Each
// runs the C++ front door `repeats` times with the GIL released and returns seconds per solve.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>

#include <chrono>
#include <optional>

#include "geometry/plane_constraints.h"
#include "parse.h"
#include "simd/dispatch.h"
#include "sospnp/camera.h"
#include "sospnp/generalized.h"
#include "sospnp/minimal_pnpl.h"
#include "sospnp/p3p.h"
#include "sospnp/solve_pnp.h"

namespace nb = nanobind;
using namespace nb::literals;

namespace {

using RowsX3 = nb::ndarray<const double, nb::numpy, nb::shape<-1, 3>, nb::c_contig, nb::device::cpu>;
using Flat = nb::ndarray<const double, nb::numpy, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
using Mat3 = nb::ndarray<const double, nb::numpy, nb::shape<3, 3>, nb::c_contig, nb::device::cpu>;

Eigen::Map<const Eigen::Matrix3Xd> as_cols(const RowsX3& a) {
  return Eigen::Map<const Eigen::Matrix3Xd>(a.data(), 3, static_cast<Eigen::Index>(a.shape(0)));
}

sospnp::SolveOptions loop_options(const std::string& method, const std::string& formulation,
                                  bool fast_certificate, int repeats) {
  if (repeats < 1) throw sospnp::InvalidInput("repeats: must be >= 1");
  sospnp::SolveOptions o;
  o.method = sospnp_py::parse_method(method);
  o.formulation = sospnp_py::parse_formulation(formulation);
  o.fast_certificate = fast_certificate;
  return o;
}

template <class F>
double seconds_per_call(int repeats, F&& solve) {
  nb::gil_scoped_release release;
  double sink = 0;
  const auto t0 = std::chrono::steady_clock::now();
  for (int k = 0; k < repeats; ++k) sink += solve();
  const auto t1 = std::chrono::steady_clock::now();
  if (!(sink == sink)) return -1.0;  // keep the loop observable
  return std::chrono::duration<double>(t1 - t0).count() / repeats;
}

// With K, the observations are pixels and each solve includes the K path of the Python call
// (Camera::from_K, Camera::to_bearings); without, they are bearings.
double bench_solve_loop(RowsX3 points3d, Flat observations, int repeats, const std::string& formulation,
                        const std::string& method, bool fast_certificate, std::optional<Mat3> K) {
  const auto opt = loop_options(method, formulation, fast_certificate, repeats);
  const auto X = as_cols(points3d);
  const auto n = static_cast<Eigen::Index>(observations.shape(0));
  const auto dim = static_cast<Eigen::Index>(observations.shape(1));
  if (n != X.cols() || dim != (K ? 2 : 3))
    throw sospnp::InvalidInput("observations: expected (n, 2) pixels with K or (n, 3) bearings");
  const Eigen::Map<const Eigen::MatrixXd> obs(observations.data(), dim, n);
  Eigen::Matrix3d Km = Eigen::Matrix3d::Identity();
  if (K) Km = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(K->data());
  if (K)
    return seconds_per_call(
        repeats, [&] { return sospnp::solve_pnp(X, sospnp::Camera::from_K(Km).to_bearings(obs), opt).cost; });
  const Eigen::Map<const Eigen::Matrix3Xd> U(observations.data(), 3, n);
  return seconds_per_call(repeats, [&] { return sospnp::solve_pnp(X, U, opt).cost; });
}

double bench_generalized_loop(RowsX3 points3d, RowsX3 bearings, RowsX3 origins, int repeats,
                              const std::string& method) {
  const auto opt = loop_options(method, "image", true, repeats);
  const auto X = as_cols(points3d);
  const auto U = as_cols(bearings);
  const auto C = as_cols(origins);
  return seconds_per_call(
      repeats, [&] { return sospnp::solve_generalized_pnp(X, U, C, Eigen::VectorXd(), opt).cost; });
}

// k points (S k, 3) with bearings, 3 - k lines (2 S (3 - k), 3: two points each) with plane
// normals (S (3 - k), 3):
// S samples of one mix, each solved by its minimal solver (P3P for k = 3), or with generic by the
// generic six-plane core (geometry/plane_constraints.h, k < 3); seconds per sample.
double bench_minimal_loop(RowsX3 points3d, RowsX3 bearings, RowsX3 lines3d, RowsX3 normals, int k,
                          int repeats, bool generic) {
  if (repeats < 1) throw sospnp::InvalidInput("repeats: must be >= 1");
  if (k < 0 || k > 3) throw sospnp::InvalidInput("k: must be 0, 1, 2 or 3");
  if (generic && k == 3) throw sospnp::InvalidInput("generic: only for k < 3 (a line at least)");
  const auto X = as_cols(points3d), U = as_cols(bearings), N = as_cols(normals);
  const auto L = as_cols(lines3d);  // two points per line
  const Eigen::Index S = k > 0 ? X.cols() / k : N.cols() / 3;
  if (S < 1 || U.cols() != X.cols() || X.cols() != k * S || N.cols() != (3 - k) * S ||
      L.cols() != 2 * N.cols())
    throw sospnp::InvalidInput("points3d: expected S k points, S k bearings, S (3 - k) lines and normals");
  auto planes = [&](Eigen::Index s) {  // the six plane equations of sample s, as _minimal_pnpl's
    sospnp::detail::PlaneNormals nk;
    sospnp::detail::PlanePoints P;
    for (int i = 0; i < k; ++i) {
      nk.middleCols<2>(2 * i) = sospnp::detail::point_plane_normals(U.col(k * s + i));
      P.col(2 * i) = P.col(2 * i + 1) = X.col(k * s + i);
    }
    for (int j = 0; j < 3 - k; ++j) {
      nk.col(2 * k + 2 * j) = nk.col(2 * k + 2 * j + 1) = N.col((3 - k) * s + j);
      P.middleCols<2>(2 * k + 2 * j) = L.middleCols<2>(2 * ((3 - k) * s + j));
    }
    return sospnp::detail::solve_plane_constraints(nk, P);
  };
  auto one = [&](Eigen::Index s) {
    std::vector<sospnp::Pose> poses;
    if (generic) return static_cast<double>(planes(s).size());
    if (k == 3) poses = sospnp::p3p(X.middleCols<3>(3 * s), U.middleCols<3>(3 * s));
    if (k == 2)
      poses = sospnp::p2p1l(X.middleCols<2>(2 * s), U.middleCols<2>(2 * s), L.middleCols<2>(2 * s), N.col(s));
    if (k == 1) poses = sospnp::p1p2l(X.col(s), U.col(s), L.middleCols<4>(4 * s), N.middleCols<2>(2 * s));
    if (k == 0) poses = sospnp::p3l(L.middleCols<6>(6 * s), N.middleCols<3>(3 * s));
    return static_cast<double>(poses.size());
  };
  const double per_pass = seconds_per_call(repeats, [&] {
    double c = 0;
    for (Eigen::Index s = 0; s < S; ++s) c += one(s);
    return c;
  });
  return per_pass / static_cast<double>(S);
}

}  // namespace

NB_MODULE(_bench, m) {
  m.doc() = "sospnp's native benchmark loops (bench/; not part of the API)";
  m.def("bench_solve_loop", &bench_solve_loop, "points3d"_a, "observations"_a, "repeats"_a,
        "formulation"_a = "image", "method"_a = "relaxation", "fast_certificate"_a = true, "K"_a = nb::none(),
        "Seconds per solve of the C++ solve_pnp in a native loop (for benchmarks); with K the "
        "observations are pixels and each solve includes Camera::from_K(K).to_bearings.");
  // This module links its own copy of the library: its kernels' cap is set here, not in _core.
  m.def("set_simd_limit", &sospnp::detail::set_simd_limit, "limit"_a,
        "Caps the copy of the per-point kernels of this module's loops (2 avx512, 1 avx2, 0 portable); "
        "returns the previous cap.");
  m.def("simd_name", &sospnp::detail::simd_name, "The copy this module's loops run.");
  m.def("bench_generalized_loop", &bench_generalized_loop, "points3d"_a, "bearings"_a, "origins"_a,
        "repeats"_a, "method"_a = "auto",
        "Seconds per solve of the C++ solve_generalized_pnp in a native loop (for benchmarks).");
  m.def("bench_minimal_loop", &bench_minimal_loop, "points3d"_a, "bearings"_a, "lines3d"_a, "normals"_a,
        "k"_a, "repeats"_a, "generic"_a = false,
        "Seconds per sample of the minimal solvers (P3L k = 0, P1P2L 1, P2P1L 2, P3P 3) over S samples "
        "of k points and 3 - k lines each, in a native loop (for benchmarks); generic: the generic "
        "six-plane core on the same six plane equations instead (k < 3).");
}
