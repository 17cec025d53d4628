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

/// Calls fn(index) for every index in [0, count) on `threads` threads (the calling thread alone
/// when threads ≤ 1), each thread taking the next index as it finishes one. fn must write only
/// what belongs to its index. The first exception any fn throws stops the others from taking
/// new indices and is rethrown here once every thread has stopped.
template <typename F>
void ParallelFor(int count, int threads, const F& fn) {
  if (threads <= 1 || count <= 1) {
    for (int index = 0; index < count; ++index) fn(index);
    return;
  }
  std::atomic<int> next{0};
  std::exception_ptr error;
  std::mutex error_mutex;
  std::vector<std::thread> pool;
  for (int t = 0; t < std::min(threads, count); ++t) {
    pool.emplace_back([&] {
      try {
        for (int index = next++; index < count; index = next++) fn(index);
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

}  // namespace octcal
