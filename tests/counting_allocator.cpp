// The allocation counter of counting_allocator.hpp. Link with settle_count_allocations().

#include "counting_allocator.hpp"

#include <atomic>
#include <cstddef>
#include <cstdlib>
#include <new>

namespace {
std::atomic<bool> g_counting{false};
std::atomic<long> g_count{0};
}  // namespace

#ifndef SETTLE_COUNTING_OFF  // ThreadSanitizer brings its own operator new (check_tsan.sh)
extern "C" {
// Provided by the linker's --wrap: the real allocator functions.
void* __real_malloc(std::size_t size);
void* __real_calloc(std::size_t count, std::size_t size);
void* __real_realloc(void* p, std::size_t size);
void* __real_aligned_alloc(std::size_t alignment, std::size_t size);
int __real_posix_memalign(void** p, std::size_t alignment, std::size_t size);
}

namespace {

inline void count() noexcept {
  if (g_counting.load(std::memory_order_relaxed)) g_count.fetch_add(1, std::memory_order_relaxed);
}

void* allocate(std::size_t n, std::size_t align) noexcept {
  count();
  if (n == 0) n = 1;
  if (align <= alignof(std::max_align_t)) return __real_malloc(n);
  return __real_aligned_alloc(align, (n + align - 1) / align * align);
}

void* allocate_or_throw(std::size_t n, std::size_t align = 0) {
  if (void* p = allocate(n, align)) return p;
  throw std::bad_alloc();
}

}  // namespace

extern "C" {
void* __wrap_malloc(std::size_t size) {
  count();
  return __real_malloc(size);
}
void* __wrap_calloc(std::size_t n, std::size_t size) {
  count();
  return __real_calloc(n, size);
}
void* __wrap_realloc(void* p, std::size_t size) {
  count();
  return __real_realloc(p, size);
}
void* __wrap_aligned_alloc(std::size_t alignment, std::size_t size) {
  count();
  return __real_aligned_alloc(alignment, size);
}
int __wrap_posix_memalign(void** p, std::size_t alignment, std::size_t size) {
  count();
  return __real_posix_memalign(p, alignment, size);
}
}

void* operator new(std::size_t n) {
  return allocate_or_throw(n);
}
void* operator new[](std::size_t n) {
  return allocate_or_throw(n);
}
void* operator new(std::size_t n, std::align_val_t a) {
  return allocate_or_throw(n, static_cast<std::size_t>(a));
}
void* operator new[](std::size_t n, std::align_val_t a) {
  return allocate_or_throw(n, static_cast<std::size_t>(a));
}
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  return allocate(n, 0);
}
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept {
  return allocate(n, 0);
}
void* operator new(std::size_t n, std::align_val_t a, const std::nothrow_t&) noexcept {
  return allocate(n, static_cast<std::size_t>(a));
}
void* operator new[](std::size_t n, std::align_val_t a, const std::nothrow_t&) noexcept {
  return allocate(n, static_cast<std::size_t>(a));
}
void operator delete(void* p) noexcept {
  std::free(p);
}
void operator delete[](void* p) noexcept {
  std::free(p);
}
void operator delete(void* p, std::size_t) noexcept {
  std::free(p);
}
void operator delete[](void* p, std::size_t) noexcept {
  std::free(p);
}
void operator delete(void* p, std::align_val_t) noexcept {
  std::free(p);
}
void operator delete[](void* p, std::align_val_t) noexcept {
  std::free(p);
}
void operator delete(void* p, std::size_t, std::align_val_t) noexcept {
  std::free(p);
}
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept {
  std::free(p);
}
void operator delete(void* p, const std::nothrow_t&) noexcept {
  std::free(p);
}
void operator delete[](void* p, const std::nothrow_t&) noexcept {
  std::free(p);
}
void operator delete(void* p, std::align_val_t, const std::nothrow_t&) noexcept {
  std::free(p);
}
void operator delete[](void* p, std::align_val_t, const std::nothrow_t&) noexcept {
  std::free(p);
}

#endif  // SETTLE_COUNTING_OFF

namespace settle::test {

void start_counting_allocations() noexcept {
  g_count.store(0);
  g_counting.store(true);
}

long stop_counting_allocations() noexcept {
  g_counting.store(false);
  return g_count.load();
}

long counted_allocations() noexcept {
  return g_count.load();
}

long allocate_one_of_each() noexcept {
  // Volatile sinks: the compiler may not elide an allocation whose pointer escapes.
  void* volatile sink = nullptr;
  long made = 0;
  auto keep = [&](void* p) {
    sink = p;
    ++made;
    return sink;
  };
  delete static_cast<int*>(keep(new int(1)));
  delete[] static_cast<int*>(keep(new int[3]));
  struct alignas(64) Wide {
    double x[8];
  };
  delete static_cast<Wide*>(keep(new Wide{}));
  delete static_cast<int*>(keep(new (std::nothrow) int(2)));
  std::free(keep(std::malloc(16)));
  std::free(keep(std::calloc(4, 8)));
  void* grown = keep(std::malloc(8));
  std::free(keep(std::realloc(grown, 64)));
  std::free(keep(std::aligned_alloc(64, 128)));
  void* aligned = nullptr;
  if (posix_memalign(&aligned, 64, 128) == 0) std::free(keep(aligned));
  return made;
}

}  // namespace settle::test
