// Identification of the residual vibration (identify.hpp): the value types, the checks of the
// data, identify() as the sequence of its stages (identify_detail.hpp; stages 1–7 in
// identify_window.cpp, 8 in identify_estimate.cpp, 9 in identify_modes.cpp, the verdict here)
// and the three-axis projection. Stops are identify_stops.cpp.

#include "settle/identify.hpp"

#include <algorithm>
#include <cmath>
#include <optional>

#include "identify_detail.hpp"
#include "settle/error.hpp"

namespace settle {

namespace detail {

void check_series(std::span<const double> time_s, std::span<const double> values,
                  std::string_view what) {
  if (values.size() != time_s.size()) {
    throw InvalidData(std::string(what) + " has " + std::to_string(values.size()) +
                      " samples but the time has " + std::to_string(time_s.size()));
  }
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (!std::isfinite(values[i])) {
      throw InvalidData(std::string(what) + " sample " + std::to_string(i) + " is " +
                        format_number(values[i]) + "; every sample must be finite");
    }
  }
}

void check_time(std::span<const double> time_s) {
  for (std::size_t i = 0; i < time_s.size(); ++i) {
    if (!std::isfinite(time_s[i])) {
      throw InvalidData("time sample " + std::to_string(i) + " is " + format_number(time_s[i]) +
                        "; time must be finite");
    }
    if (i > 0 && !(time_s[i] > time_s[i - 1])) {
      throw InvalidData("time does not increase at sample " + std::to_string(i) + ": " +
                        format_number(time_s[i]) + " s after " + format_number(time_s[i - 1]) +
                        " s");
    }
  }
}

}  // namespace detail

std::string_view to_string(IdentifyMethod method) {
  switch (method) {
    case IdentifyMethod::automatic:
      return "auto";
    case IdentifyMethod::matrix_pencil:
      return "matrix-pencil";
    case IdentifyMethod::log_decrement:
      return "log-decrement";
    case IdentifyMethod::two_peak:
      return "two-peak";
    case IdentifyMethod::nls:
      return "nls";
  }
  return "?";
}

IdentifyMethod parse_identify_method(std::string_view name) {
  for (IdentifyMethod m : kAllIdentifyMethods)
    if (to_string(m) == name) return m;
  std::string known;
  for (IdentifyMethod m : kAllIdentifyMethods)
    known += (known.empty() ? "" : ", ") + std::string(to_string(m));
  throw InvalidArgument("unknown identification method '" + std::string(name) +
                        "' (known: " + known + ")");
}

std::string_view to_string(IdentifyStatus status) {
  switch (status) {
    case IdentifyStatus::ok:
      return "ok";
    case IdentifyStatus::no_signal:
      return "no-signal";
    case IdentifyStatus::no_decaying_mode:
      return "no-decaying-mode";
    case IdentifyStatus::too_few_cycles:
      return "too-few-cycles";
  }
  return "?";
}

Mode IdentifiedMode::mode() const {
  Mode m{frequency_hz, damping_ratio};
  m.validate("identified mode");
  return m;
}

std::string IdentifiedMode::to_string() const {
  return "IdentifiedMode{" + format_number(frequency_hz) + ", " + format_number(damping_ratio) +
         ", " + format_number(amplitude) + ", " + format_number(phase_rad) + ", " +
         format_number(frequency_std_hz) + ", " + format_number(damping_std) + ", " +
         format_number(amplitude_std) + ", " + format_number(snr_db) + ", " +
         format_number(displacement_amplitude) + ", " + (dominant ? "true" : "false") + "}";
}

const IdentifiedMode* IdentifyResult::dominant() const {
  for (const IdentifiedMode& m : modes)
    if (m.dominant) return &m;
  return nullptr;
}

std::string Segment::to_string() const {
  return "Segment{" + format_number(start_s) + ", " + format_number(end_s) + ", " +
         std::to_string(begin) + ", " + std::to_string(end) + "}";
}

