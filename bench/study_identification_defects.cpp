// Monte Carlo study of identification on the stops real arms make and the records real sensors
// give, against closed-form and simulated decays whose modes are known exactly.
//
//   build/bench/study_identification_defects [--trials N] [--seed S] [--data DIR] > study.md
//
// Cases (each trial draws its frequencies ±10 %, damping ratios ±20 % and phases anew):
//   sin2-stop   a single-mode structure (47 Hz, ζ 0.03) on a base that accelerates, cruises and
//               decelerates with sin² ramps into the ring-down (26.667 kHz, 1 s, 20 dB,
//               0.488 mg/LSB): the motion is 100 times the residual vibration;
//   scurve-stop 12 Hz, ζ 0.015, jerk-limited (trapezoidal acceleration) stop, 3 kHz, 2 s, 25 dB;
//   trap-stop   8 Hz, ζ 0.02, trapezoidal velocity (acceleration steps), 26.667 kHz, 1.5 s;
//   settling    12 Hz, ζ 0.02, the sin² stop followed by the servo's exponential settling
//               (time constant 40 ms) toward the target: the stop is not at rest;
//   next-move   the sin² stop of sin2-stop, 0.5 s of decay, then the next move starts;
//   close       8 Hz ζ 0.02 and 12 Hz ζ 0.01 (a factor 1.5), the upper 10 dB weaker, 3 kHz, 2 s;
//   weak-below  the same, the lower mode 10 dB weaker;
//   equal-8-13  8 Hz ζ 0.02 and 13 Hz ζ 0.01, both 0.3 g, 26.667 kHz, 2 s, 30 dB;
//   clipped     an impact from rest, 10 Hz ζ 0.02, its first peaks beyond the ±0.6 g range of
//               the sensor (3 kHz, 1.5 s);
//   quantised   10 Hz ζ 0.02, 0.05 g, on a converter with 2 mg steps and 0.5 mg noise.
// The structure's response to the base motion is integrated exactly (RK4, 4 steps per
// sample): after the motion ends it is a free decay with exactly the drawn modes.
//
// Per case and method: the share of trials that find the mode (within 10 % in frequency), and
// over those the bias, the ratio of the reported std to the observed RMS error, and the
// coverage of the 95 % interval (|error| ≤ 1.96 std), for frequency and damping.
//
// Split records: a synthetic drifting mode (frequency 1.3 % up and damping down threefold as
// the amplitude falls 80-fold, like the measured beams; 2048 Hz, 20 s) and, with --data, the
// measured cantilevers (DIR/free-decay/*.csv): the two halves of each record identified
// apart, the share agreeing within 3 combined standard deviations.
// Results: docs/identification.md.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "settle/identify.hpp"
#include "settle/io.hpp"

