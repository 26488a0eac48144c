#pragma once
/// \file streaming.hpp
/// A real-time input-shaping filter for N joints at a fixed command rate.
///
/// The constructor allocates everything; step() is noexcept and allocates nothing, and
/// next_segment() allocates nothing either. Each tick takes one command sample per joint and
/// returns the shaped sample: with one shaper, y[k] = Σ_i A_i q[k − d_i] (evaluated as
/// q[k − d_n] + Σ_i A_i (q[k − d_i] − q[k − d_n]), so the output settles on the last input
/// exactly). A new shaper for the next segment shapes only the increments that arrive from
/// then on; the increments already received finish with their own shaper and the two are
/// superposed, so the output never jumps at a switch. On the same grid the output equals
/// offline shape() with SegmentShaper start times at the switching ticks, to rounding.
///
/// Shapers must lie on the command grid: Shaper::sample_rate_hz equal to the filter's rate
/// (design them with DesignRequest::sample_rate_hz set to it, see design.hpp).

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "settle/shaper.hpp"

namespace settle {

/// Sizes fixed at setup: they bound what the filter can hold without allocating.
struct StreamingConfig {
  /// Number of joints N, ≥ 1.
  std::size_t joints = 6;
  /// Command rate [Hz], finite, > 0; every shaper's sample_rate_hz must equal it.
  double sample_rate_hz = 1000.0;
  /// Longest shaper the filter accepts, as its last impulse's delay [samples], ≥ 0 and
  /// ≤ 1e7; it sets the history length (the next power of two above it, per joint).
  std::size_t max_delay_samples = 1000;
  /// Most impulses of one shaper, ≥ 1.
  std::size_t max_impulses = 32;
  /// Most segments shaping at once: the current one plus older ones whose shaped motion is
  /// still ringing out after next_segment(); ≥ 1.
  std::size_t max_segments = 4;

  /// Throws InvalidArgument naming the field and its allowed range.
  void validate() const;
  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const StreamingConfig&, const StreamingConfig&) = default;
};

/// The streaming shaper. Copying or moving it is setup work (a copy allocates); do it before
/// the control loop starts.
class StreamingShaper {
 public:
  /// Sets the filter up at rest at `initial_positions_rad` (N values [rad]) with `shaper`.
  /// Allocates. Throws InvalidArgument for a bad config, a shaper not valid for it (see
  /// next_segment()) or a wrong number of positions.
  StreamingShaper(const StreamingConfig& config, const Shaper& shaper,
                  std::span<const double> initial_positions_rad);

  /// One tick: takes the command of every joint (N values [rad]) and writes the shaped
  /// command (N values [rad]); input and output may be the same array. Returns false and
  /// does nothing when either span does not hold N values. Never allocates, never throws.
  bool step(std::span<const double> input_rad, std::span<double> output_rad) noexcept;

  /// Starts a new segment: inputs from the next step() on are shaped by `shaper`; the
  /// segment so far keeps its own. Returns false and changes nothing when max_segments
  /// segments are still ringing (retry on a later tick). Allocates nothing. Throws
  /// InvalidArgument (changing nothing) unless the shaper is valid (sorted, first at 0,
  /// ΣA = 1 within 1e-9, finite), its sample_rate_hz equals the filter's rate, its impulses
  /// are on that grid, at most max_impulses of them, and its delay ≤ max_delay_samples.
  [[nodiscard]] bool next_segment(const Shaper& shaper);

  /// Back to rest at `positions_rad` (N values) with the current shaper as the only segment
  /// and the tick count at 0. Allocates nothing. Throws InvalidArgument for a wrong size or a
  /// non-finite position.
  void reset(std::span<const double> positions_rad);

  /// The setup sizes.
  [[nodiscard]] const StreamingConfig& config() const noexcept { return config_; }
  /// Segments contributing to the output (≥ 1).
  [[nodiscard]] std::size_t active_segments() const noexcept { return active_; }
  /// Ticks run since setup or reset.
  [[nodiscard]] std::int64_t ticks() const noexcept { return ticks_; }
  /// Delay of the current shaper: its last impulse [samples].
  [[nodiscard]] std::size_t delay_samples() const noexcept;

 private:
  struct Segment {
    std::int64_t start = 0;  // index of the segment's first input
    std::int64_t end = 0;    // index of its last input (kOpen while current)
    std::size_t impulses = 0;
  };

  void check_shaper(const Shaper& shaper) const;
  void load(std::size_t slot, const Shaper& shaper) noexcept;
  [[nodiscard]] std::size_t slot(std::size_t nth) const noexcept {
    const std::size_t s = oldest_ + nth;  // nth < max_segments: no division needed
    return s < config_.max_segments ? s : s - config_.max_segments;
  }
  [[nodiscard]] const double* row(std::int64_t index) const noexcept {
    return history_.data() + (static_cast<std::uint64_t>(index) & mask_) * config_.joints;
  }
  template <std::size_t N>
  void fast_tick(const double* in, double* out, std::int64_t k) noexcept;
  template <std::size_t N>
  void superpose(std::int64_t k, double* out) noexcept;
  template <std::size_t... N>
  void choose_kernels(std::index_sequence<N...>) noexcept;
  void segments_changed() noexcept;

  StreamingConfig config_;
  std::uint64_t mask_ = 0;
  std::vector<double> history_;       // ring of (mask_ + 1) rows of N inputs
  std::vector<Segment> segments_;     // ring of max_segments, oldest_ first, active_ in use
  std::vector<std::int64_t> delays_;  // max_segments × max_impulses, per slot
  std::vector<double> amplitudes_;    // likewise
  std::size_t oldest_ = 0;
  std::size_t active_ = 1;
  std::int64_t ticks_ = 0;
  std::int64_t horizon_ = 0;    // last input index of the most recently retired segment
  std::int64_t max_delay_ = 0;  // largest delay among the active segments
  // The single-segment fast path: where its impulses are, how many, and its delay.
  std::size_t fast_offset_ = 0;
  std::size_t fast_count_ = 0;
  std::int64_t fast_last_delay_ = 0;
  // The tick loops compiled for this joint count (N = 1 … 8, else generic).
  void (StreamingShaper::*kernel_)(const double*, double*, std::int64_t) noexcept = nullptr;
  void (StreamingShaper::*general_)(std::int64_t, double*) noexcept = nullptr;
};

}  // namespace settle
