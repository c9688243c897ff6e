// Cancellation (src/parallel/interrupt.h): a cancelled token stops parallel_for and the batch
// front door with Interrupted, the helper threads see the caller's token, the pool and the batch
// work again afterwards, and a thread without a token is never interrupted.
#include <atomic>
#include <chrono>
#include <thread>
#include <vector>

#include "harness.h"
#include "parallel/interrupt.h"
#include "parallel/thread_pool.h"
#include "sospnp/batch.h"

using namespace sospnp::detail;

static void test_no_token_never_throws() {
  bool threw = false;
  try {
    interruption_point();
  } catch (const Interrupted&) { threw = true; }
  CHECK(!threw && current_token() == nullptr, "a thread without a token was interrupted");
}

static void test_scope_nests() {
  CancellationToken a, b;
  {
    const TokenScope sa(&a);
    {
      const TokenScope sb(&b);
      CHECK(current_token() == &b, "inner scope");
    }
    CHECK(current_token() == &a, "outer scope restored");
  }
  CHECK(current_token() == nullptr, "no token after the scopes");
}

// A loop of 2000 tasks of 1 ms on 2 threads, cancelled after ~20 ms: it throws Interrupted long
// before its 1 s, every task that ran saw the token on its thread, and the pool then runs a
// full loop.
static void test_parallel_for_stops_and_pool_survives() {
  CancellationToken token;
  std::atomic<int> ran{0}, saw_token{0};
  bool threw = false;
  const auto t0 = std::chrono::steady_clock::now();
  std::thread canceller([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    token.cancel();
  });
  {
    const TokenScope scope(&token);
    try {
      parallel_for(2000, 2, [&](int) {
        if (current_token() == &token) ++saw_token;
        ++ran;
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
      });
    } catch (const Interrupted&) { threw = true; }
  }
  canceller.join();
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  CHECK(threw, "a cancelled loop returned normally");
  CHECK(ran.load() < 2000, "all %d tasks ran after the cancellation", ran.load());
  CHECK(saw_token.load() == ran.load(), "%d of %d tasks ran without the caller's token",
        ran.load() - saw_token.load(), ran.load());
  CHECK(s < 0.9, "the loop took %.3f s (cancelled at 0.02 s)", s);
  std::vector<int> hits(500, 0);
  parallel_for(500, 2, [&](int i) { ++hits[i]; });
  bool all_once = true;
  for (int h : hits) all_once = all_once && h == 1;
  CHECK(all_once, "the pool after an interrupted loop: not every task ran exactly once");
}

static void test_batch_stops_and_runs_again() {
  std::mt19937 rng(5);
  const int m = 400, n = 8;
  std::vector<double> X, U;
  std::vector<int64_t> offsets{0};
  for (int i = 0; i < m; ++i) {
    const auto inst = sospnp_test::make_instance(rng, n, 0.5);
    for (int k = 0; k < n; ++k)
      for (int a = 0; a < 3; ++a) {
        X.push_back(inst.X(a, k));
        U.push_back(inst.U(a, k));
      }
    offsets.push_back(offsets.back() + n);
  }
  sospnp::BatchInput in;
  in.points3d = X.data();
  in.observations = U.data();
  in.bearings = true;
  in.offsets = offsets.data();
  in.m = m;
  std::vector<double> R(9 * m), t(3 * m), q(4 * m), cost(m), lb(m), gap(m);
  std::vector<uint8_t> cert(m);
  std::vector<int8_t> status(m, -1);
  std::vector<int32_t> iters(m);
  const sospnp::BatchOutputView out{R.data(),   t.data(),    q.data(),      cost.data(), lb.data(),
                                    gap.data(), cert.data(), status.data(), iters.data()};
  CancellationToken token;
  token.cancel();  // cancelled before it starts: no problem is solved
  bool threw = false;
  {
    const TokenScope scope(&token);
    try {
      sospnp::solve_pnp_batch(in, sospnp::SolveOptions(), 2, out);
    } catch (const Interrupted&) { threw = true; }
  }
  int untouched = 0;
  for (int8_t s : status) untouched += s == -1;
  CHECK(threw && untouched == m, "threw %d, %d of %d problems untouched", threw, untouched, m);
  sospnp::solve_pnp_batch(in, sospnp::SolveOptions(), 2, out);  // no token: the whole batch
  int certified = 0;
  for (int8_t s : status) certified += s == static_cast<int8_t>(sospnp::Status::kCertified);
  CHECK(certified > m / 2, "after the interrupted call: %d of %d certified", certified, m);
}

int main() {
  test_no_token_never_throws();
  test_scope_nests();
  test_parallel_for_stops_and_pool_survives();
  test_batch_stops_and_runs_again();
  return sospnp_test::report();
}
