// The 600-cell's vertices as deterministic starting points on S^3 (Coxeter, "Regular
// Polytopes", 1973, s. 8.7): the 8 unit vectors +-e_i, the 16 points (+-1/2, +-1/2, +-1/2, +-1/2)
// and the 96 even permutations of (+-phi, +-1, +-1/phi, 0) / 2.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cmath>
#include <vector>

namespace sospnp::detail {

// The 120 vertices of the 600-cell, one of each antipodal pair: a uniform, deterministic set of
// 60 starts on S^3 (q and -q are the same rotation); neighbouring vertices are pi/5 apart.
inline const std::array<Eigen::Vector4d, 60>& cell600_starts() {
  static const std::array<Eigen::Vector4d, 60> starts = [] {
    std::vector<Eigen::Vector4d> all;
    for (int i = 0; i < 4; ++i)
      for (double s : {1.0, -1.0}) {
        Eigen::Vector4d v = Eigen::Vector4d::Zero();
        v[i] = s;
        all.push_back(v);
      }
    for (int m = 0; m < 16; ++m)
      all.emplace_back((m & 1) ? -0.5 : 0.5, (m & 2) ? -0.5 : 0.5, (m & 4) ? -0.5 : 0.5,
                       (m & 8) ? -0.5 : 0.5);
    const double phi = 0.5 * (1.0 + std::sqrt(5.0));
    const std::array<double, 4> base{0.5 * phi, 0.5, 0.5 / phi, 0.0};
    std::array<int, 4> p{0, 1, 2, 3};
    do {
      int inversions = 0;
      for (int a = 0; a < 4; ++a)
        for (int b = a + 1; b < 4; ++b) inversions += p[a] > p[b];
      if (inversions % 2) continue;  // even permutations only
      for (int m = 0; m < 8; ++m) {
        Eigen::Vector4d v;
        for (int k = 0; k < 4; ++k) v[k] = base[p[k]];
        int bit = 0;
        for (int k = 0; k < 4; ++k)
          if (v[k] != 0.0 && ((m >> bit++) & 1)) v[k] = -v[k];
        all.push_back(v);
      }
    } while (std::next_permutation(p.begin(), p.end()));
    std::array<Eigen::Vector4d, 60> out;
    int n = 0;
    for (const Eigen::Vector4d& v : all) {
      int first = 0;
      while (v[first] == 0.0) ++first;
      if (v[first] > 0 && n < 60) out[n++] = v;
    }
    return out;
  }();
  return starts;
}

}  // namespace sospnp::detail
