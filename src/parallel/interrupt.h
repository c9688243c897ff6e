// Cooperative cancellation of a long native call (Ctrl-C from Python: python/bindings/interrupt.h).
// Why cooperative: a thread cannot be stopped from outside without leaking its locks, so the
// owner of a call sets a flag (CancellationToken::cancel) and the loops of the call look at it
// between units of work (problems of a batch, slices, RANSAC iterations) through
// interruption_point(), which throws Interrupted. The token is per call, not per process: it is
// installed for the calling thread by a TokenScope, and parallel_for (thread_pool.h) carries
// the caller's token to the helper threads of a loop. A thread with no token installed (every
// C++ caller that does not ask for cancellation) never throws Interrupted.
#pragma once

#include <atomic>
#include <exception>

namespace sospnp::detail {

// Thrown by interruption_point() when the current call was cancelled. Not an error of the
// input: the batch front door lets it through (it does not become a per-problem status).
class Interrupted : public std::exception {
 public:
  const char* what() const noexcept override { return "sospnp: interrupted"; }
};

class CancellationToken {
 public:
  void cancel() noexcept { flag_.store(true, std::memory_order_relaxed); }
  bool cancelled() const noexcept { return flag_.load(std::memory_order_relaxed); }

 private:
  std::atomic<bool> flag_{false};
};

// The calling thread's token (nullptr: none installed, the call cannot be cancelled).
CancellationToken* current_token() noexcept;

// Installs `token` (may be nullptr) as the calling thread's token while it lives; restores the
// previous one after.
class TokenScope {
 public:
  explicit TokenScope(CancellationToken* token) noexcept;
  ~TokenScope();
  TokenScope(const TokenScope&) = delete;
  TokenScope& operator=(const TokenScope&) = delete;

 private:
  CancellationToken* previous_;
};

// True if the calling thread's current call was cancelled (a thread-local and an atomic load).
inline bool interruption_requested() noexcept {
  const CancellationToken* t = current_token();
  return t != nullptr && t->cancelled();
}

// Throws Interrupted if the calling thread's current call was cancelled; else does nothing.
inline void interruption_point() {
  if (interruption_requested()) throw Interrupted();
}

}  // namespace sospnp::detail
