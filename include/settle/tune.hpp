#pragma once
/// \file tune.hpp
/// From an identified mode to a recommended shaper: every shaper design is put on the command
/// grid for the mode and scored by its delay and its worst-case residual vibration over the
/// band the mode may really lie in (its identified uncertainty, widened to the user's margin)
/// and over the damping range the identification allows; the shortest one that keeps the
/// residual within the tolerance everywhere in that band is recommended. `settle tune` is
/// this on a user's recording, with the record's spectrum, the decay and its fit, and the
/// shapers' residual curves in its report.

#include <cstddef>
#include <string>
#include <vector>

#include "settle/design.hpp"
#include "settle/shaper.hpp"

namespace settle {

/// How tune() builds the band and scores the shapers.
struct TuneOptions {
  /// Relative margin m around the identified frequency f: the band is at least f (1 ± m);
  /// in [0, 0.9].
  double margin = 0.1;
  /// The band also covers f ± sigma_factor · σ_f (the identification's uncertainty) and the
  /// damping range ζ ± sigma_factor · σ_ζ; in [0, 10].
  double sigma_factor = 2.0;
  /// Residual vibration the recommendation must stay at or below over the band, in
  /// [kMinVtol, 1); also the EI family's and SI's design tolerance.
  double vtol = 0.05;
  /// Command rate [Hz] the shapers are put on; 0 designs in continuous time.
  double sample_rate_hz = 0.0;
  /// The designs compared (default: all of kAllShaperKinds); at least one, no repeats.
  std::vector<ShaperKind> shapers{std::begin(kAllShaperKinds), std::end(kAllShaperKinds)};
  /// Dampings the worst case is taken over: this many evenly spaced over the range (both
  /// ends included; 1: the range's middle), in [1, 101].
  std::size_t dampings = 5;
  /// Frequencies of the initial scan of the band, in [3, 1e6]; the largest value found for
  /// each damping is then refined between its neighbours (golden section, 1e-9 relative).
  std::size_t points = 1001;

  /// Throws InvalidArgument naming the first option out of range.
  void validate() const;
  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const TuneOptions&, const TuneOptions&) = default;
};

/// The worst residual of a shaper over a band and damping range, and where it is.
struct WorstResidual {
  /// max V over the band and the sampled dampings, dimensionless.
  double residual = 0.0;
  /// The frequency [Hz] of the maximum.
  double frequency_hz = 0.0;
  /// The damping ratio of the maximum.
  double damping_ratio = 0.0;
  friend bool operator==(const WorstResidual&, const WorstResidual&) = default;
};

/// The largest residual_vibration() of `shaper` for f in `band_hz` and ζ at `dampings` evenly
/// spaced values of `damping` (see TuneOptions::dampings, ::points). Throws InvalidArgument for
/// an empty or non-positive band, a damping range outside [0, 1) or bad counts.
WorstResidual worst_residual(const Shaper& shaper, const Range& band_hz, const Range& damping,
                             std::size_t dampings = 5, std::size_t points = 1001);

/// One shaper of a tune() comparison.
struct TuneCandidate {
  /// The design, on the command grid, for the identified mode (SI: for the band and range).
  Shaper shaper;
  /// Its delay: the last impulse's time [s].
  double delay_s = 0.0;
  /// Its worst residual over the band and damping range.
  WorstResidual worst;
  /// V at the identified mode itself.
  double residual_at_mode = 0.0;
  /// worst.residual ≤ vtol (1e-6 relative slack: the tolerance SI designs are checked to).
  bool meets_vtol = false;
  /// No other candidate is both no longer and no worse, and better in one of the two.
  bool pareto = false;
  friend bool operator==(const TuneCandidate&, const TuneCandidate&) = default;
};

/// What tune() found.
struct TuneResult {
  /// The identified mode the shapers are designed for.
  Mode mode;
  /// Its standard deviations (as given).
  double frequency_std_hz = 0.0;
  /// See frequency_std_hz.
  double damping_std = 0.0;
  /// The band the worst case is taken over [Hz].
  Range band_hz;
  /// The damping range the worst case is taken over.
  Range damping;
  /// The options used.
  TuneOptions options;
  /// Every design, by increasing delay (ties: smaller worst residual first).
  std::vector<TuneCandidate> candidates;
  /// Index into candidates of the recommendation: the shortest that meets vtol, else the one
  /// with the smallest worst residual.
  std::size_t recommended = 0;
  /// The recommendation and its reason, in one sentence.
  std::string reason;
  /// Designs that could not be made for this mode and grid, each "name: why".
  std::vector<std::string> skipped;
  friend bool operator==(const TuneResult&, const TuneResult&) = default;
};

/// Designs every shaper of `options` for `mode` (validated) on the command grid, scores each
/// over the band f ± max(margin·f, sigma_factor·σ_f) and the damping range
/// ζ ± sigma_factor·σ_ζ (clipped to [0, 0.99]) and recommends one. A design that cannot be
/// made (e.g. its impulses would not fit the grid) is left out; NoResult when none can.
/// Throws InvalidArgument for a bad mode, stds or options (the band's upper edge must stay
/// below the grid's Nyquist frequency).
TuneResult tune(const Mode& mode, double frequency_std_hz, double damping_std,
                const TuneOptions& options = {});

}  // namespace settle
