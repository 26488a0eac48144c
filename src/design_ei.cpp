// The extra-insensitive family (EI, 2-hump EI, 3-hump EI) solved exactly with damping.
//
// An m-hump EI has n = m + 2 impulses. Its defining constraints, with frequencies as ratios
// r = f / f_n and times in units of 1/f_n:
//   ΣA = 1;
//   zero vibration (real and imaginary part of the vibration vector) at m + 1 frequencies;
//   at m frequencies a hump: V = vtol and dV/dr = 0;
//   the middle feature — the hump for odd m, a zero for even m — pinned at r = 1.
// Unknowns: n amplitudes, n − 1 times, and the free zero and hump frequencies; the counts
// match (7, 11, 15 for m = 1, 2, 3). Newton's method with a line search solves them from a
// seed: Singhose's 1997 curve fit for m = 1, the undamped closed forms with damped times and
// geometric amplitude decay for m = 2, 3; if that fails, continuation in ζ from ζ = 0.

#include <Eigen/Dense>
#include <cmath>
#include <complex>

#include "design_checks.hpp"
#include "settle/design.hpp"
#include "settle/error.hpp"
#include "settle/robustness.hpp"

namespace settle {
namespace {

using Complex = std::complex<double>;
constexpr double kPi = std::numbers::pi;

struct Problem {
  int humps = 1;
  double zeta = 0.0;
  double vtol = 0.05;
  int n = 3;           // impulses
  int free_zeros = 2;  // zero frequencies that are unknowns
  int free_humps = 0;  // hump frequencies that are unknowns

  explicit Problem(int m, double z, double v) : humps(m), zeta(z), vtol(v), n(m + 2) {
    const bool middle_hump = m % 2 == 1;
    free_zeros = middle_hump ? m + 1 : m;
    free_humps = middle_hump ? m - 1 : m;
  }
  [[nodiscard]] int unknowns() const { return n + (n - 1) + free_zeros + free_humps; }

  // Columns of x: amplitudes [0, n), times t_1..t_{n−1} [n, 2n−1), free zero frequencies,
  // then free hump frequencies.
  [[nodiscard]] int time_col(int i) const { return n + i - 1; }
  [[nodiscard]] int zero_col(int j) const { return 2 * n - 1 + j; }
  [[nodiscard]] int hump_col(int j) const { return 2 * n - 1 + free_zeros + j; }

  // At ratio r: P = Σ A_i E_i, P' = dP/dr, P'' = d²P/dr² with E_i = exp(c r (t_i − t_n)),
  // and the gradients of P and P' with respect to the amplitudes and times.
  struct Eval {
    Complex p, dp, ddp;
    Complex grad_p[2 * 5 - 1], grad_dp[2 * 5 - 1];  // n ≤ 5 impulses
  };

  void evaluate(const Eigen::VectorXd& x, double r, Eval& e) const {
    const Complex c = 2.0 * kPi * Complex(zeta, std::sqrt(1.0 - zeta * zeta));
    const double tn = x(time_col(n - 1));
    e.p = e.dp = e.ddp = 0.0;
    Complex sum_last_p = 0.0, sum_last_dp = 0.0;  // contributions to ∂/∂t_n
    for (int i = 0; i < n; ++i) {
      const double d = i == 0 ? -tn : x(time_col(i)) - tn;
      const Complex ei = std::exp(c * (r * d));
      const double a = x(i);
      e.p += a * ei;
      e.dp += a * c * d * ei;
      e.ddp += a * c * c * d * d * ei;
      e.grad_p[i] = ei;
      e.grad_dp[i] = c * d * ei;
      if (i > 0 && i < n - 1) {
        e.grad_p[time_col(i)] = a * ei * c * r;
        e.grad_dp[time_col(i)] = a * c * ei * (1.0 + c * r * d);
      }
      if (i < n - 1) {
        sum_last_p -= a * ei * c * r;
        sum_last_dp -= a * c * ei * (1.0 + c * r * d);
      }
    }
    e.grad_p[time_col(n - 1)] = sum_last_p;
    e.grad_dp[time_col(n - 1)] = sum_last_dp;
  }

