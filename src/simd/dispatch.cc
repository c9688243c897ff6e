// The one SIMD dispatcher: see dispatch.h.
#include "simd/dispatch.h"

#include <algorithm>
#include <atomic>

namespace sospnp::detail {

namespace {
std::atomic<int> g_simd_limit{2};

int detect() {
#ifdef SOSPNP_SIMD_X86
  const bool fma = __builtin_cpu_supports("fma");
  const bool avx512 = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq") &&
                      __builtin_cpu_supports("avx512vl") && __builtin_cpu_supports("avx512bw");
  return avx512 && fma ? 2 : __builtin_cpu_supports("avx2") && fma ? 1 : 0;
#else
  return 0;
#endif
}
}  // namespace

int simd_cpu_level() {
  static const int cpu = detect();
  return cpu;
}

int simd_level() { return std::min(simd_cpu_level(), g_simd_limit.load(std::memory_order_relaxed)); }

int set_simd_limit(int limit) { return g_simd_limit.exchange(limit); }

const char* simd_name() {
  switch (simd_level()) {
    case 2: return "avx512";
    case 1: return "avx2";
    default: return "portable";
  }
}

}  // namespace sospnp::detail