namespace {

using settle::IdentifiedMode;
using settle::IdentifyMethod;
using settle::IdentifyOptions;
using settle::IdentifyResult;

constexpr double kPi = std::numbers::pi;
constexpr double kLsb = 0.488e-3;

struct Truth {
  double frequency_hz, damping_ratio, amplitude;
};

// A structure of modes (each a single-degree-of-freedom oscillator of relative coordinate y,
// ÿ + 2ζω ẏ + ω² y = −p a_b) on a base of acceleration a_b: the accelerometer reads
// a_b + Σ ÿ. RK4 with the base acceleration held over each sample interval.
std::vector<double> base_excited(const std::vector<double>& base, double rate,
                                 const std::vector<Truth>& modes, const std::vector<double>& gain) {
  std::vector<double> out(base.size(), 0.0);
  const int sub = 4;
  const double h = 1.0 / (rate * sub);
  for (std::size_t k = 0; k < modes.size(); ++k) {
    const double w = 2.0 * kPi * modes[k].frequency_hz, z = modes[k].damping_ratio;
    double y = 0.0, v = 0.0;
    const auto acc = [&](double yy, double vv, double a) {
      return -gain[k] * a - 2.0 * z * w * vv - w * w * yy;
    };
    for (std::size_t i = 0; i < base.size(); ++i) {
      const double a = base[i];
      out[i] += acc(y, v, a) + (k == 0 ? a : 0.0);
      for (int s = 0; s < sub; ++s) {
        const double k1y = v, k1v = acc(y, v, a);
        const double k2y = v + 0.5 * h * k1v, k2v = acc(y + 0.5 * h * k1y, v + 0.5 * h * k1v, a);
        const double k3y = v + 0.5 * h * k2v, k3v = acc(y + 0.5 * h * k2y, v + 0.5 * h * k2v, a);
        const double k4y = v + h * k3v, k4v = acc(y + h * k3y, v + h * k3v, a);
        y += h / 6.0 * (k1y + 2.0 * k2y + 2.0 * k3y + k4y);
        v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
      }
    }
  }
  return out;
}

// One phase of a rest-to-rest move's acceleration [units of the signal], shape over s ∈ [0, 1].
double profile(const std::string& kind, double s) {
  if (s < 0.0 || s > 1.0) return 0.0;
  if (kind == "sin2") return std::pow(std::sin(kPi * s), 2);
  if (kind == "scurve") return std::clamp(std::min(s, 1.0 - s) / 0.25, 0.0, 1.0);
  return 1.0;  // trapezoidal velocity: acceleration steps
}

// Accelerate, cruise, decelerate (each phase `phase_s`, cruise 0.15 s) after `rest_s` at rest;
// returns the base acceleration at `rate` for `duration_s` and the time the motion ends.
std::vector<double> move_profile(const std::string& kind, double rate, double duration_s,
                                 double rest_s, double phase_s, double peak, double& stop_s) {
  const auto n = static_cast<std::size_t>(rate * duration_s);
  std::vector<double> a(n, 0.0);
  const double t1 = rest_s, t2 = t1 + phase_s, t3 = t2 + 0.15, t4 = t3 + phase_s;
  for (std::size_t i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) / rate;
    a[i] = peak * (profile(kind, (t - t1) / phase_s) - profile(kind, (t - t3) / phase_s));
    if (t >= t2 && t < t3) a[i] = 0.0;
  }
  stop_s = t4;
  return a;
}

// Offset, white noise of standard deviation `noise`, quantised to `lsb` (0: not), clipped at
// ±range (0: not).
std::vector<double> sensor(std::vector<double> x, double offset, double noise, double lsb,
                           double range, std::mt19937_64& rng) {
  std::normal_distribution<double> gauss(0.0, 1.0);
  for (double& v : x) {
    v += offset + noise * gauss(rng);
    if (range > 0.0) v = std::clamp(v, offset - range, offset + range);
    if (lsb > 0.0) v = std::round(v / lsb) * lsb;
  }
  return x;
}

double free_decay(const std::vector<Truth>& modes, const std::vector<double>& phase, double t) {
  double v = 0.0;
  for (std::size_t k = 0; k < modes.size(); ++k) {
    const double wn = 2.0 * kPi * modes[k].frequency_hz, z = modes[k].damping_ratio;
    v += modes[k].amplitude * std::exp(-z * wn * t) *
         std::cos(wn * std::sqrt(1.0 - z * z) * t + phase[k]);
  }
  return v;
}

struct Record {
  std::vector<double> x;
  double rate = 0.0;
  std::vector<Truth> truth;
};

struct Case {
  const char* name;
  std::function<Record(std::mt19937_64&)> make;
};

// The largest |x| after `from_s` over one period of the slowest mode: the residual vibration.
double residual_amplitude(const std::vector<double>& x, double rate, double from_s,
                          double period_s) {
  double a = 0.0;
  const auto i0 = static_cast<std::size_t>(from_s * rate);
  const auto i1 = std::min(x.size(), i0 + static_cast<std::size_t>(period_s * rate));
  for (std::size_t i = i0; i < i1; ++i) a = std::max(a, std::abs(x[i]));
  return a;
}

