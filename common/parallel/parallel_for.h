#pragma once

/// @file
/// The one thread pool octcal needs: independent work items spread over a few threads.

#include <algorithm>
#include <atomic>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

namespace octcal {

/// Calls fn(index, worker) for every index in [0, count) on min(threads, count) threads (the
/// calling thread alone when threads ≤ 1), each thread — worker w in [0, threads) — taking the
/// next index as it finishes one; what a worker keeps between indices (a detector's working
/// memory) can be indexed by w. fn must write only what belongs to its index and its worker.
/// The first exception any fn throws stops the others from taking new indices and is rethrown
/// here once every thread has stopped.
template <typename F>
void ParallelForWithWorker(int count, int threads, const F& fn) {
  if (threads <= 1 || count <= 1) {
    for (int index = 0; index < count; ++index) fn(index, 0);
    return;
  }
  std::atomic<int> next{0};
  std::exception_ptr error;
  std::mutex error_mutex;
  std::vector<std::thread> pool;
  for (int t = 0; t < std::min(threads, count); ++t) {
    pool.emplace_back([&, t] {
      try {
        for (int index = next++; index < count; index = next++) fn(index, t);
      } catch (...) {
        std::lock_guard<std::mutex> lock(error_mutex);
        if (!error) error = std::current_exception();
        next = count;
      }
    });
  }
  for (std::thread& t : pool) t.join();
  if (error) std::rethrow_exception(error);
}

/// ParallelForWithWorker for work that keeps nothing per worker: fn(index).
template <typename F>
void ParallelFor(int count, int threads, const F& fn) {
  ParallelForWithWorker(count, threads, [&fn](int index, int) { fn(index); });
}

}  // namespace octcal
