// libFuzzer target: identification from a CSV record, as `settle identify` reads it: the
// first column the time, the second the signal (a header and up to a few thousand rows).
// The result is either refused with a settle::Error or has finite modes with positive
// frequencies and damping ratios in [0, 1).

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>

#include "fuzz_support.hpp"
#include "settle/error.hpp"
#include "settle/identify.hpp"
#include "settle/io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace settle;
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const CsvTable table = parse_csv(text, "fuzz.csv");
    if (table.columns.size() < 2) return 0;
    IdentifyOptions options;
    // The last column (when there are three or more) chooses the method and the mode count.
    if (table.columns.size() >= 3) {
      const double pick = table.data.back().front();
      const auto m = static_cast<unsigned>(std::fmod(std::abs(pick), 3.0));
      options.method = m == 0   ? IdentifyMethod::automatic
                       : m == 1 ? IdentifyMethod::matrix_pencil
                                : IdentifyMethod::log_decrement;
      options.modes = static_cast<std::size_t>(std::fmod(std::abs(pick), 4.0));
    }
    const IdentifyResult r = identify(table.data[0], table.data[1], options);
    for (std::size_t i = 0; i < r.modes.size(); ++i) {
      const IdentifiedMode& m = r.modes[i];
      fuzz::require(std::isfinite(m.frequency_hz) && m.frequency_hz > 0, "finite frequency");
      fuzz::require(m.damping_ratio >= 0 && m.damping_ratio < 1, "damping ratio in [0, 1)");
      fuzz::require(std::isfinite(m.amplitude), "finite amplitude");
    }
  } catch (const Error&) {
  }
  return 0;
}
