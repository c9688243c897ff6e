// A persistent pool of worker threads for parallel loops (the slices of a solve, the chunks of a
// batch: src/batch.cc). Why: a 100-slice sweep is about 200 us of work, and starting and joining
// a std::thread per call cost about as much as the second thread saved. A worker spins
// (yielding) for 200 us after each loop before it parks on a condition variable, so a caller
// solving one problem after another finds it awake.
//
// parallel_for(n_tasks, max_threads, fn) runs fn(i) for every i in [0, n_tasks) on up to
// max_threads threads, the calling thread included (tasks taken in order from a shared
// counter), and returns when all have finished. fn must not throw, except Interrupted: a loop
// whose call is cancelled (interrupt.h; the caller's token reaches the helper threads) skips
// the tasks not yet started and throws Interrupted in the caller once every helper has left it,
// so the pool stays usable. One loop runs on the pool at
// a time: a call that finds it busy (another caller thread, or a call from inside a task) runs
// its tasks on its own thread, so results must not depend on which thread runs a task. A child
// process made by fork() starts a pool of its own (the parent's workers do not exist there).
#pragma once

#include <type_traits>

namespace sospnp::detail {

using TaskFn = void (*)(void* context, int task);

void parallel_for(int n_tasks, int max_threads, TaskFn fn, void* context);

template <class F>
void parallel_for(int n_tasks, int max_threads, F&& f) {
  using Fn = std::remove_reference_t<F>;
  parallel_for(
      n_tasks, max_threads, [](void* c, int i) { (*static_cast<Fn*>(c))(i); },
      const_cast<void*>(static_cast<const void*>(&f)));
}

}  // namespace sospnp::detail
