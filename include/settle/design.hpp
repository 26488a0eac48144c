#pragma once
/// \file design.hpp
/// Shaper designs: the zero-vibration family (ZV, ZVD, ZVDD…), MZV, the extra-insensitive
/// family (EI, 2-hump EI, 3-hump EI) solved exactly with damping, specified insensitivity (SI),
/// multi-mode designs, and discrete-time designs whose impulses lie on a command-rate grid.
///
/// Every design takes a command sample rate: 0 means continuous time; a positive rate puts
/// every impulse exactly on the grid k / rate while keeping the design's zero-vibration
/// condition at the design mode exactly (each impulse is split between its neighbouring
/// samples so that its vibration vector at the mode is preserved, Murphy & Watanabe 1992). A
/// mode at or above the rate's Nyquist frequency is refused.

#include <cstddef>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "settle/error.hpp"
#include "settle/mode.hpp"
#include "settle/range.hpp"
#include "settle/shaper.hpp"

namespace settle {

/// Mode frequencies a design accepts [Hz]: far beyond any structure settle shapes, and the
/// bounds that keep every duration, sample count and scan grid of a design finite.
inline constexpr double kMinDesignFrequencyHz = 1e-3;
/// See kMinDesignFrequencyHz.
inline constexpr double kMaxDesignFrequencyHz = 1e6;
/// Smallest vibration tolerance (vtol) of the EI family and SI: below it the designs cannot be
/// verified in double precision (an SI design at 1e-6 fails its own check).
inline constexpr double kMinVtol = 1e-5;
/// Largest ratio of the highest to the lowest frequency one SI design covers.
inline constexpr double kMaxSiBandRatio = 1e3;
/// Most impulses of a multi-mode design (the product of the per-mode counts, or on a grid the
/// samples it spans, whichever is smaller): 6 modes of zvd, 10 of zv.
inline constexpr std::size_t kMaxDesignImpulses = 1024;

/// The shaper designs settle knows, by their CLI names.
enum class ShaperKind { zv, zvd, zvdd, zvddd, mzv, ei, ei2, ei3, si };

/// All kinds, in the order the CLI lists them.
inline constexpr ShaperKind kAllShaperKinds[] = {
    ShaperKind::zv, ShaperKind::zvd, ShaperKind::zvdd, ShaperKind::zvddd, ShaperKind::mzv,
    ShaperKind::ei, ShaperKind::ei2, ShaperKind::ei3,  ShaperKind::si};

/// The CLI name of a kind ("zv", "ei2", …).
std::string_view to_string(ShaperKind kind);

/// Parses a CLI name; throws InvalidArgument listing the known names otherwise.
ShaperKind parse_shaper_kind(std::string_view name);

/// ZV (Singer & Seering 1990; the paper's eq. 28): A = [1, K]/(1+K), t = [0, T_d/2],
/// K = exp(−ζπ/√(1−ζ²)). V(f_n) = 0. Duration half a damped period.
Shaper zv(const Mode& mode, double sample_rate_hz = 0.0);

/// ZVD (the paper's eq. 31): A = [1, 2K, K²]/(1+K)², t = [0, 1, 2]·T_d/2. V = dV/dω = 0 at f_n.
Shaper zvd(const Mode& mode, double sample_rate_hz = 0.0);

/// ZV with `derivative_order` derivative constraints (0 = ZV, 1 = ZVD, 2 = ZVDD, …, ≤ 16):
/// binomial weights C(n, i) K^i / (1+K)^n at i·T_d/2, n = derivative_order + 1.
Shaper zv_family(const Mode& mode, int derivative_order, double sample_rate_hz = 0.0);

/// MZV as Klipper defines it: K' = exp(−0.75ζπ/√(1−ζ²)), A ∝ [1 − 1/√2, (√2 − 1)K', (1 − 1/√2)K'²]
/// at [0, 0.375, 0.75]·T_d. V(f_n) = 0 with 0.75 T_d duration.
Shaper mzv(const Mode& mode, double sample_rate_hz = 0.0);

/// Extra-insensitive shapers with `humps` humps (1 = EI, 2 = two-hump EI, 3 = three-hump EI),
/// exact for any damping ratio ζ ∈ [0, 0.3] (larger ζ is accepted while the solve converges)
/// and vtol ∈ (0, 1) up to the family's limit: the defining constraints (ΣA = 1, zero vibration
/// at humps + 1 frequencies, each hump equal to vtol with zero slope, the middle feature at f_n)
/// are solved by Newton's method, seeded by the published curve fits (Singhose 1997) and
/// continued in ζ from the undamped closed forms. Throws NoResult if the solve does not converge.
/// With a sample rate the continuous shaper is discretised (see discretize()); when that grid
/// shaper's V exceeds vtol·1.01 anywhere in the continuous design's insensitivity band (cut
/// just below the Nyquist frequency), which happens below ~40 samples per period (checked
/// below 50; measured overshoot 41 % at 6, 3.8 % at 20, 0.6 % at 50 samples per period),
/// the result is instead si() over that band on the grid, keeping the name ("ei", "ei2",
/// "ei3") and the mode: the band holds, but ei2's exact zero at f_n is then not kept.
Shaper ei_family(const Mode& mode, int humps, double vtol = 0.05, double sample_rate_hz = 0.0);

/// One-hump EI; see ei_family().
Shaper ei(const Mode& mode, double vtol = 0.05, double sample_rate_hz = 0.0);
/// Two-hump EI; see ei_family().
Shaper ei2(const Mode& mode, double vtol = 0.05, double sample_rate_hz = 0.0);
/// Three-hump EI; see ei_family().
Shaper ei3(const Mode& mode, double vtol = 0.05, double sample_rate_hz = 0.0);

/// Singhose's (1997) published curve fit of the damped one-hump EI, kept as a baseline: its
/// hump overshoots vtol as ζ grows (5.07 % at ζ = 0.1 for V = 5 %), which ei() does not.
Shaper ei_curve_fit(const Mode& mode, double vtol = 0.05);

/// One frequency band the SI shaper must cover, with the range of damping ratios it must hold
/// for. low_hz < high_hz; 0 ≤ damping_low ≤ damping_high < 1.
struct SiBand {
  /// Lowest frequency of the band [Hz], > 0.
  double low_hz = 0.0;
  /// Highest frequency of the band [Hz], > low_hz (below the Nyquist frequency on a grid).
  double high_hz = 0.0;
  /// Lowest damping ratio to hold for, in [0, 1).
  double damping_low = 0.0;
  /// Highest damping ratio to hold for, in [damping_low, 1).
  double damping_high = 0.0;

