// Stage 8 of an identification (identify_detail.hpp): the estimators run on the window's
// samples and pruned to what is significant, the peak methods one line at a time, the lines
// the first fit missed, and the passes that move the window's start and end; the fit's
// statistics.

#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>
#include <numbers>

#include "identify_detail.hpp"
#include "settle/error.hpp"

namespace settle::detail {

namespace {

constexpr double kPi = std::numbers::pi;

// Two components belong to one resonance when their poles λ = −σ + iω are closer than the
// narrower line's half-power width (σ in ω) on either side, or than half the Rayleigh
// resolution π/T. A measured mode whose frequency and damping drift with amplitude (every
// real structure's does) is otherwise fitted as a cluster of close components; one mode per
// resonance, with the parameters that explain the decay best, is what a shaper needs.
// Comparing poles, not frequencies alone, keeps a short transient (σ a hundred times larger)
// at the same frequency apart from the mode.
bool same_resonance(const Component& a, const Component& b, double duration) {
  return std::hypot(a.omega - b.omega, a.sigma - b.sigma) <
         2.0 * std::max(std::min(a.sigma, b.sigma), 0.0) + kPi / duration;
}

// At most this many components enter the nonlinear fit.
constexpr std::size_t kMaxComponents = 10;

// The strongest component of every resonance, at most kMaxComponents: those in the band
// [lo, hi] Hz first (they are what is asked for), then the others (what they must be told
// apart from), strongest first within each group.
std::vector<Component> one_per_resonance(const Samples& s, const std::vector<Component>& comps,
                                         double lo_hz, double hi_hz) {
  const double duration = s.tau.back() - s.tau.front();
  struct Ranked {
    bool in_band;
    double energy;
    Component c;
  };
  std::vector<Ranked> ranked;
  for (const Component& c : comps) {
    const double f = natural_hz(c);
    ranked.push_back({f >= lo_hz && f <= hi_hz, component_energy(s, c), c});
  }
  std::sort(ranked.begin(), ranked.end(), [](const Ranked& a, const Ranked& b) {
    return a.in_band != b.in_band ? a.in_band : a.energy > b.energy;
  });
  std::vector<Component> keep;
  for (const Ranked& r : ranked) {
    if (keep.size() >= kMaxComponents) break;
    if (std::none_of(keep.begin(), keep.end(),
                     [&](const Component& k) { return same_resonance(k, r.c, duration); }))
      keep.push_back(r.c);
  }
  return keep;
}

// The fit stage shared by auto, nls and matrix-pencil: fit, then drop components that are
// not significant (energy below `threshold` times the noise variance), are unphysical
// (frequency outside (0, Nyquist), growing fast) or duplicated, and refit until none is.
ModelFit fit_and_prune(const Samples& s, std::vector<Component> comps, double offset,
                       bool nonlinear, double threshold, double noise_floor_var) {
  ModelFit fit;
  const double duration = s.tau.back() - s.tau.front();
  const double nyquist = kPi * s.rate_hz;
  // Iterations per nonlinear pass: a pass that ends with components pruned is restarted
  // without them, so spending the full budget on it would be wasted.
  constexpr std::size_t kPassIterations = 30, kTotalIterations = 120;
  std::size_t spent = 0;
  bool linear_done = false;
  for (int pass = 0; pass < 40; ++pass) {
    // A component must leave degrees of freedom: at most (N − 1) / 6 of them.
    while (!comps.empty() && 1 + 6 * comps.size() > s.size()) comps.pop_back();
    if (comps.empty()) {
      double mean = 0.0;
      for (double v : s.y) mean += v;
      mean /= static_cast<double>(s.size());
      fit = {};
      fit.offset = mean;
      for (double v : s.y) fit.rss += (v - mean) * (v - mean);
      fit.noise_var =
          std::max(fit.rss / std::max(1.0, static_cast<double>(s.size()) - 1.0), noise_floor_var);
      return fit;
    }
    // The first pass is linear (amplitudes at the seeds' poles): it prunes the seeds that are
    // noise before any nonlinear iteration is spent on them.
    if (nonlinear && linear_done) {
      fit = nonlinear_fit(s, comps, offset, kPassIterations);
      spent += fit.iterations;
    } else {
      fit = {};
      fit.components = comps;
      if (!solve_amplitudes(s, fit.components, fit.offset, fit.rss)) {
        comps.pop_back();
        continue;
      }
      const double dof = static_cast<double>(s.size()) - static_cast<double>(1 + 4 * comps.size());
      fit.noise_var = fit.rss / std::max(1.0, dof);
    }
    fit.noise_var = std::max(fit.noise_var, noise_floor_var);
    // Strongest first, so that of two components of one resonance (often a pair cancelling
    // each other) the weaker one goes.
    std::vector<std::pair<double, Component>> ranked;
    for (const Component& c : fit.components) ranked.emplace_back(component_energy(s, c), c);
    std::sort(ranked.begin(), ranked.end(),
              [](const auto& a, const auto& b) { return a.first > b.first; });
    std::vector<Component> keep;
    for (const auto& [energy, c] : ranked) {
      const bool physical = std::isfinite(c.sigma) && std::isfinite(c.omega) &&
                            std::isfinite(c.a) && std::isfinite(c.b) && c.omega > 0.0 &&
                            c.omega < 0.98 * nyquist && c.sigma * duration > -3.0;
      if (!physical || !(energy >= threshold * fit.noise_var)) continue;
      if (std::none_of(keep.begin(), keep.end(), [&, &cc = c](const Component& k) {
            return same_resonance(k, cc, duration);
          }))
        keep.push_back(c);
    }
    const bool pruned = keep.size() != fit.components.size();
    const bool was_linear = !nonlinear || !linear_done;
    linear_done = true;
    if (!pruned && !nonlinear) break;
    if (!pruned && !was_linear && (fit.converged || spent >= kTotalIterations)) break;
    comps = pruned ? keep : fit.components;
    offset = fit.offset;
  }
  return fit;
}

// Amplitudes of the seeds by linear least squares, then one seed per resonance. When the
// seeds are too many for the samples or degenerate, the amplitudes come from each seed alone.
void seed_amplitudes(const Samples& s, std::vector<Component>& seeds, double& offset, double lo_hz,
                     double hi_hz) {
  double rss = 0.0;
  if (!solve_amplitudes(s, seeds, offset, rss)) {
    for (Component& c : seeds) {
      std::vector<Component> one{c};
      double o = 0.0;
      if (solve_amplitudes(s, one, o, rss)) c = one.front();
    }
    double mean = 0.0;
    for (double v : s.y) mean += v;
    offset = mean / static_cast<double>(s.size());
  }
  seeds = one_per_resonance(s, seeds, lo_hz, hi_hz);
}

// The peak methods read one oscillation at a time. Each spectral peak of the window (the most
// important by displacement first) is isolated by a linear-phase band-pass whose cut-offs lie
// halfway to the neighbouring peaks (50 dB stopbands, transitions 60 % of the nearer gap): an
// FIR maps e^{λt} to H(λ) e^{λt} exactly once its support lies inside the decay, so the
// isolated oscillation keeps the mode's frequency and damping, and its amplitude is H(λ)
// times the mode's. A mode whose neighbour is too close for such a filter to fit in half the
// window cannot be read by its peaks; the reason goes to `note`. The components come back in
// the frame of `grid`, with a block-diagonal covariance (offset first).
ModelFit peak_method_modes(const Samples& grid, IdentifyMethod method, std::size_t wanted,
                           double fmin_hz, double fmax_hz, double threshold, double noise_floor_var,
                           std::string& note, std::vector<double>& tried_hz) {
  ModelFit out;
  const double duration = grid.tau.back() - grid.tau.front();
  const auto peaks = spectral_peaks(grid.y, grid.rate_hz, 1.5 / duration, 0.45 * grid.rate_hz);
  std::vector<SpectralPeak> candidates;
  for (const auto& p : peaks)
    if (p.frequency_hz >= fmin_hz && p.frequency_hz <= fmax_hz && p.relative_amplitude >= 0.03)
      candidates.push_back(p);
  std::sort(candidates.begin(), candidates.end(), [](const auto& a, const auto& b) {
    return displacement_of(a.relative_amplitude, a.frequency_hz) >
           displacement_of(b.relative_amplitude, b.frequency_hz);
  });
  const std::size_t count = std::min<std::size_t>(candidates.size(), wanted > 0 ? wanted : 8);
  const double noise = periodogram_noise_std(grid.y);
  std::vector<Eigen::Matrix4d> blocks;
  for (std::size_t i = 0; i < count; ++i) {
    const double f = candidates[i].frequency_hz;
    const double own = std::max(candidates[i].width_hz, 1.0 / duration);
    double found_below = 0.0, found_above = 0.0;
    for (const auto& p : peaks) {
      if (p.relative_amplitude < 0.01 || std::abs(p.frequency_hz - f) <= own) continue;
      if (p.frequency_hz < f) found_below = std::max(found_below, p.frequency_hz);
      if (p.frequency_hz > f && (found_above == 0.0 || p.frequency_hz < found_above))
        found_above = p.frequency_hz;
    }
    // Where the window is long enough, the band also stops short of the harmonics (2f: a real
    // structure's decay is not a pure sinusoid, and a harmonic 30 dB down, invisible next to
    // a stronger mode, still flattens the peaks) and of f/2.
    double below = 0.0, above = 0.0, gap = 0.0, attenuation = 50.0;
    Decimator bp;
    for (const bool harmonics : {true, false}) {
      below = harmonics ? std::max(found_below, 0.5 * f) : found_below;
      above =
          harmonics ? (found_above > 0.0 ? std::min(found_above, 2.0 * f) : 2.0 * f) : found_above;
      gap = std::numeric_limits<double>::infinity();
      if (below > 0.0) gap = std::min(gap, f - below);
      if (above > 0.0) gap = std::min(gap, above - f);
      bp = std::isfinite(gap)
               ? design_bandpass(grid.rate_hz, below > 0.0 ? 0.5 * (below + f) : 0.0,
                                 above > 0.0 ? 0.5 * (f + above) : 0.0, 0.6 * gap, attenuation)
               : design_bandpass(grid.rate_hz, 0.0, 0.0, 1.0);
      if (!harmonics || 4 * bp.taps.size() <= grid.size()) break;
      // Without the harmonics, a 40 dB stopband: a neighbour within 10 dB of the mode leaks
      // at −50 dB, far below what moves a peak, and the filter is a quarter shorter.
      bp = design_bandpass(grid.rate_hz, 0.0, 0.0, 1.0);
      attenuation = 40.0;
    }
    if (2 * bp.taps.size() > grid.size()) {
      const double neighbour =
          (above == 0.0 || (below > 0.0 && f - below < above - f)) ? below : above;
      note += std::string(note.empty() ? "" : "; ") + "the peaks of the mode near " +
              format_number(f) + " Hz cannot be read apart from its neighbour at " +
              format_number(neighbour) + " Hz in a window of " + format_number(duration) +
              " s (separating them needs " +
              format_number(2.0 * static_cast<double>(bp.taps.size()) / grid.rate_hz) +
              " s); the model-based methods (auto, nls) resolve it";
      continue;
    }
    // The isolated oscillation is band-limited below the upper cut-off: kept at about 16
    // samples per cycle (a peak's parabola through three samples of a heavily oversampled
    // cycle would follow the noise, not the peak).
    std::size_t stride = 1;
    if (above > 0.0) {
      const double top = 0.5 * (f + above) + 0.3 * gap;
      stride = static_cast<std::size_t>(std::max(
          1.0, std::floor(std::min(grid.rate_hz / (16.0 * f), grid.rate_hz / (2.0 * top)))));
    }
    Samples iso;
    iso.rate_hz = grid.rate_hz / static_cast<double>(stride);
    for (std::size_t j = 0; j + bp.taps.size() <= grid.size(); j += stride) {
      double v = 0.0;
      for (std::size_t m = 0; m < bp.taps.size(); ++m) v += bp.taps[m] * grid.y[j + m];
      iso.y.push_back(v);
      iso.tau.push_back(grid.tau[j + bp.delay()]);
    }
    const double iso_noise = noise * std::sqrt(bp.tap_energy());
    ModelFit f1 = method == IdentifyMethod::log_decrement ? log_decrement(iso, iso_noise)
                                                          : two_peak(iso, iso_noise);
    if (f1.components.empty()) {
      note += std::string(note.empty() ? "" : "; ") + "the oscillation near " + format_number(f) +
              " Hz has too few clean peaks above the noise for the " +
              std::string(to_string(method)) + " method";
      continue;
    }
    Component c = f1.components.front();
    if (std::abs(c.omega / (2.0 * kPi) - f) > std::max(0.1 * f, 3.0 * own)) {
      note += std::string(note.empty() ? "" : "; ") + "the peaks near " + format_number(f) +
              " Hz do not follow one oscillation (they read " +
              format_number(c.omega / (2.0 * kPi)) + " Hz)";
      continue;
    }
    const std::complex<double> g = bp.gain({-c.sigma, c.omega});
    const std::complex<double> amp = std::complex<double>(c.a, -c.b) / g;
    c.a = amp.real();
    c.b = -amp.imag();
    if (!(component_energy(grid, c) >= threshold * std::max(noise * noise, noise_floor_var))) {
      tried_hz.push_back(f);  // read, but not significant
      continue;
    }
    tried_hz.push_back(-f);  // read: checked against what is reported
    Eigen::Matrix4d b = f1.covariance.size() ? Eigen::Matrix4d(f1.covariance.block<4, 4>(1, 1))
                                             : Eigen::Matrix4d::Zero();
    b.block<2, 2>(2, 2) /= std::norm(g);
    b.block<2, 2>(0, 2) /= std::abs(g);
    b.block<2, 2>(2, 0) /= std::abs(g);
    out.components.push_back(c);
    blocks.push_back(b);
  }
  if (out.components.empty()) return out;
  // The offset: what the chosen oscillations leave on average.
  const std::vector<double> r = residuals(grid, 0.0, out.components);
  double mean = 0.0, rss = 0.0;
  for (double v : r) mean += v;
  mean /= static_cast<double>(r.size());
  for (double v : r) rss += (v - mean) * (v - mean);
  out.offset = mean;
  out.rss = rss;
  out.noise_var = std::max(rss / std::max(1.0, static_cast<double>(r.size()) - 1.0 -
                                                   4.0 * static_cast<double>(blocks.size())),
                           noise_floor_var);
  const auto k = static_cast<Eigen::Index>(blocks.size());
  out.covariance = Eigen::MatrixXd::Zero(1 + 4 * k, 1 + 4 * k);
  out.covariance(0, 0) = out.noise_var / static_cast<double>(r.size());
  for (Eigen::Index i = 0; i < k; ++i)
    out.covariance.block<4, 4>(1 + 4 * i, 1 + 4 * i) = blocks[static_cast<std::size_t>(i)];
  out.order = 2 * blocks.size();
  return out;
}

}  // namespace

bool is_model_based(IdentifyMethod method) {
  return method == IdentifyMethod::automatic || method == IdentifyMethod::nls ||
         method == IdentifyMethod::matrix_pencil;
}

double significance_threshold(std::size_t samples) {
  return 2.0 * std::log(static_cast<double>(samples)) + 20.0;
}

double natural_hz(const Component& c) {
  return std::hypot(c.sigma, c.omega) / (2.0 * kPi);
}

void estimate_pass(const FitSamples& s, const Band& band, const IdentifyOptions& options, int pass,
                   double threshold, double record_s, Estimate& e) {
  const Samples& grid = s.grid;
  const Samples& fitted = s.fitted;
  const double fmin = band.low_hz, f_report_hi = band.report_high_hz;
  const double noise_floor_var = s.noise_floor_var;
  ModelFit& fit = e.fit;
  std::vector<Component> seeds;
  switch (options.method) {
    case IdentifyMethod::automatic:
    case IdentifyMethod::matrix_pencil:
      if (pass == 0 || options.method == IdentifyMethod::matrix_pencil) {
        // Seeding the nonlinear fit needs no more than a pencil of 64 (the eigenproblem
        // grows as L³); the Matrix Pencil on its own keeps Hua and Sarkar's N/3.
        seeds = matrix_pencil(grid.y, grid.rate_hz, 2 * options.modes, e.order,
                              options.method == IdentifyMethod::automatic ? 64 : 160);
        if (seeds.empty() && options.method == IdentifyMethod::automatic) {
          seeds = periodogram_seeds(grid.y, grid.rate_hz, std::max<std::size_t>(options.modes, 8),
                                    0.0, 0.5 * grid.rate_hz);
        }
        seed_amplitudes(fitted, seeds, fit.offset, fmin, f_report_hi);
      } else {
        seeds = fit.components;
      }
      fit = fit_and_prune(fitted, seeds, fit.offset, options.method == IdentifyMethod::automatic,
                          threshold, noise_floor_var);
      break;
    case IdentifyMethod::nls:
      if (pass == 0) {
        seeds = periodogram_seeds(grid.y, grid.rate_hz, std::max<std::size_t>(options.modes, 8),
                                  1.5 / record_s, 0.5 * grid.rate_hz);
        e.order = 2 * seeds.size();
        seed_amplitudes(fitted, seeds, fit.offset, fmin, f_report_hi);
      } else {
        seeds = fit.components;
      }
      fit = fit_and_prune(fitted, seeds, fit.offset, true, threshold, noise_floor_var);
      break;
    case IdentifyMethod::log_decrement:
    case IdentifyMethod::two_peak:
      fit = peak_method_modes(grid, options.method, options.modes, fmin, f_report_hi, threshold,
                              noise_floor_var, e.peak_note, e.peak_candidates);
      e.order = fit.order;
      break;
  }
}

void add_missed_lines(const FitSamples& s, IdentifyMethod method, double threshold, double record_s,
                      ModelFit& fit) {
  const Samples& grid = s.grid;
  const Samples& fitted = s.fitted;
  const double noise_floor_var = s.noise_floor_var;
  const std::vector<double> r = residuals(grid, fit.offset, fit.components);
  std::vector<Component> more =
      periodogram_seeds(r, grid.rate_hz, 4, 1.5 / record_s, 0.5 * grid.rate_hz);
  const double duration = grid.tau.back() - grid.tau.front();
  // Not next to a fitted line: what a mode drifting with its amplitude leaves there is
  // the drift (a narrow-band residue), which a second component would split the mode by.
  std::erase_if(more, [&](const Component& c) {
    return std::any_of(fit.components.begin(), fit.components.end(), [&](const Component& k) {
      return std::abs(k.omega - c.omega) < std::max(0.05 * k.omega, kPi / duration);
    });
  });
  if (more.empty()) return;
  std::vector<Component> all = fit.components;
  double offset = fit.offset, rss = 0.0;
  all.insert(all.end(), more.begin(), more.end());
  if (!solve_amplitudes(fitted, all, offset, rss)) return;
  ModelFit refit = fit_and_prune(fitted, all, offset, method != IdentifyMethod::matrix_pencil,
                                 threshold, noise_floor_var);
  // Kept only if it adds lines apart from the others: a refit that splits a fitted
  // mode into two within 5 % of each other has fitted its drift, not a new mode.
  bool split = false;
  for (std::size_t i = 0; i < refit.components.size(); ++i)
    for (std::size_t j = 0; j < i; ++j)
      split = split || std::abs(refit.components[i].omega - refit.components[j].omega) <
                           0.05 * std::max(refit.components[i].omega, refit.components[j].omega);
  if (!split && refit.components.size() > fit.components.size() && refit.rss < fit.rss) fit = refit;
}

bool estimate(const TimeAxis& t, std::span<const double> x, UniformRecord& record, const Band& band,
              const IdentifyOptions& options, double quantum, FitSamples& s, Estimate& e) {
  const Decimator& dec = band.decimator;
  const double rate = record.rate;
  const double record_s = record.stretch_s();
  const bool peak_method = !is_model_based(options.method);
  ModelFit& fit = e.fit;
  bool extended = false, trimmed = false;
  for (int pass = 0; pass < 5; ++pass) {
    if (s.fitted.size() < 12) return false;
    const double threshold = significance_threshold(s.fitted.size());
    estimate_pass(s, band, options, pass, threshold, record_s, e);
    if (pass == 0 && options.method != IdentifyMethod::matrix_pencil && !peak_method &&
        !fit.components.empty())
      add_missed_lines(s, options.method, threshold, record_s, fit);
    e.floor_std = std::max(periodogram_noise_std(residuals(s.grid, fit.offset, fit.components)),
                           std::sqrt(s.noise_floor_var));
    if (fit.components.empty()) break;
    if (peak_method) {
      // The peaks follow what is left of a motion at the start as readily as the mode: the
      // same trim of the start as for the model-based methods (trim_front).
      if (!options.start_s && !trimmed && s.fitted.uniform) {
        trimmed = true;
        const std::size_t ahead = trim_front(s.fitted, fit, dec.factor, dec.noise_correction());
        if (ahead > 0 && s.skip + ahead + 64 < record.size) {
          s = fit_samples(t, x, record, dec, s.skip + ahead, quantum);
          continue;
        }
      }
      break;
    }
    // The start found from the envelope may lie inside what is left of the motion (a servo
    // settling onto its target): move it past the periods the model does not explain. Or it
    // may lie after the decay's true start (a beat, the conservative end of a motion): extend
    // it back while the model explains the samples.
    if (!options.start_s && !trimmed && s.fitted.uniform) {
      trimmed = true;
      const std::size_t ahead = trim_front(s.fitted, fit, dec.factor, dec.noise_correction());
      if (ahead > 0 && s.skip + ahead + 64 < record.size) {
        record.earliest = s.skip + ahead;
        e.transient = true;
        fit.components = shifted(fit.components, -static_cast<double>(ahead) / rate);
        s = fit_samples(t, x, record, dec, s.skip + ahead, quantum);
        continue;
      }
    }
    if (!options.start_s && !extended && s.fitted.uniform) {
      extended = true;
      const std::size_t back = extend_back(record.samples(), s.skip, record.earliest, dec,
                                           record.offset, fit, rate, dec.noise_correction());
      if (back > 0) {
        fit.components = shifted(fit.components, static_cast<double>(back) / rate);
        s = fit_samples(t, x, record, dec, s.skip - back, quantum);
        continue;
      }
    }
    if (!end_window(s, fit, e.floor_std, options.noise_floor_ratio, t, dec, rate)) break;
  }
  return true;
}

void fit_statistics(const TimeAxis& t, const UniformRecord& record, const FitSamples& s,
                    const Decimator& dec, IdentifyMethod method, Estimate& e,
                    IdentifyResult& result) {
  ModelFit& fit = e.fit;
  const Samples& fitted = s.fitted;
  result.model_order = e.order;
  result.iterations =
      method == IdentifyMethod::automatic || method == IdentifyMethod::nls ? fit.iterations : 0;
  result.converged = fit.converged;
  result.fit_samples = fitted.size();
  result.segment = {s.t0, t[s.end - 1], s.start, s.end};
  result.offset = record.offset + fit.offset;
  if (fit.covariance.size() == 0 && !fit.components.empty())
    fit.covariance = model_covariance(fitted, fit.offset, fit.components, fit.noise_var);
  result.noise_std = std::sqrt(fit.noise_var / dec.tap_energy());
  result.misfit = e.floor_std > 0.0 ? std::sqrt(fit.noise_var) / e.floor_std : 1.0;
  double tss = 0.0, mean = 0.0;
  for (double v : fitted.y) mean += v;
  mean /= static_cast<double>(fitted.size());
  for (double v : fitted.y) tss += (v - mean) * (v - mean);
  result.r_squared = tss > 0.0 ? std::clamp(1.0 - fit.rss / tss, 0.0, 1.0) : 0.0;
}

}  // namespace settle::detail
