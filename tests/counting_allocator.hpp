#pragma once
// An allocation counter for the real-time tests: proves that a path allocates nothing.
//
// counting_allocator.cpp replaces every replaceable form of the global operator new and
// delete (plain, array, sized, aligned, nothrow) with one matched pair over malloc and free, so
// that a sanitizer never sees memory allocated by one allocator freed by another, and counts
// each operator new. A binary that links it must also be linked with
// settle_count_allocations() (tests/CMakeLists.txt): the linker then routes every call to
// malloc, calloc, realloc, aligned_alloc and posix_memalign made from the binary's own objects
// and static libraries (settle's code, Eigen's inlined allocator) through the counter too.
// Allocations made inside shared libraries (libstdc++, MuJoCo) are counted where they come
// through operator new; MuJoCo's own go through mju_user_malloc, which the twin test hooks.

namespace settle::test {

/// Starts counting the allocations of every thread (resets the count to 0).
void start_counting_allocations() noexcept;

/// Stops counting; returns the allocations made since start_counting_allocations().
long stop_counting_allocations() noexcept;

/// Allocations counted since start_counting_allocations() (still counting).
long counted_allocations() noexcept;

/// Makes one allocation of each kind the counter must see (operator new, new[], aligned and
/// nothrow new, malloc, calloc, realloc, aligned_alloc, posix_memalign) and frees it; returns
/// how many it made, so a test can check that the counter saw exactly that many.
long allocate_one_of_each() noexcept;

}  // namespace settle::test
