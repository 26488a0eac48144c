// libFuzzer target: the streaming shaper fed arbitrary samples. A shaper is designed on the
// grid (or refused), the filter set up with 1 to 9 joints, then every 8 bytes are one input
// sample (non-finite and |q| > 1e300 skipped: the filter takes finite positions, and beyond
// 1e300 a difference of two can overflow), with occasional shaper switches and resets. Every
// output is finite and lies within the range of the inputs so far widened by the filter's
// gain: with one shaper y − c = Σ A_i (q_i − c), so |y − c| ≤ Σ|A| · r (c the centre and r
// the half-width of the input range); while switched shapers overlap, the telescoped sum of
// streaming.cpp bounds it by (1 + 2 Σ_s Σ|A_s|) · r; both up to rounding, a few ulps of the
// positions' magnitude. step() never fails for the right sizes.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <vector>

#include "fuzz_support.hpp"
#include "settle/design.hpp"
#include "settle/error.hpp"
#include "settle/streaming.hpp"

namespace {

double gain(const settle::Shaper& s) {
  double g = 0.0;
  for (const settle::Impulse& p : s.impulses) g += std::abs(p.amplitude);
  return g;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace settle;
  fuzz::Bytes in(data, size);
  const std::size_t joints = 1 + in.below(9);
  const double rate = 50.0 * static_cast<double>(1 + in.below(20));
  auto next_shaper = [&]() {
    DesignRequest r;
    // Every kind but si; the EI family at 50 samples per period or more, where it is not
    // redesigned as SI on the grid: an LP per input would make this target a design fuzzer
    // (fuzz_design is one) at a hundredth of the speed.
    r.kind = kAllShaperKinds[in.below(8)];
    const bool ei =
        r.kind == ShaperKind::ei || r.kind == ShaperKind::ei2 || r.kind == ShaperKind::ei3;
    r.modes = {{in.number(1.0, ei ? rate / 50 : 0.2 * rate), in.number(0.0, 0.3)}};
    r.sample_rate_hz = rate;
    return design(r);
  };
  try {
    Shaper first = next_shaper();
    StreamingConfig cfg;
    cfg.joints = joints;
    cfg.sample_rate_hz = rate;
    // Room for any shaper up to 2 s at this rate (longer ones are refused: a settle::Error).
    // Not more: the history is allocated and filled per input, the cost of every execution.
    cfg.max_delay_samples = static_cast<std::size_t>(2.0 * rate);
    cfg.max_impulses = 64;
    std::vector<double> q(joints), y(joints), lo(joints), hi(joints);
    for (std::size_t j = 0; j < joints; ++j) lo[j] = hi[j] = q[j] = in.number(-10, 10);
    for (std::size_t j = 0; j < joints; ++j) {
      if (!std::isfinite(q[j]) || std::abs(q[j]) > 1e300) lo[j] = hi[j] = q[j] = 0.0;
    }
    StreamingShaper filter(cfg, first, q);
    // Σ over the shapers that may still overlap (at most max_segments) of Σ|A|.
    std::vector<double> gains{gain(first)};
    std::size_t switches = 0;
    while (!in.empty()) {
      const std::uint8_t op = in.byte();
      if (op == 0xF0) {
        const Shaper s = next_shaper();
        if (filter.next_segment(s)) {
          gains.push_back(gain(s));
          ++switches;
        }
        continue;
      }
      if (op == 0xF1) {
        for (std::size_t j = 0; j < joints; ++j) lo[j] = hi[j] = q[j];
        filter.reset(q);
        gains.assign(1, gains.back());
        switches = 0;
        continue;
      }
      for (std::size_t j = 0; j < joints; ++j) {
        const double v = in.any_double();
        if (std::isfinite(v) && std::abs(v) <= 1e300) q[j] = v;
        lo[j] = std::min(lo[j], q[j]);
        hi[j] = std::max(hi[j], q[j]);
      }
      fuzz::require(filter.step(q, y), "step() accepts the right sizes");
      double bound = gains.back();
      if (switches > 0) {
        double sum = 0.0;
        const std::size_t from =
            gains.size() > cfg.max_segments + 1 ? gains.size() - cfg.max_segments - 1 : 0;
        for (std::size_t s = from; s < gains.size(); ++s) sum += gains[s];
        bound = 1.0 + 2.0 * sum;
      }
      for (std::size_t j = 0; j < joints; ++j) {
        fuzz::require(std::isfinite(y[j]), "finite input gives finite output");
        const double c = 0.5 * lo[j] + 0.5 * hi[j], r = 0.5 * hi[j] - 0.5 * lo[j];
        // Rounding: the filter sums up to max_impulses products of differences, each exact to
        // a few ulps of the positions' magnitude (c and r are rounded as well). Among subnormal
        // positions a relative ulp underflows: each product, and halving lo and hi for c and r,
        // then rounds by up to half the smallest subnormal.
        const double rounding = 1e-13 * (std::abs(c) + r) * (1.0 + bound) +
                                static_cast<double>(cfg.max_impulses + 4) *
                                    std::numeric_limits<double>::denorm_min() * (1.0 + bound);
        if (!(std::abs(y[j] - c) <= bound * r + rounding)) {
          std::fprintf(stderr,
                       "joint %zu of %zu: y %.17g, inputs in [%.17g, %.17g], gain %.17g, "
                       "%zu switches\n",
                       j, joints, y[j], lo[j], hi[j], bound, switches);
          fuzz::fail("output within the input range times the filter's gain");
        }
      }
    }
  } catch (const Error&) {
  }
  return 0;
}
