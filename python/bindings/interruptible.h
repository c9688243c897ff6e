// Ctrl-C for long native calls (a batch, the slices' threads, RANSAC). Python runs its signal
// handlers only on the main thread and only between bytecodes, so a native call holding that
// thread made Ctrl-C wait until it ended. call_interruptible(f) runs f() (pure C++, no Python)
// with the GIL released and a cancellation token installed (src/parallel/interrupt.h):
//
// * POSIX: for the duration of the call a SIGINT handler of ours sits in front of Python's: it
//   cancels the token (an atomic store: async-signal-safe) and then calls Python's handler,
//   which records the signal as always. The loops of f stop at their next interruption_point
//   (between problems, slices, RANSAC iterations), f's threads and the thread pool finish
//   cleanly, Python's handler is put back, and PyErr_CheckSignals raises KeyboardInterrupt.
//   No thread is started: the cost per call is two sigaction calls.
// * Windows (signals are delivered on a thread of their own there): f runs on a worker thread
//   while the calling thread, GIL released, wakes every 20 ms to call PyErr_CheckSignals and
//   cancels the token when a handler raises.
//
// Only a call on the main thread, with Python's default SIGINT handler (KeyboardInterrupt), is
// made interruptible; elsewhere f simply runs with the GIL released, as before.
#pragma once

#include <nanobind/nanobind.h>

#include <atomic>
#include <csignal>
#include <exception>

#include "parallel/interrupt.h"
#include "sospnp/types.h"

#ifdef _WIN32
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <thread>
#else
#include <signal.h>
#endif

namespace sospnp_py {

// True on Python's main thread while SIGINT raises KeyboardInterrupt (the default handler).
inline bool ctrl_c_raises_here() {
  static const unsigned long main_ident = nanobind::cast<unsigned long>(
      nanobind::module_::import_("threading").attr("main_thread")().attr("ident"));
  if (PyThread_get_thread_ident() != main_ident) return false;
  static PyObject* const getsignal =
      nanobind::object(nanobind::module_::import_("signal").attr("getsignal")).release().ptr();
  static PyObject* const default_handler =
      nanobind::object(nanobind::module_::import_("signal").attr("default_int_handler")).release().ptr();
  static PyObject* const sigint = nanobind::int_(SIGINT).release().ptr();
  PyObject* h = PyObject_CallOneArg(getsignal, sigint);
  if (!h) {
    PyErr_Clear();
    return false;
  }
  const bool is_default = h == default_handler;
  Py_DECREF(h);
  return is_default;
}

// What f threw, rethrown with the GIL held; Interrupted (the signal came but no handler raised)
// becomes KeyboardInterrupt.
inline void rethrow(const std::exception_ptr& error) {
  if (PyErr_CheckSignals() != 0) throw nanobind::python_error();  // KeyboardInterrupt
  if (!error) return;
  try {
    std::rethrow_exception(error);
  } catch (const sospnp::detail::Interrupted&) {
    PyErr_SetNone(PyExc_KeyboardInterrupt);
    throw nanobind::python_error();
  }
}

#ifndef _WIN32

namespace interrupt_detail {
inline std::atomic<sospnp::detail::CancellationToken*> active{nullptr};
inline struct sigaction python_handler;  // Python's, called after ours

inline void on_sigint(int sig, siginfo_t* info, void* context) {
  if (sospnp::detail::CancellationToken* t = active.load()) t->cancel();
  const struct sigaction& p = python_handler;
  if (p.sa_flags & SA_SIGINFO)
    p.sa_sigaction(sig, info, context);
  else
    p.sa_handler(sig);
}
}  // namespace interrupt_detail

// Call with the GIL held; f must not touch Python objects. Returns when f has returned; raises
// KeyboardInterrupt if Ctrl-C came meanwhile, else rethrows what f threw.
template <class F>
void call_interruptible(F&& f) {
  namespace d = interrupt_detail;
  struct sigaction previous{};
  const bool ours =
      ctrl_c_raises_here() && sigaction(SIGINT, nullptr, &previous) == 0 &&
      ((previous.sa_flags & SA_SIGINFO) ? previous.sa_sigaction != nullptr
                                        : previous.sa_handler != SIG_DFL && previous.sa_handler != SIG_IGN);
  sospnp::detail::CancellationToken token;
  bool installed = false;
  if (ours) {
    d::python_handler = previous;
    d::active.store(&token);
    struct sigaction mine{};
    mine.sa_sigaction = d::on_sigint;
    mine.sa_mask = previous.sa_mask;
    mine.sa_flags = (previous.sa_flags & ~SA_RESETHAND) | SA_SIGINFO;
    installed = sigaction(SIGINT, &mine, nullptr) == 0;
  }
  std::exception_ptr error;
  {
    nanobind::gil_scoped_release release;
    const sospnp::detail::TokenScope scope(installed ? &token : nullptr);
    try {
      f();
    } catch (...) { error = std::current_exception(); }
  }
  if (installed) sigaction(SIGINT, &previous, nullptr);
  d::active.store(nullptr);
  rethrow(error);
}

#else  // _WIN32

template <class F>
void call_interruptible(F&& f) {
  if (!ctrl_c_raises_here()) {
    std::exception_ptr error;
    {
      nanobind::gil_scoped_release release;
      try {
        f();
      } catch (...) { error = std::current_exception(); }
    }
    rethrow(error);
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
  rethrow(error);
}

#endif

// A solve with the GIL released: `method="slices"` (the long one) through call_interruptible,
// so that Ctrl-C stops its threads; every other method as a plain call.
template <class F>
sospnp::PnPResult solve_released(const sospnp::SolveOptions& options, F&& run) {
  if (options.method == sospnp::Method::kSlices) {
    sospnp::PnPResult r;
    call_interruptible([&] { r = run(); });
    return r;
  }
  nanobind::gil_scoped_release release;
  return run();
}

}  // namespace sospnp_py
