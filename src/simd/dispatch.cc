// The one SIMD dispatcher: see dispatch.h.
#include "simd/dispatch.h"

#include <algorithm>
#include <atomic>

#ifdef SOSPNP_SIMD_X86
#include <cpuid.h>
#endif

namespace sospnp::detail {

namespace {
std::atomic<int> g_simd_limit{2};

#ifdef SOSPNP_SIMD_X86
// The extended state the OS saves on a context switch (XCR0): the registers of a copy are usable
// only if it saves them. By CPUID and XGETBV, not __builtin_cpu_supports: Zig's compiler-rt
// (the wheels' runtime) leaves that builtin's CPU model empty, so it reports no feature at all.
bool os_saves(unsigned mask) {
  unsigned eax = 0, edx = 0;
  __asm__ volatile("xgetbv" : "=a"(eax), "=d"(edx) : "c"(0));
  return (eax & mask) == mask;
}
#endif

int detect() {
#ifdef SOSPNP_SIMD_X86
  unsigned a = 0, b = 0, c = 0, d = 0;
  if (!__get_cpuid(1, &a, &b, &c, &d)) return 0;
  const bool fma = c & (1u << 12), osxsave = c & (1u << 27), avx = c & (1u << 28);
  if (!(fma && osxsave && avx) || !os_saves(0x6)) return 0;  // XMM and YMM state
  if (!__get_cpuid_count(7, 0, &a, &b, &c, &d)) return 0;
  const bool avx2 = b & (1u << 5);
  const bool avx512 = (b & (1u << 16)) && (b & (1u << 17)) && (b & (1u << 30)) && (b & (1u << 31)) &&
                      os_saves(0xE6);  // F, DQ, BW, VL; opmask and ZMM state
  return avx2 && avx512 ? 2 : avx2 ? 1 : 0;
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
