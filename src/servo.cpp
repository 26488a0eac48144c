#include "settle/servo.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <sstream>

#include "settle/error.hpp"

namespace settle {
namespace {

// Samples the fit accumulates its cost on (the moving parts of the log and 0.1 s after), at
// most this many: enough for a bandwidth to 0.1 %, and a bounded cost on an hour-long log.
constexpr std::size_t kMaxFitSamples = 100000;

struct Problem {
  std::span<const double> t;
  std::vector<const std::vector<double>*> cmd, enc;  // moving joints only
  std::vector<double> change_time;                   // per sample: when its setpoint took effect
  std::vector<double> previous;                      // per joint and sample: setpoint before it
  std::vector<char> active;                          // sample counts in the cost
  std::size_t end = 0;                               // samples simulated
  double period = 0.0;
};

// The reference the controller follows at sample i of joint j.
double reference(const Problem& p, std::size_t j, std::size_t i, bool linear) {
  const double now = (*p.cmd[j])[i];
  if (!linear) return now;
  const double before = p.previous[j * p.end + i];
  const double a = std::clamp((p.t[i] - p.change_time[i]) / p.period, 0.0, 1.0);
  return before + (now - before) * a;
}

// Sum of squared residuals of the lag's response over the active samples in [from, to).
double cost(const Problem& p, double omega, bool linear, std::size_t from, std::size_t to,
            std::vector<double>* response = nullptr) {
  double sum = 0.0;
  if (response) response->assign(p.cmd.size() * p.end, 0.0);
  for (std::size_t j = 0; j < p.cmd.size(); ++j) {
    const std::vector<double>& enc = *p.enc[j];
    double x = enc[0], v = 0.0;
    double r_prev = reference(p, j, 0, linear);
    // e^(−ωh) of the last interval: a log at a fixed rate has (nearly) one h, so the
    // exponential is computed once, not per sample.
    double h_last = -1.0, decay = 0.0;
    for (std::size_t i = 0; i < p.end; ++i) {
      if (i > 0) {
        // Exact step of x'' + 2ωx' + ω²x = ω² r for r linear over the interval.
        const double h = p.t[i] - p.t[i - 1];
        if (std::abs(h - h_last) > 1e-12 * h) {
          h_last = h;
          decay = std::exp(-omega * h);
        }
        const double r_now = reference(p, j, i, linear);
        const double s = (r_now - r_prev) / h;
        const double e0 = x - (r_prev - 2.0 * s / omega);
        const double de0 = v - s;
        const double c = de0 + omega * e0;
        x = r_prev + s * h - 2.0 * s / omega + (e0 + c * h) * decay;
        v = s + (de0 - omega * c * h) * decay;
        r_prev = r_now;
      }
      if (response) (*response)[j * p.end + i] = x;
      if (i >= from && i < to && p.active[i]) sum += (enc[i] - x) * (enc[i] - x);
    }
  }
  return sum;
}

struct Fit {
  double omega = 0.0, cost = 0.0;
  bool linear = true;
  bool at_bound = false;
};

// A coarse log grid over [0.5, 2000] Hz for both interpolations, then a golden section; with
// `start`, only the golden section around its optimum and interpolation.
Fit fit(const Problem& p, std::size_t from, std::size_t to, const Fit* start = nullptr) {
  constexpr double kLo = 2.0 * std::numbers::pi * 0.5, kHi = 2.0 * std::numbers::pi * 2000.0;
  constexpr int kGrid = 48;
  Fit best;
  best.cost = std::numeric_limits<double>::infinity();
  if (start) {
    best = *start;
    best.cost = cost(p, best.omega, best.linear, from, to);
  } else {
    int best_k = 0;
    for (bool linear : {true, false}) {
      for (int k = 0; k < kGrid; ++k) {
        const double w = kLo * std::pow(kHi / kLo, k / double(kGrid - 1));
        const double c = cost(p, w, linear, from, to);
        if (c < best.cost) {
          best = Fit{w, c, linear, false};
          best_k = k;
        }
      }
    }
    best.at_bound = best_k == 0 || best_k == kGrid - 1;
  }
  // Golden section on ln ω between the grid neighbours of the best point.
  const double step = std::log(kHi / kLo) / (kGrid - 1);
  double a = std::log(best.omega) - step, b = std::log(best.omega) + step;
  const double g = 0.5 * (std::sqrt(5.0) - 1.0);
  double x1 = b - g * (b - a), x2 = a + g * (b - a);
  double f1 = cost(p, std::exp(x1), best.linear, from, to);
  double f2 = cost(p, std::exp(x2), best.linear, from, to);
  for (int it = 0; it < 40 && b - a > 1e-7; ++it) {
    if (f1 < f2) {
      b = x2, x2 = x1, f2 = f1, x1 = b - g * (b - a);
      f1 = cost(p, std::exp(x1), best.linear, from, to);
    } else {
      a = x1, x1 = x2, f1 = f2, x2 = a + g * (b - a);
      f2 = cost(p, std::exp(x2), best.linear, from, to);
    }
  }
  const double x = f1 < f2 ? x1 : x2;
  const double f = std::min(f1, f2);
  if (f < best.cost) {
    best.omega = std::exp(x);
    best.cost = f;
  }
  return best;
}

}  // namespace

std::string ServoEstimate::to_string() const {
  return "settle::ServoEstimate{" + format_number(bandwidth_hz) + ", " +
         format_number(bandwidth_std_hz) + ", " + (linear_interpolation ? "true" : "false") + ", " +
         format_number(command_period_s) + ", " + format_number(residual_rms_rad) + ", " +
         format_number(lag_rms_rad) + ", " + std::to_string(samples) + "u}";
}

std::string ServoEstimate::to_fields() const {
  return "servo_bandwidth_hz=" + format_number(bandwidth_hz) +
         " servo_bandwidth_std_hz=" + format_number(bandwidth_std_hz) +
         " interpolation=" + (linear_interpolation ? "linear" : "hold") +
         " command_period_s=" + format_number(command_period_s) +
         " residual_rms_rad=" + format_number(residual_rms_rad) +
         " lag_rms_rad=" + format_number(lag_rms_rad) + " samples=" + std::to_string(samples);
}

ServoEstimate ServoEstimate::from_fields(std::string_view fields, std::string_view source) {
  ServoEstimate e;
  std::istringstream in{std::string(fields)};
  std::string item;
  int seen = 0;
  auto bad = [&](const std::string& why) {
    return InvalidData(std::string(source) + ": servo line: " + why);
  };
  while (in >> item) {
    const auto eq = item.find('=');
    if (eq == std::string::npos) throw bad("'" + item + "' is not key=value");
    const std::string key = item.substr(0, eq), value = item.substr(eq + 1);
    auto number = [&] {
      std::size_t used = 0;
      double v = 0;
      try {
        v = std::stod(value, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      if (used != value.size() || !std::isfinite(v))
        throw bad(key + " '" + value + "' is not a number");
      return v;
    };
    if (key == "servo_bandwidth_hz") {
      e.bandwidth_hz = number();
      ++seen;
    } else if (key == "servo_bandwidth_std_hz") {
      e.bandwidth_std_hz = number();
    } else if (key == "interpolation") {
      if (value != "linear" && value != "hold")
        throw bad("interpolation '" + value + "' is not linear or hold");
      e.linear_interpolation = value == "linear";
    } else if (key == "command_period_s") {
      e.command_period_s = number();
    } else if (key == "residual_rms_rad") {
      e.residual_rms_rad = number();
    } else if (key == "lag_rms_rad") {
      e.lag_rms_rad = number();
    } else if (key == "samples") {
      e.samples = static_cast<std::size_t>(std::max(0.0, number()));
    }  // unknown keys: written by a newer version, ignored
  }
  if (seen == 0) throw bad("no servo_bandwidth_hz");
  if (!(e.bandwidth_hz > 0) || e.bandwidth_std_hz < 0) {
    throw bad("servo_bandwidth_hz " + format_number(e.bandwidth_hz) +
              " must be > 0 and its std >= 0");
  }
  return e;
}

Outcome<ServoEstimate> estimate_servo(std::span<const double> time_s,
                                      std::span<const std::vector<double>> command_rad,
                                      std::span<const std::vector<double>> encoder_rad) {
  const std::size_t n = time_s.size();
  if (command_rad.size() != encoder_rad.size() || command_rad.empty()) {
    throw InvalidData("servo fit: " + std::to_string(command_rad.size()) + " command and " +
                      std::to_string(encoder_rad.size()) + " encoder columns; one each per joint");
  }
  for (std::size_t j = 0; j < command_rad.size(); ++j) {
    if (command_rad[j].size() != n || encoder_rad[j].size() != n) {
      throw InvalidData("servo fit: joint " + std::to_string(j + 1) + " has " +
                        std::to_string(command_rad[j].size()) + " commands and " +
                        std::to_string(encoder_rad[j].size()) + " encoder samples for " +
                        std::to_string(n) + " times");
    }
  }
  if (n < 16) throw InvalidData("servo fit: " + std::to_string(n) + " samples; at least 16 needed");
  for (std::size_t i = 1; i < n; ++i) {
    if (!(time_s[i] > time_s[i - 1]) || !std::isfinite(time_s[i])) {
      throw InvalidData("servo fit: time " + format_number(time_s[i]) + " s at sample " +
                        std::to_string(i) + " does not increase");
    }
  }
  Problem p;
  p.t = time_s;
  // Setpoint changes (any joint), the period between them while moving.
  std::vector<std::size_t> changes;
  for (std::size_t i = 1; i < n; ++i) {
    for (std::size_t j = 0; j < command_rad.size(); ++j) {
      if (command_rad[j][i] != command_rad[j][i - 1]) {
        changes.push_back(i);
        break;
      }
    }
  }
  if (changes.size() < 8) {
    throw InvalidData("servo fit: the setpoints change " + std::to_string(changes.size()) +
                      " times; the log must hold motion (at least 8 setpoint changes)");
  }
  std::vector<double> gaps;
  for (std::size_t k = 1; k < changes.size(); ++k)
    gaps.push_back(time_s[changes[k]] - time_s[changes[k - 1]]);
  std::nth_element(gaps.begin(), gaps.begin() + static_cast<std::ptrdiff_t>(gaps.size() / 2),
                   gaps.end());
  // The mean of the gaps near the median: a gap is quantised to the sample interval, their
  // mean over a motion is not.
  const double median_gap = gaps[gaps.size() / 2];
  double gap_sum = 0.0;
  std::size_t gap_count = 0;
  for (double g : gaps) {
    if (g < 1.5 * median_gap) {
      gap_sum += g;
      ++gap_count;
    }
  }
  p.period = gap_sum / static_cast<double>(gap_count);
  // Active samples: from 5 periods before a change to 0.1 s after it; the simulated prefix
  // holds at most kMaxFitSamples of them.
  p.active.assign(n, 0);
  std::size_t count = 0, c = 0;
  p.end = n;
  for (std::size_t i = 0; i < n; ++i) {
    while (c < changes.size() && time_s[changes[c]] + 0.1 < time_s[i]) ++c;
    const bool near = c < changes.size() && time_s[changes[c]] - 5 * p.period <= time_s[i];
    if (near) {
      p.active[i] = 1;
      if (++count >= kMaxFitSamples) {
        p.end = i + 1;
        break;
      }
    }
  }
  // Joints that move.
  for (std::size_t j = 0; j < command_rad.size(); ++j) {
    const auto [lo, hi] = std::minmax_element(command_rad[j].begin(), command_rad[j].end());
    if (*hi - *lo > 1e-6) {
      p.cmd.push_back(&command_rad[j]);
      p.enc.push_back(&encoder_rad[j]);
    }
  }
  // When each change took effect: a change is seen at the first sample after the period
  // start, so the start lies in [t_{i−1}, t_i). Over a run of changes at a steady period the
  // starts are a + mT; a is the largest lower bound (exact when the sample instants fall on
  // period starts, and converging on the start from below otherwise).
  std::vector<double> start_of(n, 0.0);
  for (std::size_t k0 = 0; k0 < changes.size();) {
    std::size_t k1 = k0 + 1;
    while (k1 < changes.size() && time_s[changes[k1]] - time_s[changes[k1 - 1]] < 1.5 * median_gap)
      ++k1;
    const std::size_t run = k1 - k0;
    const double period =
        run > 1 ? (time_s[changes[k1 - 1]] - time_s[changes[k0]]) / static_cast<double>(run - 1)
                : p.period;
    double a = -std::numeric_limits<double>::infinity();
    for (std::size_t k = k0; k < k1; ++k) {
      const std::size_t i = changes[k];
      a = std::max(a, time_s[i - 1] - static_cast<double>(k - k0) * period);
    }
    for (std::size_t k = k0; k < k1; ++k)
      start_of[changes[k]] = a + static_cast<double>(k - k0) * period;
    k0 = k1;
  }
  // When each sample's setpoint took effect and the setpoint before it.
  p.change_time.assign(p.end, time_s[0] - 1.0);
  p.previous.assign(p.cmd.size() * p.end, 0.0);
  double since = time_s[0] - 1.0;
  for (std::size_t i = 0; i < p.end; ++i) {
    bool changed = false;
    for (std::size_t j = 0; j < p.cmd.size() && i > 0; ++j)
      changed = changed || (*p.cmd[j])[i] != (*p.cmd[j])[i - 1];
    if (changed) since = start_of[i];
    p.change_time[i] = since;
    for (std::size_t j = 0; j < p.cmd.size(); ++j) {
      const double before = i == 0    ? (*p.cmd[j])[0]
                            : changed ? (*p.cmd[j])[i - 1]
                                      : p.previous[j * p.end + i - 1];
      p.previous[j * p.end + i] = before;
    }
  }
  std::size_t used = 0;
  for (std::size_t i = 0; i < p.end; ++i) used += p.active[i] ? 1 : 0;

  const Fit all = fit(p, 0, p.end);
  if (all.at_bound) {
    return {std::nullopt,
            "servo fit: no bandwidth in [0.5, 2000] Hz explains the lag between "
            "the setpoints and the encoders (best " +
                format_number(all.omega / (2 * std::numbers::pi)) + " Hz at the edge)"};
  }
  const std::size_t half = p.end / 2;
  const Fit first = fit(p, 0, half, &all), second = fit(p, half, p.end, &all);
  // Least-squares std of ln ω from the residual and the response's sensitivity.
  std::vector<double> x0, x1;
  const double d = 1e-4;
  cost(p, all.omega, all.linear, 0, p.end, &x0);
  cost(p, all.omega * std::exp(d), all.linear, 0, p.end, &x1);
  double jj = 0.0, lag = 0.0;
  for (std::size_t j = 0; j < p.cmd.size(); ++j) {
    for (std::size_t i = 0; i < p.end; ++i) {
      if (!p.active[i]) continue;
      const double g = (x1[j * p.end + i] - x0[j * p.end + i]) / d;
      jj += g * g;
      const double l = (*p.cmd[j])[i] - (*p.enc[j])[i];
      lag += l * l;
    }
  }
  const double m = static_cast<double>(used * p.cmd.size());
  const double s2 = all.cost / std::max(1.0, m - 1.0);
  const double ls_std = jj > 0 ? std::sqrt(s2 / jj) * all.omega : 0.0;
  ServoEstimate e;
  e.bandwidth_hz = all.omega / (2 * std::numbers::pi);
  e.bandwidth_std_hz =
      std::max(ls_std, 0.5 * std::abs(first.omega - second.omega)) / (2 * std::numbers::pi);
  e.linear_interpolation = all.linear;
  e.command_period_s = p.period;
  e.residual_rms_rad = std::sqrt(all.cost / std::max(1.0, m));
  e.lag_rms_rad = std::sqrt(lag / std::max(1.0, m));
  e.samples = used;
  return {std::move(e), {}};
}

}  // namespace settle