void IdentifyOptions::validate() const {
  if (modes > 32)
    throw InvalidArgument("number of modes " + std::to_string(modes) + " must be in [0, 32]");
  if (band_hz) {
    if (!std::isfinite(band_hz->low) || !std::isfinite(band_hz->high) || band_hz->low < 0.0 ||
        !(band_hz->high > band_hz->low)) {
      throw InvalidArgument("identification band " + format_number(band_hz->low) + ":" +
                            format_number(band_hz->high) + " Hz must satisfy 0 <= LO < HI, finite");
    }
  }
  if (start_s && !std::isfinite(*start_s))
    throw InvalidArgument("window start " + format_number(*start_s) + " s must be finite");
  if (end_s && !std::isfinite(*end_s))
    throw InvalidArgument("window end " + format_number(*end_s) + " s must be finite");
  if (start_s && end_s && !(*end_s > *start_s)) {
    throw InvalidArgument("window end " + format_number(*end_s) + " s must come after its start " +
                          format_number(*start_s) + " s");
  }
  if (!std::isfinite(sensor_range) || sensor_range < 0.0)
    throw InvalidArgument("sensor range " + format_number(sensor_range) +
                          " must be finite and >= 0 (0 = detect)");
  if (!std::isfinite(quantum) || quantum < 0.0)
    throw InvalidArgument("quantisation step " + format_number(quantum) +
                          " must be finite and >= 0 (0 = detect)");
  if (!(samples_per_cycle >= 8.0 && samples_per_cycle <= 40.0))
    throw InvalidArgument("samples per cycle " + format_number(samples_per_cycle) +
                          " must be in [8, 40]");
  if (!(noise_floor_ratio > 0.0 && noise_floor_ratio <= 100.0))
    throw InvalidArgument("noise floor ratio " + format_number(noise_floor_ratio) +
                          " must be in (0, 100]");
}

