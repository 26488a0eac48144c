#pragma once
// The one worker pool of settle's multi-threaded loops (calibration chunks, evaluation moves,
// the physics fit's modal analyses, the demo's paper points). Internal header.

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

namespace settle::detail {

/// `requested` threads, or all cores for 0 (at least 1).
inline unsigned thread_count(unsigned requested) {
  if (requested != 0) return requested;
  return std::max(1u, std::thread::hardware_concurrency());
}

/// Calls f(i) once for every i in [0, n) on min(threads, n) threads (threads ≥ 1; the caller
/// runs one of them), indices handed out in ascending order. The first exception f throws
/// wins: no index is started after it, the running ones finish, and it is rethrown once every
/// thread has joined.
template <class F>
void parallel_for(std::size_t n, unsigned threads, F&& f) {
  const std::size_t workers = std::min<std::size_t>(std::max(threads, 1u), n);
  std::atomic<std::size_t> next{0};
  std::mutex mutex;
  std::exception_ptr failure;
  auto work = [&] {
    for (std::size_t i = next.fetch_add(1); i < n; i = next.fetch_add(1)) {
      try {
        f(i);
      } catch (...) {
        const std::lock_guard lock(mutex);
        if (!failure) failure = std::current_exception();
        next.store(n);
      }
    }
  };
  if (workers <= 1) {
    work();
  } else {
    std::vector<std::jthread> pool;
    pool.reserve(workers - 1);
    for (std::size_t t = 1; t < workers; ++t) pool.emplace_back(work);
    work();
  }
  if (failure) std::rethrow_exception(failure);
}

}  // namespace settle::detail
