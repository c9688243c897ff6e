#include "parallel/interrupt.h"

namespace sospnp::detail {

namespace {
thread_local CancellationToken* current = nullptr;
}  // namespace

CancellationToken* current_token() noexcept { return current; }

TokenScope::TokenScope(CancellationToken* token) noexcept : previous_(current) { current = token; }

TokenScope::~TokenScope() { current = previous_; }

}  // namespace sospnp::detail
