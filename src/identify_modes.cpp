// Stage 9 of an identification (identify_detail.hpp), from the fitted components to the
// reported modes: their parameters with standard deviations (delta method), the spread of the
// modes over the window beyond the noise, which components are decaying modes, one mode per
// resonance, their importance; and the Cramér–Rao bound those standard deviations are measured
// against.

#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>
#include <numbers>

#include "identify_detail.hpp"
#include "settle/error.hpp"

namespace settle {

namespace {

constexpr double kPi = std::numbers::pi;

}  // namespace

namespace detail {

namespace {

// A component, its 4 × 4 covariance block (σ, ω, a, b) and the complex filter gain at its
// pole, as an IdentifiedMode (amplitude and phase referred back to the unfiltered signal).
IdentifiedMode to_mode(const Component& c, const Eigen::Matrix4d& cov, std::complex<double> gain,
                       double noise_std) {
  IdentifiedMode m;
  const double wn = std::hypot(c.sigma, c.omega);
  m.frequency_hz = wn / (2.0 * kPi);
  m.damping_ratio = c.sigma / wn;
  const std::complex<double> fitted(c.a, -c.b);
  const std::complex<double> amp = fitted / gain;
  m.amplitude = std::abs(amp);
  m.phase_rad = std::arg(amp);
  // Delta method: var(g(θ)) = ∇gᵀ Σ ∇g over the (σ, ω) or (a, b) pair the quantity depends
  // on (an infinite variance elsewhere in Σ must not turn into 0 · ∞).
  const auto spread = [&](int i, double gi, int j, double gj) {
    const double v = gi * gi * cov(i, i) + 2.0 * gi * gj * cov(i, j) + gj * gj * cov(j, j);
    return std::isnan(v) ? std::numeric_limits<double>::infinity() : std::sqrt(std::max(0.0, v));
  };
  const double af = std::max(std::abs(fitted), 1e-300);
  m.frequency_std_hz = spread(0, c.sigma / wn / (2.0 * kPi), 1, c.omega / wn / (2.0 * kPi));
  m.damping_std =
      spread(0, c.omega * c.omega / (wn * wn * wn), 1, -c.sigma * c.omega / (wn * wn * wn));
  m.amplitude_std = spread(2, c.a / af / std::abs(gain), 3, c.b / af / std::abs(gain));
  m.snr_db = noise_std > 0.0
                 ? 10.0 * std::log10(m.amplitude * m.amplitude / (2.0 * noise_std * noise_std))
                 : std::numeric_limits<double>::infinity();
  return m;
}

Eigen::Matrix4d block_of(const Eigen::MatrixXd& cov, std::size_t k) {
  if (cov.size() == 0) return Eigen::Matrix4d::Constant(std::numeric_limits<double>::infinity());
  return cov.block<4, 4>(1 + 4 * static_cast<Eigen::Index>(k),
                         1 + 4 * static_cast<Eigen::Index>(k));
}

// ---- uncertainty beyond the noise -----------------------------------------------------------

// Whether a line (angular frequency ω, decay rate σ, energy e) belongs to a stronger one of
// one resonance in what is reported: within the wider line's half-power width plus the
// Rayleigh resolution π/T, or within 5 % in frequency while carrying under a tenth of its
// energy. A drifting real mode is fitted as a cluster of such components (kept in the fit,
// where they explain the decay); to a shaper they are one mode.
bool part_of(double omega, double sigma, double energy, double strong_omega, double strong_sigma,
             double strong_energy, double window_s) {
  const double d = std::abs(omega - strong_omega);
  return d < std::max(sigma, strong_sigma) + kPi / window_s ||
         (d < 0.05 * strong_omega && energy < 0.1 * strong_energy);
}

// Frequency [Hz] and damping ratio of a component with their standard deviations from a 4 × 4
// covariance block over (σ, ω, a, b) (delta method, as to_mode()).
struct PoleEstimate {
  double frequency_hz = 0.0, frequency_std_hz = 0.0, damping = 0.0, damping_std = 0.0;
};
PoleEstimate pole_estimate(const Component& c, const Eigen::Matrix4d& cov) {
  PoleEstimate p;
  const double wn = std::hypot(c.sigma, c.omega);
  p.frequency_hz = wn / (2.0 * kPi);
  p.damping = c.sigma / wn;
  const auto spread = [&](double gs, double gw) {
    const double v = gs * gs * cov(0, 0) + 2.0 * gs * gw * cov(0, 1) + gw * gw * cov(1, 1);
    return std::isfinite(v) ? std::sqrt(std::max(0.0, v)) : std::numeric_limits<double>::infinity();
  };
  p.frequency_std_hz = spread(c.sigma / wn / (2.0 * kPi), c.omega / wn / (2.0 * kPi));
  p.damping_std = spread(c.omega * c.omega / (wn * wn * wn), -c.sigma * c.omega / (wn * wn * wn));
  return p;
}

// Variance of a mode's frequency [Hz²] and damping ratio that the noise does not explain.
struct Drift {
  double frequency_var = 0.0;
  double damping_var = 0.0;
};

// Variance of estimates `x` (with noise variances `v`) about the reported value `x0` beyond
// what their noise explains: 0 unless the scatter's χ² about their weighted mean exceeds its
// 0.01 % point. Beyond it, the mean square distance of the parts from the reported value
// less their noise: how far the mode over the window lies from what is reported. (The
// precision-weighted between-part variance of DerSimonian & Laird 1986, Controlled Clinical
// Trials 7:177, follows the most precise parts and, with four parts of very unequal precision,
// underestimates a drift several-fold; it is the floor.)
double excess_variance(const std::vector<double>& x, const std::vector<double>& v, double x0) {
  if (x.size() < 2) return 0.0;
  // χ² of the scatter about the weighted mean.
  const auto scatter = [&] {
    double sw = 0.0, swx = 0.0;
    for (std::size_t i = 0; i < x.size(); ++i) {
      sw += 1.0 / v[i];
      swx += x[i] / v[i];
    }
    double q = 0.0;
    for (std::size_t i = 0; i < x.size(); ++i) q += (x[i] - swx / sw) * (x[i] - swx / sw) / v[i];
    return q;
  };
  // χ² 0.01 % points for 1 … 3 degrees of freedom (the approximation is poor below 2): a
  // strict test, so that a constant mode is inflated in one record in several thousand, while
  // the drift of a real structure exceeds it by orders of magnitude.
  const auto critical = [](double dof) {
    return dof < 1.5 ? 15.14 : (dof < 2.5 ? 18.42 : chi2_quantile(dof, 3.72));
  };
  const double q = scatter(), dof = static_cast<double>(x.size() - 1);
  if (q <= critical(dof)) return 0.0;
  double sw = 0.0, sw2 = 0.0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    sw += 1.0 / v[i];
    sw2 += 1.0 / (v[i] * v[i]);
  }
  double ms = 0.0, vm = 0.0;
  for (std::size_t i = 0; i < x.size(); ++i) {
    ms += (x[i] - x0) * (x[i] - x0);
    vm += v[i];
  }
  ms /= static_cast<double>(x.size());
  vm /= static_cast<double>(x.size());
  return std::max(ms - vm, (q - dof) / (sw - sw2 / sw));
}

// Adds to each component's variance the squared change of its frequency and damping in
// another fit of it (`other`, component by component; one that moved by more than 10 % is a
// different line and adds nothing).
void add_differences(std::vector<Drift>& drift, const std::vector<Component>& fit,
                     const std::vector<Component>& other) {
  for (std::size_t k = 0; k < fit.size() && k < other.size() && k < drift.size(); ++k) {
    const PoleEstimate a = pole_estimate(fit[k], Eigen::Matrix4d::Zero());
    const PoleEstimate b = pole_estimate(other[k], Eigen::Matrix4d::Zero());
    if (std::abs(b.frequency_hz - a.frequency_hz) > 0.1 * a.frequency_hz) continue;
    drift[k].frequency_var += std::pow(b.frequency_hz - a.frequency_hz, 2);
    drift[k].damping_var += std::pow(b.damping - a.damping, 2);
  }
}

// How much the modes vary over the window. The window is cut into equal parts (at most four)
// that each hold at least four cycles of the slowest decaying component and resolve the closest
// pair (2/Δf); the model is refitted on each part, and for every component significant there
// (energy above the significance threshold times the noise floor's variance)
// the scatter of its frequency and damping over the parts is set against their noise standard
// deviations. A mode whose frequency and damping drift with its amplitude (every real
// structure's do) scatters more than the noise allows: the excess is the spread of the mode
// over the window, which the reported standard deviation must include for independent parts of
// one record to agree, and for a shaper built from f ± 2σ to cover the decay it was measured on.
std::vector<Drift> drift_of(const Samples& s, const ModelFit& fit, double threshold,
                            double floor_var, double noise_correction) {
  std::vector<Drift> out(fit.components.size());
  if (!s.uniform || fit.components.empty()) return out;
  const double duration = s.tau.back() - s.tau.front();
  // One component per resonance (the most energetic; the others of a cluster are reported as
  // part of it): refitting a cluster of near-coincident components on a part would be
  // ill-conditioned, and its spacing would ask for parts longer than the window.
  std::vector<std::size_t> order(fit.components.size());
  for (std::size_t k = 0; k < order.size(); ++k) order[k] = k;
  std::vector<double> energy(order.size());
  for (std::size_t k = 0; k < order.size(); ++k) energy[k] = component_energy(s, fit.components[k]);
  std::sort(order.begin(), order.end(),
            [&](std::size_t a, std::size_t b) { return energy[a] > energy[b]; });
  std::vector<bool> main(fit.components.size(), false);
  for (std::size_t k : order) {
    const Component& c = fit.components[k];
    if (!(c.sigma > 0.0)) continue;
    bool part = false;
    for (std::size_t j = 0; j < main.size(); ++j) {
      const Component& m = fit.components[j];
      part = part || (main[j] &&
                      part_of(c.omega, c.sigma, energy[k], m.omega, m.sigma, energy[j], duration));
    }
    main[k] = !part;
  }
  std::vector<double> freqs;
  for (std::size_t k = 0; k < main.size(); ++k)
    if (main[k]) freqs.push_back(fit.components[k].omega / (2.0 * kPi));
  if (freqs.empty()) return out;
  std::sort(freqs.begin(), freqs.end());
  double gap = std::numeric_limits<double>::infinity();
  for (std::size_t i = 1; i < freqs.size(); ++i) gap = std::min(gap, freqs[i] - freqs[i - 1]);
  const double part_s = std::max(4.0 / freqs.front(), std::isfinite(gap) ? 2.0 / gap : 0.0);
  std::size_t parts = std::min<std::size_t>(4, static_cast<std::size_t>(duration / part_s));
  const std::size_t params = 1 + 4 * freqs.size();
  while (parts >= 2 && s.size() / parts < 12 * params) --parts;
  if (parts < 2) return out;
  std::vector<std::vector<double>> fx(fit.components.size()), fv(fit.components.size()),
      zx(fit.components.size()), zv(fit.components.size());
  for (std::size_t p = 0; p < parts; ++p) {
    const std::size_t i0 = p * s.size() / parts, i1 = (p + 1) * s.size() / parts;
    Samples seg;
    seg.rate_hz = s.rate_hz;
    const double tau0 = s.tau[i0];
    for (std::size_t i = i0; i < i1; ++i) {
      seg.tau.push_back(s.tau[i] - tau0);
      seg.y.push_back(s.y[i]);
    }
    const std::vector<Component> here = shifted(fit.components, -tau0);
    std::vector<Component> kept;
    std::vector<std::size_t> index;
    for (std::size_t k = 0; k < here.size(); ++k) {
      if (main[k] && component_energy(seg, here[k]) >= threshold * floor_var) {
        kept.push_back(here[k]);
        index.push_back(k);
      }
    }
    if (kept.empty()) continue;
    const ModelFit f = nonlinear_fit(seg, kept, fit.offset, 30);
    const Eigen::MatrixXd cov =
        model_covariance(seg, f.offset, f.components, std::max(f.noise_var, 1e-300));
    if (cov.size() == 0) continue;
    for (std::size_t j = 0; j < kept.size(); ++j) {
      const Component& c = f.components[j];
      const Component& g = fit.components[index[j]];
      // A part whose fit wandered off to another line says nothing about this one.
      if (!(c.sigma > -0.5 * g.sigma - 1.0) || std::abs(c.omega - g.omega) > 0.1 * g.omega)
        continue;
      const PoleEstimate e =
          pole_estimate(c, cov.block<4, 4>(1 + 4 * static_cast<Eigen::Index>(j),
                                           1 + 4 * static_cast<Eigen::Index>(j)) *
                               noise_correction);
      if (!(e.frequency_std_hz > 0.0) || !std::isfinite(e.frequency_std_hz) ||
          !(e.damping_std > 0.0) || !std::isfinite(e.damping_std))
        continue;
      fx[index[j]].push_back(e.frequency_hz);
      fv[index[j]].push_back(e.frequency_std_hz * e.frequency_std_hz);
      zx[index[j]].push_back(e.damping);
      zv[index[j]].push_back(e.damping_std * e.damping_std);
    }
  }
  for (std::size_t k = 0; k < out.size(); ++k) {
    const PoleEstimate reported = pole_estimate(fit.components[k], Eigen::Matrix4d::Zero());
    out[k].frequency_var = excess_variance(fx[k], fv[k], reported.frequency_hz);
    out[k].damping_var = excess_variance(zx[k], zv[k], reported.damping);
  }
  return out;
}

// A mode's energy in a window much longer than its decay, ∝ A² / σ: which of two components of
// one resonance is its main part.
double line_energy(const IdentifiedMode& m) {
  const double sigma = std::max(m.damping_ratio, 1e-6) * 2.0 * kPi * m.frequency_hz;
  return m.amplitude * m.amplitude / sigma;
}

}  // namespace

double displacement_of(double amplitude, double frequency_hz) {
  const double wn = 2.0 * kPi * frequency_hz;
  return amplitude / (wn * wn);
}

Outcome classify(const FitSamples& s, const Estimate& e, const Band& band,
                 const IdentifyOptions& options, double noise_std) {
  const Samples& fitted = s.fitted;
  const Samples& grid = s.grid;
  const ModelFit& fit = e.fit;
  const double floor_std = e.floor_std;
  const Decimator& dec = band.decimator;
  const double fmin = band.low_hz, f_report_hi = band.report_high_hz;
  Outcome outcome;
  const double fit_duration = fitted.tau.back() - fitted.tau.front() + 1.0 / grid.rate_hz;
  const double noise_correction = dec.noise_correction();
  std::vector<Drift> drift = drift_of(fitted, fit, significance_threshold(fitted.size()),
                                      floor_std * floor_std, noise_correction);
  // The Matrix Pencil is a subspace estimate: on a record that is not exactly its model (a
  // drifting mode) it can sit away from the least-squares fit by more than the noise allows.
  // Its distance from that fit, seeded by it, is part of its uncertainty.
  if (options.method == IdentifyMethod::matrix_pencil && !fit.components.empty()) {
    add_differences(drift, fit.components,
                    nonlinear_fit(fitted, fit.components, fit.offset, 30).components);
  }
  // Where a transient had to be cut from the window's start (a settling motion), what is left
  // of it is within the noise but still pulls the fit: the change of the modes when the window
  // starts one period later is part of their uncertainty.
  if (e.transient && is_model_based(options.method) && fitted.uniform && !fit.components.empty()) {
    const Consistency test(fit, fitted.rate_hz, noise_correction);
    if (fitted.size() > 4 * test.period) {
      Samples later;
      later.rate_hz = fitted.rate_hz;
      const double tau0 = fitted.tau[test.period];
      for (std::size_t i = test.period; i < fitted.size(); ++i) {
        later.tau.push_back(fitted.tau[i] - tau0);
        later.y.push_back(fitted.y[i]);
      }
      add_differences(
          drift, fit.components,
          nonlinear_fit(later, shifted(fit.components, -tau0), fit.offset, 30).components);
    }
  }
  for (std::size_t k = 0; k < fit.components.size(); ++k) {
    const Component& c = fit.components[k];
    const std::complex<double> gain = dec.gain({-c.sigma, c.omega});
    const Eigen::Matrix4d cov = block_of(fit.covariance, k) * noise_correction;
    IdentifiedMode m = to_mode(c, cov, gain, noise_std);
    if (m.frequency_hz < fmin || m.frequency_hz > f_report_hi) continue;
    // Cycles it oscillates for: over the window, but only while its envelope is above the
    // noise floor and within 20 dB of its start. Two are needed for a mode; that is ζ below
    // about 0.18, well above robot modes, while a fit to an impact or a release (decaying
    // within a cycle or two) is no mode.
    double visible_s = fit_duration;
    if (c.sigma > 0.0) {
      const double floor = component_floor(c, floor_std, fit_duration, grid.rate_hz);
      visible_s = std::min({visible_s, std::log(std::max(c.amplitude() / floor, 1.0)) / c.sigma,
                            std::log(10.0) / c.sigma});
    }
    const double cycles = c.omega / (2.0 * kPi) * visible_s;
    if (cycles < 2.0) {
      // Under one cycle it is a transient, not an oscillation (noise fitted at the start of
      // the window, an impact): it says nothing about modes.
      if (cycles >= 1.0) outcome.too_few_cycles = true;
      continue;
    }
    // Decaying: significantly (ζ above 3 standard deviations: a persistent line passes by
    // chance in 0.1 % of records, against 2.3 % with 2) and measurably (at least 2 % of its
    // amplitude lost over the window).
    const bool decaying = m.damping_ratio > 3.0 * m.damping_std && c.sigma * fit_duration >= 0.02;
    m.frequency_std_hz =
        std::sqrt(m.frequency_std_hz * m.frequency_std_hz + drift[k].frequency_var);
    m.damping_std = std::sqrt(m.damping_std * m.damping_std + drift[k].damping_var);
    m.displacement_amplitude = displacement_of(m.amplitude, m.frequency_hz);
    (decaying ? outcome.modes : outcome.persistent).push_back(m);
  }
  // One mode per resonance in what is reported (part_of).
  {
    std::vector<IdentifiedMode> by_energy = outcome.modes;
    std::stable_sort(by_energy.begin(), by_energy.end(),
                     [](const IdentifiedMode& a, const IdentifiedMode& b) {
                       return line_energy(a) > line_energy(b);
                     });
    std::vector<IdentifiedMode> kept;
    for (const IdentifiedMode& m : by_energy) {
      const double wm = 2.0 * kPi * m.frequency_hz;
      const bool part = std::any_of(kept.begin(), kept.end(), [&](const IdentifiedMode& k) {
        const double wk = 2.0 * kPi * k.frequency_hz;
        return part_of(wm, m.damping_ratio * wm, line_energy(m), wk, k.damping_ratio * wk,
                       line_energy(k), fit_duration);
      });
      if (!part) kept.push_back(m);
    }
    outcome.modes = kept;
  }
  // The order a user shapes for: the N most important by displacement, then by frequency; the
  // one with the largest displacement is flagged dominant.
  const auto by_displacement = [](const IdentifiedMode& a, const IdentifiedMode& b) {
    return a.displacement_amplitude > b.displacement_amplitude;
  };
  const auto by_frequency = [](const IdentifiedMode& a, const IdentifiedMode& b) {
    return a.frequency_hz < b.frequency_hz;
  };
  std::stable_sort(outcome.modes.begin(), outcome.modes.end(), by_displacement);
  if (options.modes > 0 && outcome.modes.size() > options.modes)
    outcome.modes.resize(options.modes);
  if (!outcome.modes.empty()) outcome.modes.front().dominant = true;
  std::sort(outcome.modes.begin(), outcome.modes.end(), by_frequency);
  std::sort(outcome.persistent.begin(), outcome.persistent.end(), by_frequency);
  return outcome;
}

}  // namespace detail

