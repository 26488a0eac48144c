#pragma once
// Shared by the libFuzzer targets of tests/fuzz: reading numbers out of the fuzzer's bytes, and
// the contract every target checks. A target may reject its input only with a settle::Error
// (the documented exceptions); anything else escaping (a std:: exception, a crash, a sanitizer
// report, a run past libFuzzer's -timeout) is a finding.

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <string_view>

namespace settle::fuzz {

/// Consumes the fuzzer's bytes front to back; past the end every read gives 0.
class Bytes {
 public:
  Bytes(const std::uint8_t* data, std::size_t size) : data_(data), size_(size) {}

  /// The next 8 bytes as a double, any bit pattern (NaN, infinities, subnormals included).
  double any_double() {
    double v = 0.0;
    take(&v, sizeof v);
    return v;
  }
  /// The next byte.
  std::uint8_t byte() {
    std::uint8_t b = 0;
    take(&b, 1);
    return b;
  }
  /// An integer in [0, n) from the next byte (n ≤ 256).
  std::size_t below(std::size_t n) { return n == 0 ? 0 : byte() % n; }
  /// A double that is usually in a plausible range and sometimes anything: the first byte
  /// chooses between a value in [lo, hi] and a raw bit pattern.
  double number(double lo, double hi) {
    const std::uint8_t how = byte();
    const double raw = any_double();
    if (how < 32) return raw;
    std::uint64_t bits = 0;
    std::memcpy(&bits, &raw, sizeof bits);
    return lo + (hi - lo) * static_cast<double>(bits >> 11) * 0x1p-53;
  }
  /// What has not been consumed, as text.
  std::string_view rest() const {
    return {reinterpret_cast<const char*>(data_ + used_), size_ - used_};
  }
  [[nodiscard]] bool empty() const { return used_ >= size_; }

 private:
  void take(void* out, std::size_t n) {
    const std::size_t k = used_ + n <= size_ ? n : size_ - used_;
    std::memcpy(out, data_ + used_, k);
    used_ += k;
  }
  const std::uint8_t* data_;
  std::size_t size_;
  std::size_t used_ = 0;
};

/// A violated property: prints it and aborts, which libFuzzer reports with the input.
[[noreturn]] inline void fail(const char* what) {
  std::fprintf(stderr, "settle fuzz: property violated: %s\n", what);
  std::abort();
}

/// Checks a property.
inline void require(bool ok, const char* what) {
  if (!ok) fail(what);
}

}  // namespace settle::fuzz
