#pragma once
// Reads a file of little-endian doubles back to back (what the bench/compare_*.py scripts
// write for the --compare modes of the benchmarks).

#include <cstddef>
#include <fstream>
#include <optional>
#include <vector>

namespace bench {

/// The doubles of the file at `path`, or nothing when it cannot be read.
inline std::optional<std::vector<double>> read_f64(const char* path) {
  std::ifstream data(path, std::ios::binary | std::ios::ate);
  if (!data) return std::nullopt;
  const auto bytes = static_cast<std::size_t>(data.tellg());
  data.seekg(0);
  std::vector<double> x(bytes / sizeof(double));
  data.read(reinterpret_cast<char*>(x.data()), static_cast<std::streamsize>(bytes));
  return x;
}

}  // namespace bench
