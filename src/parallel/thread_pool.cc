#include "parallel/thread_pool.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <thread>
#include <vector>

#include "parallel/interrupt.h"

#ifdef _WIN32
#include <process.h>
#define SOSPNP_GETPID _getpid
#else
#include <unistd.h>
#define SOSPNP_GETPID getpid
#endif

namespace sospnp::detail {

namespace {

class Pool {
 public:
  explicit Pool(long pid) : pid_(pid) {}
  long pid() const { return pid_; }

  // False if the pool is running another loop (the caller then runs the tasks itself).
  bool try_run(int n_tasks, int helpers, TaskFn fn, void* context) {
    std::unique_lock<std::mutex> busy(busy_, std::try_to_lock);
    if (!busy.owns_lock()) return false;
    {
      std::lock_guard<std::mutex> lk(mu_);
      while (static_cast<int>(workers_.size()) < helpers) workers_.emplace_back(&Pool::work, this, job_);
      fn_ = fn;
      context_ = context;
      token_ = current_token();
      interrupted_.store(false);
      n_tasks_ = n_tasks;
      next_.store(0);
      seats_ = helpers;
      ++job_;
      posted_.store(job_, std::memory_order_release);
    }
    wake_.notify_all();
    run_tasks(fn, context, n_tasks);
    std::unique_lock<std::mutex> lk(mu_);
    seats_ = 0;  // helpers that wake from now on sit this loop out
    done_.wait(lk, [&] { return running_ == 0; });
    if (interrupted_.load()) throw Interrupted();  // after the helpers left: the pool stays usable
    return true;
  }

 private:
  // The loop's tasks from the shared counter, until none is left or the call is cancelled
  // (interrupt.h): a cancelled loop skips the tasks not yet started.
  void run_tasks(TaskFn fn, void* context, int n) {
    for (int i = next_.fetch_add(1); i < n; i = next_.fetch_add(1)) {
      try {
        interruption_point();
        fn(context, i);
      } catch (const Interrupted&) {
        interrupted_.store(true);
        return;
      }
    }
  }

  void work(uint64_t seen) {
    std::unique_lock<std::mutex> lk(mu_);
    for (;;) {
      // Spin a little before parking: a caller in a loop (one sweep every few hundred us) then
      // finds its helper awake; waking a parked thread (a futex and, on a virtual machine, an
      // idle vCPU) costs about as much as the loop saves.
      lk.unlock();
      const auto until = std::chrono::steady_clock::now() + std::chrono::microseconds(200);
      while (posted_.load(std::memory_order_acquire) == seen && std::chrono::steady_clock::now() < until)
        std::this_thread::yield();
      lk.lock();
      wake_.wait(lk, [&] { return job_ != seen && seats_ > 0; });
      seen = job_;
      --seats_;
      ++running_;
      const TaskFn fn = fn_;
      void* const context = context_;
      const int n = n_tasks_;
      CancellationToken* const token = token_;
      lk.unlock();
      {
        const TokenScope scope(token);  // the caller's cancellation reaches this helper
        run_tasks(fn, context, n);
      }
      lk.lock();
      if (--running_ == 0) done_.notify_one();
    }
  }

  const long pid_;   // the process that made the pool
  std::mutex busy_;  // held by the caller for a whole loop
  std::mutex mu_;    // guards everything below but next_
  std::condition_variable wake_, done_;
  std::vector<std::thread> workers_;
  TaskFn fn_ = nullptr;
  void* context_ = nullptr;
  CancellationToken* token_ = nullptr;  // the caller's (interrupt.h), for the helpers
  int n_tasks_ = 0;
  std::atomic<bool> interrupted_{false};
  std::atomic<int> next_{0};
  int seats_ = 0;    // helpers that may still join the current loop
  int running_ = 0;  // helpers inside it
  uint64_t job_ = 0;
  std::atomic<uint64_t> posted_{0};  // job_, readable without the lock (the spin)
};

// One pool per process, created on first use and never destroyed: its workers stay parked at
// exit. A pool inherited through fork() (its threads gone, its mutexes in any state) is
// replaced, never touched.
Pool* process_pool() {
  static std::atomic<Pool*> pool{nullptr};
  const long pid = static_cast<long>(SOSPNP_GETPID());
  Pool* p = pool.load(std::memory_order_acquire);
  while (!p || p->pid() != pid) {
    Pool* fresh = new Pool(pid);
    if (pool.compare_exchange_strong(p, fresh, std::memory_order_acq_rel)) return fresh;
    delete fresh;  // another thread installed one first (no workers started yet)
  }
  return p;
}

}  // namespace

void parallel_for(int n_tasks, int max_threads, TaskFn fn, void* context) {
  const int threads = std::max(1, std::min(max_threads, n_tasks));
  if (threads > 1 && process_pool()->try_run(n_tasks, threads - 1, fn, context)) return;
  for (int i = 0; i < n_tasks; ++i) {
    interruption_point();
    fn(context, i);
  }
}

}  // namespace sospnp::detail