namespace {

using detail::Component;
using detail::Estimate;
using detail::Outcome;

IdentifyResult& finish(IdentifyResult& result, IdentifyStatus status, std::string message) {
  result.status = status;
  result.message = std::move(message);
  return result;
}

// The window [from, to) of the record holds too few samples to identify a mode in.
IdentifyResult too_short(const detail::TimeAxis& t, IdentifyResult& result, std::size_t from,
                         std::size_t to) {
  const std::size_t n = t.size();
  result.segment = {t[std::min(from, n - 1)], t[to - 1], from, to};
  return finish(result, IdentifyStatus::too_few_cycles,
                "the decay window " + format_number(t[std::min(from, n - 1)]) + " .. " +
                    format_number(t[to - 1]) + " s is too short to identify a mode in");
}

// Stage 10. The verdict on `outcome`: status ok with the modes, and as the message the
// warnings (fewer modes than asked for, what the peak methods could not read, a misfit above 3,
// a fit stopped at its iteration limit); or too_few_cycles, or no_decaying_mode with the
// reason (the persistent oscillation, the strongest component outside the band, what the peak
// methods read, the noise).
IdentifyResult conclude(IdentifyResult result, const Outcome& outcome, const Estimate& e,
                        const IdentifyOptions& options) {
  const bool peak_method = !detail::is_model_based(options.method);
  result.persistent = outcome.persistent;
  std::string peak_note = e.peak_note;
  // A reading of the peak methods that gave no mode says why.
  for (const double c : e.peak_candidates) {
    const double f = std::abs(c);
    const bool reported = std::any_of(
        outcome.modes.begin(), outcome.modes.end(),
        [&](const IdentifiedMode& m) { return std::abs(m.frequency_hz - f) < 0.1 * f; });
    if (reported) continue;
    peak_note += std::string(peak_note.empty() ? "" : "; ") + "the oscillation near " +
                 format_number(f) + " Hz gives no mode by its peaks (" +
                 (c > 0.0 ? "they carry no significant energy"
                          : "no decay or too few cycles they can tell from the noise") +
                 "); auto or nls fit it from every sample";
  }
  const std::string where = " in " + format_number(result.segment.start_s) + " .. " +
                            format_number(result.segment.end_s) + " s";
  if (outcome.modes.empty()) {
    if (outcome.too_few_cycles) {
      return finish(result, IdentifyStatus::too_few_cycles,
                    "the oscillation" + where +
                        " spans fewer than two cycles above the noise; its frequency and "
                        "damping cannot be identified");
    }
    std::string why = "no decaying mode" + where;
    if (options.band_hz)
      why += " between " + format_number(options.band_hz->low) + " and " +
             format_number(options.band_hz->high) + " Hz";
    if (!outcome.persistent.empty() && peak_method) {
      const auto strongest = std::max_element(outcome.persistent.begin(), outcome.persistent.end(),
                                              [](const IdentifiedMode& a, const IdentifiedMode& b) {
                                                return a.amplitude < b.amplitude;
                                              });
      why += " (the " + std::string(to_string(options.method)) +
             " method reads the oscillation at " + format_number(strongest->frequency_hz) +
             " Hz with damping " + format_number(strongest->damping_ratio) + " ± " +
             format_number(strongest->damping_std) +
             ": no decay it can tell from the noise; auto or nls use every sample)";
    } else if (!outcome.persistent.empty()) {
      const auto strongest = std::max_element(outcome.persistent.begin(), outcome.persistent.end(),
                                              [](const IdentifiedMode& a, const IdentifiedMode& b) {
                                                return a.amplitude < b.amplitude;
                                              });
      why += " (a persistent oscillation at " + format_number(strongest->frequency_hz) +
             " Hz does not decay)";
    } else if (!e.fit.components.empty()) {
      const auto strongest = std::max_element(
          e.fit.components.begin(), e.fit.components.end(),
          [](const Component& a, const Component& b) { return a.amplitude() < b.amplitude(); });
      why += " (the strongest component, outside the band, is at " +
             format_number(natural_hz(*strongest)) + " Hz)";
    } else if (!peak_note.empty()) {
      why += ": " + peak_note;
    } else {
      why += ": nothing rises above the noise (" + format_number(result.noise_std) + " rms)";
    }
    if (peak_method && !peak_note.empty() && why.find(peak_note) == std::string::npos)
      why += "; " + peak_note;
    return finish(result, IdentifyStatus::no_decaying_mode, why);
  }
  result.modes = outcome.modes;
  result.status = IdentifyStatus::ok;
  const auto note = [&](const std::string& text) {
    result.message += std::string(result.message.empty() ? "" : "; ") + text;
  };
  if (options.modes > result.modes.size()) {
    note(std::to_string(options.modes) + " modes asked for, " +
         std::to_string(result.modes.size()) + " found");
  }
  if (!peak_note.empty()) note(peak_note);
  if (result.misfit > 3.0) {
    note("the residual is " + format_number(std::round(result.misfit * 10.0) / 10.0) +
         " times the noise floor: the modes are not constant over the window (frequency or "
         "damping drifting with amplitude?); their standard deviations include how much they "
         "vary over it, and a shorter window gives the modes at the start of the decay");
  }
  if (!result.converged) note("the nonlinear fit stopped at its iteration limit");
  return result;
}

IdentifyResult identify_impl(const detail::TimeAxis& t, std::span<const double> x,
                             const IdentifyOptions& options) {
  using namespace detail;
  const std::size_t n = x.size();
  if (n < 16)
    throw InvalidData("the record has " + std::to_string(n) + " samples; at least 16 are needed");
  IdentifyResult result;
  result.method = options.method;
  // 1. The part of the record the options allow; nothing to do if it does not vary.
  if (!allowed_window(t, x, options, result)) return result;
  // 2. Clipped samples: the window starts after the last one.
  const std::size_t first = after_clipping(x, options, result);
  if (result.segment.end < first + 16) return too_short(t, result, first, result.segment.end);
  // 3. Uniform samples from there.
  UniformRecord record = uniform_record(t, x, first, result.segment.end);
  result.resampled = !record.uniform;
  result.sample_rate_hz = record.rate;
  // 4. The free decay between motions, unless the start is given: its start is searched inside
  //    it (6.) and moved back as far as the fitted model explains the record (8.).
  find_free_decay(t, options, record);
  // 5. The band and the filter that band-limits and decimates the record to it.
  Band band = band_of(record, options);
  // 6. The start of the decay inside the stretch, unless given.
  const std::size_t skip = decay_start(record, band, options);
  if (record.size < skip + 16) {
    const std::size_t at =
        record.uniform ? first + skip
                       : std::min(t.index_at(t[first] + static_cast<double>(skip) / record.rate),
                                  record.end - 1);
    return too_short(t, result, at, record.end);
  }
  fit_decimator(band, record.rate, record.size - skip);
  result.decimation = band.decimator.factor;
  // 7. The samples the estimators see.
  FitSamples s = fit_samples(t, x, record, band.decimator, skip, result.quantum);
  result.fit_sample_rate_hz = s.grid.rate_hz;
  // 8. Estimate; move the start as far as the model explains the record; end the window where
  //    the envelope meets the noise floor; refit.
  Estimate e;
  if (!estimate(t, x, record, band, options, result.quantum, s, e))
    return too_short(t, result, s.start, s.end);
  fit_statistics(t, record, s, band.decimator, options.method, e, result);
  // 9. Classify the components.
  const Outcome outcome = classify(s, e, band, options, result.noise_std);
  // 10. The verdict.
  return conclude(std::move(result), outcome, e, options);
}

}  // namespace

IdentifyResult identify(std::span<const double> time_s, std::span<const double> signal,
                        const IdentifyOptions& options) {
  options.validate();
  detail::check_time(time_s);
  detail::check_series(time_s, signal, "signal");
  return identify_impl(detail::TimeAxis(time_s), signal, options);
}

IdentifyResult identify(std::span<const double> signal, double sample_rate_hz,
                        const IdentifyOptions& options) {
  if (!std::isfinite(sample_rate_hz) || !(sample_rate_hz > 0.0))
    throw InvalidArgument("sample rate " + format_number(sample_rate_hz) +
                          " Hz must be finite and > 0");
  options.validate();
  for (std::size_t i = 0; i < signal.size(); ++i) {
    if (!std::isfinite(signal[i])) {
      throw InvalidData("signal sample " + std::to_string(i) + " is " + format_number(signal[i]) +
                        "; every sample must be finite");
    }
  }
  return identify_impl(detail::TimeAxis(signal.size(), sample_rate_hz), signal, options);
}