Record stop_case(std::mt19937_64& rng, const std::string& kind, double f, double z, double rate,
                 double duration, double phase_s, double peak, double snr_db, double lsb,
                 double settle_tau_s = 0.0, double next_move_after_s = 0.0) {
  std::uniform_real_distribution<double> uf(0.9, 1.1), uz(0.8, 1.2), up(0.8, 1.25);
  Record r;
  r.rate = rate;
  r.truth = {{f * uf(rng), z * uz(rng), 0.0}};
  double stop_s = 0.0;
  std::vector<double> base =
      move_profile(kind, rate, duration, 0.1, phase_s * up(rng), peak, stop_s);
  if (settle_tau_s > 0.0) {
    // The servo settles onto the target: x_b = −d e^{−t/τ}, a_b = −(d/τ²) e^{−t/τ}, at a tenth of
    // the deceleration.
    for (std::size_t i = 0; i < base.size(); ++i) {
      const double t = static_cast<double>(i) / rate - stop_s;
      if (t >= 0.0) base[i] += 0.1 * peak * std::exp(-t / settle_tau_s);
    }
  }
  if (next_move_after_s > 0.0) {
    double unused = 0.0;
    const std::vector<double> next =
        move_profile(kind, rate, duration, stop_s + next_move_after_s, phase_s, -peak, unused);
    for (std::size_t i = 0; i < base.size(); ++i) base[i] += next[i];
  }
  std::vector<double> x = base_excited(base, rate, r.truth, {1.0});
  const double amp =
      residual_amplitude(x, rate, stop_s + (settle_tau_s > 0.0 ? 4.0 * settle_tau_s : 0.0),
                         1.0 / r.truth[0].frequency_hz);
  const double noise = amp / std::sqrt(2.0 * std::pow(10.0, snr_db / 10.0));
  r.x = sensor(x, 0.98, noise, lsb, 0.0, rng);
  return r;
}

Record decay_case(std::mt19937_64& rng, std::vector<Truth> modes, double rate, double duration,
                  double snr_db, double lsb, double range = 0.0, double rest_s = 0.0,
                  double noise_abs = 0.0) {
  std::uniform_real_distribution<double> uf(0.9, 1.1), uz(0.8, 1.2), uphase(-kPi, kPi);
  Record r;
  r.rate = rate;
  const double scale = uf(rng);  // the modes move together: their spacing stays as designed
  std::vector<double> phase;
  for (Truth& m : modes) {
    m.frequency_hz *= scale * (1.0 + 0.02 * (uf(rng) - 1.0));
    m.damping_ratio *= uz(rng);
    phase.push_back(uphase(rng));
  }
  r.truth = modes;
  const auto n = static_cast<std::size_t>(rate * duration);
  std::vector<double> x(n);
  for (std::size_t i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) / rate - rest_s;
    x[i] = t < 0.0 ? 0.0 : free_decay(modes, phase, t);
  }
  double top = 0.0;
  for (const Truth& m : modes) top = std::max(top, m.amplitude);
  const double noise =
      noise_abs > 0.0 ? noise_abs : top / std::sqrt(2.0 * std::pow(10.0, snr_db / 10.0));
  r.x = sensor(x, 0.98, noise, lsb, range, rng);
  return r;
}

struct Stats {
  std::size_t trials = 0, found = 0;
  double df = 0, df2 = 0, dz = 0, dz2 = 0, sf2 = 0, sz2 = 0;
  std::size_t cover_f = 0, cover_z = 0;
  void add(const Truth& t, const IdentifiedMode& m) {
    ++found;
    const double ef = m.frequency_hz - t.frequency_hz, ez = m.damping_ratio - t.damping_ratio;
    df += ef / t.frequency_hz;
    df2 += ef * ef;
    dz += ez / t.damping_ratio;
    dz2 += ez * ez;
    sf2 += m.frequency_std_hz * m.frequency_std_hz;
    sz2 += m.damping_std * m.damping_std;
    cover_f += std::abs(ef) <= 1.96 * m.frequency_std_hz;
    cover_z += std::abs(ez) <= 1.96 * m.damping_std;
  }
};

