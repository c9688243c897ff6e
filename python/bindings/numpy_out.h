// Small float64 results (poses, quaternions, covariances) as new numpy arrays, made through
// numpy.empty and filled through the buffer protocol: ~0.2 us an array, where an nb::ndarray
// export (an nb_ndarray object, numpy.asarray, and numpy.copy under rv_policy::move) took ~1.2 us.
// Each call makes a fresh writable C-contiguous array, as the ndarray export did.
#pragma once

#include <nanobind/nanobind.h>

#include <cstddef>

namespace sospnp_py {

// An owned numpy array; the stubs name it NDArray[numpy.float64].
struct NumpyArray {
  nanobind::object obj;
};

// A new C-contiguous float64 array of shape (rows, cols), or (rows,) when cols == 0, holding
// `data` (row-major). Defined in solve.cc.
NumpyArray numpy_from_rowmajor(const double* data, size_t rows, size_t cols);

// A fixed-size Eigen matrix (column-major) -> (rows, cols), or (rows,) for a column vector.
template <class M>
NumpyArray to_array(const M& m) {
  constexpr int kSize = M::SizeAtCompileTime;
  static_assert(kSize > 0 && kSize <= 64, "a small fixed-size matrix");
  const size_t rows = m.rows(), cols = m.cols();
  double buf[kSize];
  for (size_t i = 0; i < rows; ++i)
    for (size_t j = 0; j < cols; ++j) buf[i * cols + j] = m(i, j);
  return numpy_from_rowmajor(buf, rows, cols == 1 ? 0 : cols);
}

}  // namespace sospnp_py

namespace nanobind::detail {
template <>
struct type_caster<sospnp_py::NumpyArray> {
  NB_TYPE_CASTER(sospnp_py::NumpyArray, const_name("NDArray[numpy.float64]"))
  bool from_python(handle, uint8_t, cleanup_list*) noexcept { return false; }
  static handle from_cpp(const sospnp_py::NumpyArray& v, rv_policy, cleanup_list*) noexcept {
    return v.obj.inc_ref();
  }
};
}  // namespace nanobind::detail
