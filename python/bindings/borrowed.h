// Arguments of the fast paths (solve.cc's solve_as_is, pnpl.cc's solve_pnpl_as_is): borrowed as
// they are when they are what sospnp._validation's rules return (C-contiguous float64 of the
// right shape); anything else is handed back to those rules, never converted or checked here.
#pragma once

#include <nanobind/nanobind.h>

#include <cstddef>
#include <initializer_list>

namespace sospnp_py {

// A C-contiguous float64 array borrowed through the buffer protocol: one PyObject_GetBuffer, where
// an nb::ndarray cast calls numpy's __dlpack__ (a method call and a capsule per argument, ~0.2 us).
// Released in the destructor, which must run with the GIL held (declare it before any
// gil_scoped_release, so that it is destroyed after the GIL is back).
class Borrowed {
 public:
  Borrowed() = default;
  Borrowed(const Borrowed&) = delete;
  Borrowed& operator=(const Borrowed&) = delete;
  ~Borrowed() { release(); }

  // Borrows `o` if it is C-contiguous float64 of shape (rows, cols) (ndim 2) or (rows,) (ndim 1;
  // cols < 0), rows < 0 meaning any; false (nothing held, no Python error set) otherwise.
  bool take(nanobind::handle o, int ndim, Py_ssize_t cols, Py_ssize_t rows = -1) {
    if (ndim == 2) return take_shape(o, {rows, cols});
    return take_shape(o, {rows});
  }
  // Borrows `o` if it is C-contiguous float64 of exactly this shape, an entry < 0 meaning any
  // length on that axis; false (nothing held, no Python error set) otherwise.
  bool take_shape(nanobind::handle o, std::initializer_list<Py_ssize_t> shape) {
    release();
    if (!PyObject_CheckBuffer(o.ptr())) return false;
    if (PyObject_GetBuffer(o.ptr(), &view_, PyBUF_C_CONTIGUOUS | PyBUF_FORMAT) != 0) {
      PyErr_Clear();
      return false;
    }
    held_ = true;
    const char* f = view_.format ? view_.format : "B";
    if (*f == '@' || *f == '=' || *f == '<') ++f;  // native / little-endian (x86, arm64)
    bool ok =
        view_.itemsize == 8 && f[0] == 'd' && f[1] == '\0' && view_.ndim == static_cast<int>(shape.size());
    int axis = 0;
    for (Py_ssize_t s : shape) {
      ok = ok && (s < 0 || view_.shape[axis] == s);
      ++axis;
    }
    if (!ok) release();
    return ok;
  }
  bool held() const { return held_; }
  const double* data() const { return static_cast<const double*>(view_.buf); }
  size_t shape(int i) const { return static_cast<size_t>(view_.shape[i]); }

 private:
  void release() {
    if (held_) PyBuffer_Release(&view_);
    held_ = false;
  }
  Py_buffer view_{};
  bool held_ = false;
};
static_assert(PY_LITTLE_ENDIAN, "the '<d' format check assumes a little-endian host");

}  // namespace sospnp_py