std::vector<IdentifiedMode> cramer_rao_bound(std::span<const IdentifiedMode> modes,
                                             double sample_rate_hz, std::size_t samples,
                                             double noise_std, bool unknown_offset) {
  if (!std::isfinite(sample_rate_hz) || !(sample_rate_hz > 0.0))
    throw InvalidArgument("sample rate " + format_number(sample_rate_hz) +
                          " Hz must be finite and > 0");
  if (!std::isfinite(noise_std) || !(noise_std > 0.0))
    throw InvalidArgument("noise standard deviation " + format_number(noise_std) +
                          " must be finite and > 0");
  if (modes.empty()) throw InvalidArgument("the Cramér–Rao bound needs at least one mode");
  if (samples < 1 + 4 * modes.size() + 1)
    throw InvalidArgument(std::to_string(samples) + " samples are too few for " +
                          std::to_string(modes.size()) + " modes");
  detail::Samples s;
  s.rate_hz = sample_rate_hz;
  for (std::size_t i = 0; i < samples; ++i) {
    s.tau.push_back(static_cast<double>(i) / sample_rate_hz);
    s.y.push_back(0.0);
  }
  std::vector<detail::Component> comps;
  for (std::size_t k = 0; k < modes.size(); ++k) {
    const IdentifiedMode& m = modes[k];
    Mode{m.frequency_hz, m.damping_ratio}.validate("mode " + std::to_string(k));
    if (!std::isfinite(m.amplitude) || !(m.amplitude > 0.0))
      throw InvalidArgument("amplitude " + format_number(m.amplitude) + " of mode " +
                            std::to_string(k) + " must be finite and > 0");
    const double wn = 2.0 * kPi * m.frequency_hz;
    comps.push_back({m.damping_ratio * wn, wn * std::sqrt(1.0 - m.damping_ratio * m.damping_ratio),
                     m.amplitude * std::cos(m.phase_rad), -m.amplitude * std::sin(m.phase_rad)});
  }
  Eigen::MatrixXd cov =
      detail::model_covariance(s, 0.0, comps, noise_std * noise_std, unknown_offset);
  if (cov.size() == 0) throw InvalidArgument("the Fisher information of these modes is singular");
  std::vector<IdentifiedMode> out;
  for (std::size_t k = 0; k < modes.size(); ++k) {
    IdentifiedMode m = detail::to_mode(comps[k], detail::block_of(cov, k), 1.0, noise_std);
    m.frequency_hz = modes[k].frequency_hz;
    m.damping_ratio = modes[k].damping_ratio;
    m.amplitude = modes[k].amplitude;
    m.phase_rad = modes[k].phase_rad;
    out.push_back(m);
  }
  return out;
}

}  // namespace settle