  // Residuals f and their Jacobian; `free_col` is the column of the feature's frequency when
  // it is an unknown, −1 when pinned at r = 1.
  void residual(const Eigen::VectorXd& x, Eigen::VectorXd& f, Eigen::MatrixXd* jac) const {
    const int u = unknowns();
    f.resize(u);
    if (jac) jac->setZero(u, u);
    int row = 0;
    f(row) = x.head(n).sum() - 1.0;
    if (jac) jac->row(row).head(n).setOnes();
    ++row;
    const bool middle_hump = humps % 2 == 1;
    const int shaper_cols = 2 * n - 1;
    Eval e;
    auto zero_rows = [&](double r, int free_col) {
      evaluate(x, r, e);
      f(row) = e.p.real();
      f(row + 1) = e.p.imag();
      if (jac) {
        for (int k = 0; k < shaper_cols; ++k) {
          (*jac)(row, k) = e.grad_p[k].real();
          (*jac)(row + 1, k) = e.grad_p[k].imag();
        }
        if (free_col >= 0) {
          (*jac)(row, free_col) = e.dp.real();
          (*jac)(row + 1, free_col) = e.dp.imag();
        }
      }
      row += 2;
    };
    auto hump_rows = [&](double r, int free_col) {
      evaluate(x, r, e);
      const double mag = std::max(std::abs(e.p), 1e-300);
      const double slope = (std::conj(e.p) * e.dp).real() / mag;
      f(row) = mag - vtol;
      f(row + 1) = slope;
      if (jac) {
        auto fill = [&](int col, Complex dp_dx, Complex ddp_dx) {
          const double dmag = (std::conj(e.p) * dp_dx).real() / mag;
          (*jac)(row, col) = dmag;
          (*jac)(row + 1, col) =
              (std::conj(dp_dx) * e.dp + std::conj(e.p) * ddp_dx).real() / mag - slope * dmag / mag;
        };
        for (int k = 0; k < shaper_cols; ++k) fill(k, e.grad_p[k], e.grad_dp[k]);
        if (free_col >= 0) fill(free_col, e.dp, e.ddp);
      }
      row += 2;
    };
    for (int j = 0; j < free_zeros; ++j) zero_rows(x(zero_col(j)), zero_col(j));
    if (!middle_hump) zero_rows(1.0, -1);
    for (int j = 0; j < free_humps; ++j) hump_rows(x(hump_col(j)), hump_col(j));
    if (middle_hump) hump_rows(1.0, -1);
  }

