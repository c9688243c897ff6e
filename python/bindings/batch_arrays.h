// The output of a batch binding (central and rig): one numpy array per field of
// sospnp::BatchOutputView, allocated for m problems, then handed to Python as a dict.
#pragma once

#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>

#include <algorithm>
#include <cstdint>
#include <initializer_list>
#include <utility>

#include "sospnp/batch.h"

namespace sospnp_py {

template <class T>
std::pair<T*, nanobind::ndarray<nanobind::numpy, T>> new_array(std::initializer_list<size_t> shape) {
  size_t total = 1;
  for (size_t d : shape) total *= d;
  T* buf = new T[std::max<size_t>(total, 1)];
  nanobind::capsule owner(buf, [](void* p) noexcept { delete[] static_cast<T*>(p); });
  return {buf, nanobind::ndarray<nanobind::numpy, T>(buf, shape.size(), shape.begin(), owner)};
}

class BatchArrays {
 public:
  explicit BatchArrays(size_t m) {
    view.R = put("R", new_array<double>({m, 3, 3}));
    view.t = put("t", new_array<double>({m, 3}));
    view.q = put("q", new_array<double>({m, 4}));
    view.cost = put("cost", new_array<double>({m}));
    view.lower_bound = put("lower_bound", new_array<double>({m}));
    view.gap = put("gap", new_array<double>({m}));
    view.certified = put("certified", new_array<uint8_t>({m}));
    view.status = put("status", new_array<int8_t>({m}));
    view.iterations = put("iterations", new_array<int32_t>({m}));
  }
  sospnp::BatchOutputView view;
  nanobind::dict arrays;  // field name -> numpy array

 private:
  template <class T>
  T* put(const char* name, std::pair<T*, nanobind::ndarray<nanobind::numpy, T>> a) {
    arrays[name] = nanobind::cast(a.second);
    return a.first;
  }
};

}  // namespace sospnp_py
