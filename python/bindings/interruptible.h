// Ctrl-C for long native calls (a batch, the slices' threads, RANSAC). Python runs signal
// handlers only on its main thread and only between bytecodes, so a native call that holds the
// thread until it ends makes Ctrl-C wait for it. call_interruptible(f) instead runs f() (pure
// C++, no Python) on a worker thread while the calling thread, with the GIL released, wakes every
// 20 ms and calls PyErr_CheckSignals (the GIL held for that moment only). When a handler raises
// (KeyboardInterrupt from Ctrl-C), it cancels the call's token (src/parallel/interrupt.h): the
// loops of f stop at their next interruption_point, f's threads and the thread pool finish
// cleanly, and the Python exception is raised once the worker is joined. Off the main thread no
// handler can run, so f simply runs there with the GIL released.
#pragma once

#include <nanobind/nanobind.h>

#include <chrono>
#include <condition_variable>
#include <exception>
#include <mutex>
#include <thread>

#include "parallel/interrupt.h"

namespace sospnp_py {

inline bool on_main_thread() {
  static const unsigned long main_ident = nanobind::cast<unsigned long>(
      nanobind::module_::import_("threading").attr("main_thread")().attr("ident"));
  return PyThread_get_thread_ident() == main_ident;
}

// Call with the GIL held; f must not touch Python objects. Returns when f has returned; raises
// the handler's exception (KeyboardInterrupt) if a signal arrived meanwhile, else rethrows what
// f threw.
template <class F>
void call_interruptible(F&& f) {
  if (!on_main_thread()) {
    nanobind::gil_scoped_release release;
    f();
    return;
  }
  sospnp::detail::CancellationToken token;
  std::mutex mu;
  std::condition_variable cv;
  bool done = false;
  std::exception_ptr error;
  std::thread worker([&] {
    {
      const sospnp::detail::TokenScope scope(&token);
      try {
        f();
      } catch (...) { error = std::current_exception(); }
    }
    const std::lock_guard<std::mutex> lk(mu);
    done = true;
    cv.notify_one();
  });
  bool raised = false;  // a handler raised: its exception is set on this thread's state
  PyThreadState* state = PyEval_SaveThread();
  {
    std::unique_lock<std::mutex> lk(mu);
    while (!cv.wait_for(lk, std::chrono::milliseconds(20), [&] { return done; })) {
      if (raised) continue;
      lk.unlock();
      PyEval_RestoreThread(state);
      raised = PyErr_CheckSignals() != 0;
      state = PyEval_SaveThread();
      if (raised) token.cancel();
      lk.lock();
    }
  }
  worker.join();
  PyEval_RestoreThread(state);
  if (raised) throw nanobind::python_error();  // the handler's exception, whatever f did
  if (error) std::rethrow_exception(error);
}

}  // namespace sospnp_py