const IdentifiedMode* match(const IdentifyResult& r, const Truth& t) {
  const IdentifiedMode* best = nullptr;
  for (const IdentifiedMode& m : r.modes) {
    const double d = std::abs(m.frequency_hz - t.frequency_hz);
    if (d < 0.1 * t.frequency_hz && (!best || d < std::abs(best->frequency_hz - t.frequency_hz)))
      best = &m;
  }
  return best;
}

void print_row(const char* name, const char* method, const char* mode, const Stats& s) {
  const double n = static_cast<double>(s.found);
  const double found = 100.0 * n / static_cast<double>(s.trials);
  if (s.found < 2) {
    std::printf("| %s | %s | %s | %.0f | – | – | – | – | – | – |\n", name, method, mode, found);
    return;
  }
  const double rf = std::sqrt(s.df2 / n), rz = std::sqrt(s.dz2 / n);
  std::printf("| %s | %s | %s | %.0f | %+.3f | %.2f | %.0f | %+.1f | %.2f | %.0f |\n", name, method,
              mode, found, 100.0 * s.df / n, std::sqrt(s.sf2 / n) / rf,
              100.0 * static_cast<double>(s.cover_f) / n, 100.0 * s.dz / n,
              std::sqrt(s.sz2 / n) / rz, 100.0 * static_cast<double>(s.cover_z) / n);
}

// A decay whose frequency rises and damping falls as its amplitude decays, like a real
// structure's: over the record f goes up by `rise` and ζ down `fall`-fold as the envelope falls.
std::vector<double> drifting_decay(double f0, double z0, double rate, double duration, double rise,
                                   double fall, double noise, std::mt19937_64& rng) {
  std::normal_distribution<double> gauss(0.0, 1.0);
  const auto n = static_cast<std::size_t>(rate * duration);
  std::vector<double> x(n);
  double a = 1.0, phase = 0.0;
  const double a_end = 1.0 / 80.0;
  for (std::size_t i = 0; i < n; ++i) {
    const double progress = std::clamp(std::log(a) / std::log(a_end), 0.0, 1.0);
    const double f = f0 * (1.0 + rise * progress);
    const double z = z0 * (1.0 - (1.0 - 1.0 / fall) * progress);
    x[i] = 0.45 + a * std::cos(phase) + noise * gauss(rng);
    phase += 2.0 * kPi * f / rate;
    a *= std::exp(-z * 2.0 * kPi * f / rate);
  }
  return x;
}

// The two halves of a record identified apart: |difference| / combined std of the dominant
// mode, for frequency and damping (−1 when a half finds nothing).
std::pair<double, double> halves(std::span<const double> t, std::span<const double> x,
                                 IdentifyMethod method) {
  IdentifyOptions a, b;
  a.method = b.method = method;
  const double mid = 0.5 * (t.front() + t.back());
  a.end_s = mid;
  b.start_s = mid;
  const IdentifyResult ra = settle::identify(t, x, a), rb = settle::identify(t, x, b);
  const IdentifiedMode *ma = ra.dominant(), *mb = rb.dominant();
  if (!ma || !mb) return {-1.0, -1.0};
  return {std::abs(ma->frequency_hz - mb->frequency_hz) /
              std::hypot(ma->frequency_std_hz, mb->frequency_std_hz),
          std::abs(ma->damping_ratio - mb->damping_ratio) /
              std::hypot(ma->damping_std, mb->damping_std)};
}

}  // namespace