std::vector<double> principal_direction(std::span<const std::vector<double>> axes,
                                        std::size_t begin, std::size_t end) {
  if (axes.empty()) throw InvalidData("principal direction of no axes");
  for (std::size_t k = 0; k < axes.size(); ++k) {
    if (axes[k].size() != axes[0].size())
      throw InvalidData("axis " + std::to_string(k) + " has " + std::to_string(axes[k].size()) +
                        " samples, axis 0 has " + std::to_string(axes[0].size()));
  }
  if (!(end > begin + 1) || end > axes[0].size())
    throw InvalidData("principal direction over samples [" + std::to_string(begin) + ", " +
                      std::to_string(end) + ") of " + std::to_string(axes[0].size()));
  const auto k = static_cast<Eigen::Index>(axes.size());
  Eigen::VectorXd mean = Eigen::VectorXd::Zero(k);
  for (Eigen::Index a = 0; a < k; ++a) {
    for (std::size_t i = begin; i < end; ++i) mean(a) += axes[static_cast<std::size_t>(a)][i];
    mean(a) /= static_cast<double>(end - begin);
  }
  Eigen::MatrixXd cov = Eigen::MatrixXd::Zero(k, k);
  for (std::size_t i = begin; i < end; ++i) {
    Eigen::VectorXd v(k);
    for (Eigen::Index a = 0; a < k; ++a) v(a) = axes[static_cast<std::size_t>(a)][i] - mean(a);
    cov += v * v.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(cov);
  Eigen::VectorXd d = eig.eigenvectors().col(k - 1);
  Eigen::Index largest = 0;
  d.cwiseAbs().maxCoeff(&largest);
  if (d(largest) < 0) d = -d;
  return {d.data(), d.data() + k};
}

IdentifyResult identify_principal(std::span<const double> time_s,
                                  std::span<const std::vector<double>> axes,
                                  const IdentifyOptions& options) {
  options.validate();
  detail::check_time(time_s);
  if (axes.empty()) throw InvalidData("no axes to identify");
  for (std::size_t k = 0; k < axes.size(); ++k)
    detail::check_series(time_s, axes[k], "axis " + std::to_string(k));
  const std::size_t n = time_s.size();
  if (n < 16)
    throw InvalidData("the record has " + std::to_string(n) + " samples; at least 16 are needed");
  auto index_at = [&](double time) {
    return static_cast<std::size_t>(std::lower_bound(time_s.begin(), time_s.end(), time) -
                                    time_s.begin());
  };
  const std::size_t b0 = options.start_s ? index_at(*options.start_s) : 0;
  const std::size_t e0 = options.end_s ? std::min(n, index_at(*options.end_s) + 1) : n;
  if (e0 <= b0 + 1) throw InvalidArgument("the window holds no samples of the record");
  // Clipping on any axis ends where the record may be used; the quantisation step is the
  // axes' (the projection keeps it as noise, not as a grid).
  double quantum = options.quantum;
  std::size_t first_valid = b0;
  std::vector<bool> clipped_any(e0 - b0, false);
  for (const auto& axis : axes) {
    const std::span<const double> w(axis.data() + b0, e0 - b0);
    const double q = options.quantum > 0.0 ? options.quantum : detail::detect_quantum(w);
    const auto clipped = detail::clipped_samples(w, options.sensor_range, q);
    for (std::size_t i : clipped) clipped_any[i] = true;
    if (!clipped.empty()) first_valid = std::max(first_valid, b0 + clipped.back() + 1);
    if (options.quantum == 0.0) quantum = std::max(quantum, q);
  }
  if (e0 < first_valid + 16)
    throw InvalidData("the record holds fewer than 16 samples after its last clipped one");
  const std::vector<double> d = principal_direction(axes, first_valid, e0);
  std::vector<double> projected(n - first_valid, 0.0);
  for (std::size_t a = 0; a < axes.size(); ++a)
    for (std::size_t i = first_valid; i < n; ++i) projected[i - first_valid] += d[a] * axes[a][i];
  // The projection from the last clipped sample on is identified like a single axis (the
  // start of the decay found in it as usual); indices are then referred back to the input.
  IdentifyOptions o = options;
  o.sensor_range = 0.0;
  o.quantum = quantum;
  IdentifyResult r = identify(time_s.subspan(first_valid), projected, o);
  r.segment.begin += first_valid;
  r.segment.end += first_valid;
  r.clipped_samples =
      static_cast<std::size_t>(std::count(clipped_any.begin(), clipped_any.end(), true));
  r.direction = d;
  return r;
}

}  // namespace settle