  // Zero and hump frequencies (ratios) in ascending order, the pinned one included.
  void features(const Eigen::VectorXd& x, std::vector<double>& zeros,
                std::vector<double>& hump_freqs) const {
    zeros.assign(x.data() + zero_col(0), x.data() + zero_col(0) + free_zeros);
    hump_freqs.assign(x.data() + hump_col(0), x.data() + hump_col(0) + free_humps);
    (humps % 2 == 1 ? hump_freqs : zeros).push_back(1.0);
    std::sort(zeros.begin(), zeros.end());
    std::sort(hump_freqs.begin(), hump_freqs.end());
  }
};

// Undamped closed forms (Singhose, Seering & Singer 1994, 1997) with the frequencies of their zeros
// and humps.
struct Seed {
  std::vector<double> amplitudes, times, zeros, hump_freqs;
};

Seed undamped_seed(int m, double v) {
  Seed s;
  if (m == 1) {
    s.amplitudes = {(1 + v) / 4, (1 - v) / 2, (1 + v) / 4};
    s.times = {0, 0.5, 1};
    const double rl = std::acos(-s.amplitudes[1] / (2 * s.amplitudes[0])) / kPi;
    s.zeros = {rl, 2 - rl};
    s.hump_freqs = {1};
  } else if (m == 2) {
    const double x = std::cbrt(v * v * (std::sqrt(1 - v * v) + 1));
    const double a1 = (3 * x * x + 2 * x + 3 * v * v) / (16 * x);
    s.amplitudes = {a1, 0.5 - a1, 0.5 - a1, a1};
    s.times = {0, 0.5, 1, 1.5};
    // |P| ∝ |2c(A1(4c² − 3) + A2)| with c = cos(πr/2).
    const double q = (3 * a1 - (0.5 - a1)) / (4 * a1);
    auto r_of = [](double c) { return 2 * std::acos(c) / kPi; };
    s.zeros = {r_of(std::sqrt(q)), 1, r_of(-std::sqrt(q))};
    s.hump_freqs = {r_of(std::sqrt(q / 3)), r_of(-std::sqrt(q / 3))};
  } else {
    const double a1 = (1 + 3 * v + 2 * std::sqrt(2 * (v * v + v))) / 16;
    const double a2 = (1 - v) / 4;
    s.amplitudes = {a1, a2, 1 - 2 * (a1 + a2), a2, a1};
    s.times = {0, 0.5, 1, 1.5, 2};
    // |P| ∝ |4A1c² + 2A2c + (A3 − 2A1)| with c = cos(πr).
    const double a3 = s.amplitudes[2];
    const double disc = std::sqrt(std::max(0.0, 4 * a2 * a2 - 16 * a1 * (a3 - 2 * a1)));
    const double c1 = (-2 * a2 + disc) / (8 * a1), c2 = (-2 * a2 - disc) / (8 * a1);
    const double u1 = std::acos(std::clamp(c1, -1.0, 1.0)) / kPi;
    const double u2 = std::acos(std::clamp(c2, -1.0, 1.0)) / kPi;
    s.zeros = {u1, u2, 2 - u2, 2 - u1};
    const double uh = std::acos(std::clamp(-a2 / (4 * a1), -1.0, 1.0)) / kPi;
    s.hump_freqs = {uh, 1, 2 - uh};
  }
  return s;
}

Eigen::VectorXd pack(const Problem& pr, const Seed& s) {
  Eigen::VectorXd x(pr.unknowns());
  int k = 0;
  for (double a : s.amplitudes) x(k++) = a;
  for (std::size_t i = 1; i < s.times.size(); ++i) x(k++) = s.times[i];
  for (double r : s.zeros) {
    if (pr.humps % 2 == 0 && r == 1.0) continue;  // pinned
    x(k++) = r;
  }
  for (double r : s.hump_freqs) {
    if (pr.humps % 2 == 1 && r == 1.0) continue;  // pinned
    x(k++) = r;
  }
  return x;
}

// Seed at damping ζ: times stretched to the damped period, amplitudes decayed geometrically
// by K per half period (exact for the ZV family, close for EI); for m = 1 the published fit.
Seed damped_seed(int m, double zeta, double v) {
  Seed s = undamped_seed(m, v);
  const double stretch = 1.0 / std::sqrt(1.0 - zeta * zeta);
  if (m == 1) {
    const double z = zeta;
    const double a1 = 0.249684 + 0.249623 * v + 0.800081 * z + 1.23328 * v * z + 0.495987 * z * z +
                      3.17316 * v * z * z;
    const double a3 = 0.251489 + 0.21474 * v - 0.832493 * z + 1.41498 * v * z + 0.851806 * z * z -
                      4.90094 * v * z * z;
    const double t2 = 0.499899 + 0.461586 * v * z + 4.26169 * v * z * z + 1.75601 * v * z * z * z +
                      8.57843 * v * v * z - 108.644 * v * v * z * z + 336.989 * v * v * z * z * z;
    s.amplitudes = {a1, 1 - a1 - a3, a3};
    s.times = {0, t2 * stretch, stretch};
    return s;
  }
  const double k = std::exp(-zeta * kPi * stretch);
  double sum = 0.0;
  for (std::size_t i = 0; i < s.amplitudes.size(); ++i) {
    s.amplitudes[i] *= std::pow(k, static_cast<double>(i));
    sum += s.amplitudes[i];
  }
  for (double& a : s.amplitudes) a /= sum;
  for (double& t : s.times) t *= stretch;
  return s;
}

bool plausible(const Problem& pr, const Eigen::VectorXd& x) {
  if (!x.allFinite()) return false;
  double prev = 0.0;
  for (int i = 1; i < pr.n; ++i) {
    if (!(x(pr.n + i - 1) > prev)) return false;
    prev = x(pr.n + i - 1);
  }
  for (int i = 0; i < pr.n; ++i) {
    if (!(x(i) > 0.0)) return false;
  }
  std::vector<double> zeros, humps;
  pr.features(x, zeros, humps);
  // Zeros and humps must alternate: zero, hump, zero, …, zero.
  for (std::size_t i = 0; i < humps.size(); ++i) {
    if (!(zeros[i] > 0.0 && zeros[i] < humps[i] && humps[i] < zeros[i + 1])) return false;
  }
  return true;
}

bool newton(const Problem& pr, Eigen::VectorXd& x) {
  Eigen::VectorXd f, ft;
  Eigen::MatrixXd jac;
  pr.residual(x, f, &jac);
  double norm = f.norm();
  for (int iter = 0; iter < 60; ++iter) {
    if (f.lpNorm<Eigen::Infinity>() < 1e-14) return plausible(pr, x);
    const Eigen::VectorXd dx = jac.partialPivLu().solve(-f);
    if (!dx.allFinite()) return false;
    double step = 1.0;
    bool improved = false;
    for (int ls = 0; ls < 30; ++ls, step *= 0.5) {
      const Eigen::VectorXd trial = x + step * dx;
      pr.residual(trial, ft, nullptr);
      if (ft.allFinite() && ft.norm() < norm) {
        x = trial;
        norm = ft.norm();
        improved = true;
        break;
      }
    }
    if (!improved) break;
    pr.residual(x, f, &jac);
  }
  return f.lpNorm<Eigen::Infinity>() < 1e-12 && plausible(pr, x);
}

}  // namespace

Shaper ei_family(const Mode& mode, int humps, double vtol, double sample_rate_hz) {
  detail::check_design_mode(mode, sample_rate_hz);
  if (humps < 1 || humps > 3) {
    throw InvalidArgument("hump count " + std::to_string(humps) +
                          " of the EI family must be 1, 2 or 3");
  }
  const char* const names[] = {"ei", "ei2", "ei3"};
  detail::check_vtol(vtol, names[humps - 1]);
  const double zeta = mode.damping_ratio;
  Eigen::VectorXd x;
  bool ok = false;
  {
    const Problem pr(humps, zeta, vtol);
    x = pack(pr, damped_seed(humps, zeta, vtol));
    ok = newton(pr, x);
  }
  // Continuation in ζ from the undamped closed form when the direct seed is too far off:
  // adaptive steps, halved on failure, because near the family's damping limit the outermost
  // zero runs away quickly (ei3 at V = 5 %: r = 1.8 at ζ = 0.2, 6.9 at ζ = 0.3).
  if (!ok && zeta > 0.0) {
    x = pack(Problem(humps, 0.0, vtol), undamped_seed(humps, vtol));
    double done = 0.0, step = zeta / 4;
    while (done < zeta && step > zeta * 1e-4) {
      const double next = std::min(zeta, done + step);
      Eigen::VectorXd trial = x;
      if (newton(Problem(humps, next, vtol), trial)) {
        x = trial;
        done = next;
        step *= 1.5;
      } else {
        step *= 0.5;
      }
    }
    ok = done >= zeta;
  }
  if (!ok) {
    throw NoResult(
        std::string(names[humps - 1]) + " shaper for the mode " + format_number(mode.frequency_hz) +
        " Hz, ζ = " + format_number(mode.damping_ratio) + " with vtol " + format_number(vtol) +
        " has no solution with positive impulses (the constraints could not be met)");
  }
  const int n = humps + 2;
  std::vector<Impulse> impulses;
  for (int i = 0; i < n; ++i) {
    impulses.push_back({(i == 0 ? 0.0 : x(n + i - 1)) / mode.frequency_hz, x(i)});
  }
  // Newton leaves ΣA = 1 to ~1e-15; make it exact for validate().
  double sum = 0.0;
  for (const Impulse& p : impulses) sum += p.amplitude;
  for (Impulse& p : impulses) p.amplitude /= sum;
  Shaper s = make_shaper(names[humps - 1], {mode}, std::move(impulses));
  if (!(sample_rate_hz > 0.0)) return s;
  Shaper grid = discretize(s, mode, sample_rate_hz);
  // On a coarse grid the split keeps P(f_n) but reshapes the humps (a 7 Hz mode at 33 Hz
  // reaches V = 6.7 % inside the 5 % band). When the grid shaper misses the continuous band by
  // more than 1 %, the band is what the user asked for: design the SI over it on the grid.
  // Measured over ei/ei2/ei3, ζ ∈ [0, 0.2]: the worst overshoot is 41 % at 6 samples per
  // period, 3.8 % at 20, 0.9 % at 40 and 0.6 % at 50, so from 50 samples per period on the
  // check is skipped (it costs ~100 µs, twenty EI solves).
  if (sample_rate_hz >= 50.0 * mode.frequency_hz) return grid;
  const InsensitivityBand band = insensitivity_band(s, mode, vtol);
  const double high_hz = std::min(band.high_hz, 0.5 * sample_rate_hz * (1.0 - 1e-3));
  constexpr int kChecks = 400;  // ≥ 1000 points per 1/T over a band of width ≤ 0.4/T
  double worst = 0.0;
  for (int i = 0; i <= kChecks; ++i) {
    const double f = band.low_hz + (high_hz - band.low_hz) * i / kChecks;
    worst = std::max(worst, residual_vibration(grid, Mode{f, zeta}));
  }
  if (worst <= vtol * 1.01) return grid;
  Shaper robust = si(SiSpec{{{band.low_hz, high_hz, zeta, zeta}}, vtol, sample_rate_hz});
  robust.name = grid.name;
  robust.modes = grid.modes;
  return robust;
}

Shaper ei(const Mode& mode, double vtol, double sample_rate_hz) {
  return ei_family(mode, 1, vtol, sample_rate_hz);
}
Shaper ei2(const Mode& mode, double vtol, double sample_rate_hz) {
  return ei_family(mode, 2, vtol, sample_rate_hz);
}
Shaper ei3(const Mode& mode, double vtol, double sample_rate_hz) {
  return ei_family(mode, 3, vtol, sample_rate_hz);
}

Shaper ei_curve_fit(const Mode& mode, double vtol) {
  detail::check_design_mode(mode, 0.0);
  detail::check_vtol(vtol, "ei curve fit");
  const Seed s = damped_seed(1, mode.damping_ratio, vtol);
  std::vector<Impulse> impulses;
  for (int i = 0; i < 3; ++i) impulses.push_back({s.times[i] / mode.frequency_hz, s.amplitudes[i]});
  return make_shaper("ei-fit", {mode}, std::move(impulses));
}

}  // namespace settle