  /// A C++ expression reproducing this value, e.g. `SiBand{8, 12, 0.01, 0.05}`.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const SiBand&, const SiBand&) = default;
};

/// Specified-insensitivity design: the shortest shaper with non-negative amplitudes whose
/// residual V stays ≤ vtol for every frequency and damping of every band.
struct SiSpec {
  /// The bands to cover at once (one per mode for a multi-mode design), at least one.
  std::vector<SiBand> bands;
  /// Tolerated residual vibration, in (0, 1).
  double vtol = 0.05;
  /// Command rate [Hz]; 0 designs in continuous time.
  double sample_rate_hz = 0.0;

  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const SiSpec&, const SiSpec&) = default;
};

/// The shortest shaper meeting `spec` (see SiSpec); among the shortest, the one with the
/// smallest worst-case V. On a sample grid the impulses are the rate's samples and the length
/// is the fewest samples for which the linear program (cutting planes on |P| ≤ vtol, our own
/// dense dual simplex) is feasible; in continuous time the impulses lie on 60 intervals of a
/// length that is itself searched to 1e-4 relative. The result keeps V ≤ vtol·(1 + 1e-6) over
/// every band and damping range (checked with residual_vibration() before it is returned); its
/// modes are the bands' centres at their mid damping. Throws InvalidArgument on a bad spec
/// (no band, low ≥ high, non-finite or ≤ 0 frequencies, damping outside [0, 1) or reversed,
/// vtol outside (0, 1), a band at or above the rate's Nyquist frequency) and NoResult when no
/// shaper within 20 periods of the lowest band frequency (4096 samples on a grid) meets it.
Shaper si(const SiSpec& spec);

/// Most samples a shaper on a command grid may span (the streaming filter's largest delay).
inline constexpr double kMaxShaperSamples = 1e7;

/// Puts a continuous shaper designed for `mode` on the grid of `sample_rate_hz`: each impulse
/// is split between its two neighbouring samples so that its vibration vector at the mode is
/// preserved; the result is renormalised to ΣA = 1, so V(mode) = 0 stays exactly 0. Throws
/// InvalidArgument when the shaper spans more than kMaxShaperSamples samples.
Shaper discretize(const Shaper& shaper, const Mode& mode, double sample_rate_hz);

/// Everything `settle design` takes: the kind, the modes, and the options.
struct DesignRequest {
  ShaperKind kind = ShaperKind::zv;
  /// Design modes; several modes give the convolution of one shaper per mode (for SI, one
  /// design covering a band around every mode at once).
  std::vector<Mode> modes;
  /// Tolerance of the EI family and SI, in (0, 1).
  double vtol = 0.05;
  /// SI only: the frequency band [Hz] to cover; when absent, f_n ± si_band_fraction of each mode.
  std::optional<Range> band_hz;
  /// SI only: half-width of the default band around each mode, as a fraction of f_n.
  double si_band_fraction = 0.2;
  /// SI only: the damping ratios to cover; when absent, each mode's own ζ.
  std::optional<Range> damping_range;
  /// Command rate [Hz]; 0 = continuous time.
  double sample_rate_hz = 0.0;
  friend bool operator==(const DesignRequest&, const DesignRequest&) = default;
};

/// Designs the shaper a request describes (the one entry point the CLI and Python use). Throws
/// InvalidArgument for an invalid request (see the kinds' functions above); when no shaper
/// meets a valid one (an infeasible or too costly SI specification, an EI solve that does not
/// converge) the Outcome is empty and says why.
Outcome<Shaper> try_design(const DesignRequest& request);

/// try_design(), for callers to whom "no shaper" is an error: the shaper, or NoResult.
Shaper design(const DesignRequest& request);

}  // namespace settle
