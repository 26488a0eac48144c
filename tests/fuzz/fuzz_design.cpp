// libFuzzer target: shaper design from arbitrary doubles (any kind, one to three modes, any
// tolerance, band, damping range and sample rate). Every request either is refused with a
// settle::Error or gives a valid shaper (Shaper::validate(): sorted non-negative finite times,
// finite amplitudes summing to 1) whose impulses lie on the grid when a rate is given; and it
// finishes within libFuzzer's -timeout (the work bounds of docs/shapers.md).

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <iterator>

#include "fuzz_support.hpp"
#include "settle/design.hpp"
#include "settle/error.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace settle;
  fuzz::Bytes in(data, size);
  DesignRequest r;
  r.kind = kAllShaperKinds[in.below(std::size(kAllShaperKinds))];
  const std::size_t modes = 1 + in.below(3);
  for (std::size_t i = 0; i < modes; ++i)
    r.modes.push_back({in.number(0.1, 50), in.number(0, 0.3)});
  r.vtol = in.number(1e-3, 0.3);
  const std::uint8_t options = in.byte();
  if (options & 1) r.band_hz = Range{in.number(0.5, 30), in.number(1, 60)};
  if (options & 2) r.damping_range = Range{in.number(0, 0.1), in.number(0, 0.3)};
  if (options & 4) r.si_band_fraction = in.number(0.01, 0.5);
  r.sample_rate_hz = options & 8 ? in.number(10, 2000) : 0.0;
  try {
    const Shaper s = design(r);
    s.validate();
    if (r.sample_rate_hz > 0) {
      for (const Impulse& p : s.impulses) {
        const double k = p.time_s * r.sample_rate_hz;
        fuzz::require(std::abs(k - std::round(k)) <= 1e-6 * std::max(1.0, k), "on the grid");
      }
    }
  } catch (const Error&) {
  }
  return 0;
}