int main(int argc, char** argv) {
  std::size_t trials = 200;
  std::uint64_t seed = 20261218;
  std::string data, dump, verbose;  // --verbose CASE: every trial of that case on stderr
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--trials") trials = std::strtoull(argv[i + 1], nullptr, 10);
    if (a == "--seed") seed = std::strtoull(argv[i + 1], nullptr, 10);
    if (a == "--data") data = argv[i + 1];
    if (a == "--dump") dump = argv[i + 1];
    if (a == "--verbose") verbose = argv[i + 1];
  }
  const std::vector<Case> cases = {
      {"sin2-stop",
       [](std::mt19937_64& g) {
         return stop_case(g, "sin2", 47.0, 0.03, 26667.0, 1.0, 0.15, 0.5, 20.0, kLsb);
       }},
      {"scurve-stop",
       [](std::mt19937_64& g) {
         return stop_case(g, "scurve", 12.0, 0.015, 3000.0, 2.0, 0.2, 0.5, 25.0, 0.0);
       }},
      {"trap-stop",
       [](std::mt19937_64& g) {
         return stop_case(g, "trap", 8.0, 0.02, 26667.0, 1.5, 0.2, 0.3, 20.0, kLsb);
       }},
      {"settling",
       [](std::mt19937_64& g) {
         return stop_case(g, "sin2", 12.0, 0.02, 3000.0, 2.0, 0.15, 0.5, 25.0, 0.0, 0.04);
       }},
      {"next-move",
       [](std::mt19937_64& g) {
         return stop_case(g, "sin2", 47.0, 0.03, 26667.0, 1.5, 0.15, 0.5, 20.0, kLsb, 0.0, 0.5);
       }},
      {"close",
       [](std::mt19937_64& g) {
         return decay_case(g, {{8.0, 0.02, 0.3}, {12.0, 0.01, 0.095}}, 3000.0, 2.0, 30.0, 0.0);
       }},
      {"weak-below",
       [](std::mt19937_64& g) {
         return decay_case(g, {{8.0, 0.02, 0.095}, {12.0, 0.01, 0.3}}, 3000.0, 2.0, 30.0, 0.0);
       }},
      {"equal-8-13",
       [](std::mt19937_64& g) {
         return decay_case(g, {{8.0, 0.02, 0.3}, {13.0, 0.01, 0.3}}, 26667.0, 2.0, 30.0, kLsb);
       }},
      {"clipped",
       [](std::mt19937_64& g) {
         return decay_case(g, {{10.0, 0.02, 1.0}}, 3000.0, 1.5, 30.0, kLsb, 0.6, 0.2);
       }},
      {"quantised",
       [](std::mt19937_64& g) {
         return decay_case(g, {{10.0, 0.02, 0.05}}, 3000.0, 1.5, 0.0, 2e-3, 0.0, 0.0, 0.5e-3);
       }},
  };
  if (!dump.empty()) {  // --dump CASE: the first record of a case as CSV, with its truth
    for (const Case& c : cases) {
      if (dump != c.name) continue;
      std::mt19937_64 rng(seed);
      const Record rec = c.make(rng);
      for (const Truth& t : rec.truth)
        std::printf("# truth %.6f Hz, zeta %.6f\n", t.frequency_hz, t.damping_ratio);
      std::printf("time_s,acc\n");
      for (std::size_t i = 0; i < rec.x.size(); ++i)
        std::printf("%.8f,%.8f\n", static_cast<double>(i) / rec.rate, rec.x[i]);
    }
    return 0;
  }
  std::printf("Monte Carlo: %zu trials per case, seed %llu.\n\n", trials,
              static_cast<unsigned long long>(seed));
  std::printf(
      "| case | method | mode | found %% | f bias %% | f std/RMSE | f 95 %% cover | ζ bias %% | ζ "
      "std/RMSE | ζ 95 %% cover |\n|---|---|---|---|---|---|---|---|---|---|\n");
  for (const Case& c : cases) {
    for (IdentifyMethod method : settle::kAllIdentifyMethods) {
      std::mt19937_64 rng(seed);  // the same records for every method
      std::vector<Stats> st;
      for (std::size_t k = 0; k < trials; ++k) {
        const Record rec = c.make(rng);
        if (st.empty()) st.resize(rec.truth.size());
        IdentifyOptions o;
        o.method = method;
        const IdentifyResult r = settle::identify(rec.x, rec.rate, o);
        for (std::size_t m = 0; m < rec.truth.size(); ++m) {
          ++st[m].trials;
          const IdentifiedMode* got = r.ok() ? match(r, rec.truth[m]) : nullptr;
          if (got) st[m].add(rec.truth[m], *got);
          if (verbose == c.name) {
            std::fprintf(stderr, "%s trial %zu mode %zu: start %.4f s, %s\n",
                         std::string(settle::to_string(method)).c_str(), k, m, r.segment.start_s,
                         got ? (std::to_string((got->frequency_hz - rec.truth[m].frequency_hz) /
                                               got->frequency_std_hz) +
                                " f-sigma, " +
                                std::to_string((got->damping_ratio - rec.truth[m].damping_ratio) /
                                               got->damping_std) +
                                " z-sigma")
                                   .c_str()
                             : r.message.c_str());
          }
        }
      }
      for (std::size_t m = 0; m < st.size(); ++m) {
        const std::string label = st.size() == 1 ? "1" : (m == 0 ? "lower" : "upper");
        print_row(c.name, std::string(settle::to_string(method)).c_str(), label.c_str(), st[m]);
      }
      std::fflush(stdout);
    }
  }

  std::printf(
      "\n### Split records: the two halves identified apart\n\n"
      "| record | method | halves | f within 3σ %% | ζ within 3σ %% | median f / ζ difference [σ] "
      "|\n"
      "|---|---|---|---|---|---|\n");
  const auto summarise = [](const char* name, IdentifyMethod method,
                            const std::vector<std::pair<double, double>>& z) {
    std::vector<double> zf, zz;
    std::size_t okf = 0, okz = 0, n = 0;
    for (const auto& [a, b] : z) {
      if (a < 0.0) continue;
      ++n;
      okf += a <= 3.0;
      okz += b <= 3.0;
      zf.push_back(a);
      zz.push_back(b);
    }
    if (n == 0) {
      std::printf("| %s | %s | 0 of %zu | – | – | – |\n", name,
                  std::string(settle::to_string(method)).c_str(), z.size());
      return;
    }
    std::sort(zf.begin(), zf.end());
    std::sort(zz.begin(), zz.end());
    std::printf("| %s | %s | %zu of %zu | %.0f | %.0f | %.1f / %.1f |\n", name,
                std::string(settle::to_string(method)).c_str(), n, z.size(),
                100.0 * static_cast<double>(okf) / static_cast<double>(n),
                100.0 * static_cast<double>(okz) / static_cast<double>(n), zf[n / 2], zz[n / 2]);
  };
  const std::size_t drift_trials = std::max<std::size_t>(trials / 10, 5);
  for (IdentifyMethod method : settle::kAllIdentifyMethods) {
    std::mt19937_64 rng(seed + 1);
    std::vector<std::pair<double, double>> z;
    for (std::size_t k = 0; k < drift_trials; ++k) {
      const std::vector<double> x =
          drifting_decay(7.85, 0.009, 2048.0, 20.0, 0.013, 3.0, 0.01, rng);
      std::vector<double> t(x.size());
      for (std::size_t i = 0; i < t.size(); ++i) t[i] = static_cast<double>(i) / 2048.0;
      z.push_back(halves(t, x, method));
    }
    summarise("drifting (synthetic)", method, z);
  }
  if (!data.empty()) {
    for (const char* beam : {"cantilever_steel_2048hz.csv", "cantilever_aluminium_2048hz.csv"}) {
      const std::filesystem::path file = std::filesystem::path(data) / "free-decay" / beam;
      if (!std::filesystem::exists(file)) continue;
      const settle::CsvTable table = settle::read_csv(file.string());
      for (IdentifyMethod method : settle::kAllIdentifyMethods) {
        std::vector<std::pair<double, double>> z;
        for (const char* ch : {"acc_1", "acc_2"})
          z.push_back(halves(table.column("time_s"), table.column(ch), method));
        summarise(beam, method, z);
      }
    }
  }
  return 0;
}
