// The one SIMD dispatcher: which copy of the per-point kernels this CPU runs, detected once.
//
// Kernels with several copies (geometry/cost.cc, geometry/generalized_cost.cc, geometry/camera.cc)
// compile them only where SOSPNP_SIMD_X86 is defined (GCC on x86-64 Linux: function-level target
// attributes and __builtin_cpu_supports) and ask simd_level() which one to call. Elsewhere
// (Clang, MSVC, aarch64, or a build with SOSPNP_PORTABLE defined) only the portable copy exists:
// plain C++ loops over lanes that the compiler may vectorise for its target (NEON on aarch64).
// Levels: 2 = AVX-512 F/DQ/VL/BW with FMA, 1 = AVX2 with FMA, 0 = the portable copy.
// Bit identity: the same input gives the same bits in one process (the level is fixed at load);
// the AVX copies contract a * b + c into FMAs, so levels differ in the last bits (docs/platforms.md).
#pragma once

#if defined(__GNUC__) && defined(__x86_64__) && defined(__linux__) && !defined(SOSPNP_PORTABLE)
#define SOSPNP_SIMD_X86 1
#endif

// GNU C extensions (vector types, always_inline, builtins): used where the compiler has them and
// the build is not forced portable (SOSPNP_PORTABLE: what a compiler without them would build).
#if defined(__GNUC__) && !defined(SOSPNP_PORTABLE)
#define SOSPNP_GNU_EXT 1
#define SOSPNP_ALWAYS_INLINE inline __attribute__((always_inline))
#else
#define SOSPNP_ALWAYS_INLINE inline
#endif

namespace sospnp::detail {

// The level this CPU supports (detected once), at most the limit set below.
int simd_level();
// The CPU's own level, whatever the limit.
int simd_cpu_level();
// Caps simd_level() (tests run every copy on one machine); returns the previous cap.
int set_simd_limit(int limit);
// "avx512", "avx2" or "portable": the copy simd_level() selects.
const char* simd_name();

}  // namespace sospnp::detail
