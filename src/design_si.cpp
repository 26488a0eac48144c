// Specified-insensitivity (SI) shapers: the shortest positive shaper whose residual vibration
// stays ≤ vtol over every frequency band and damping range of a specification.
//
// For impulses on a fixed uniform grid t_k = k·h, k = 0…N (the command rate's samples, or in
// continuous time N = 60 intervals over a length L), the vibration vector at (f, ζ) is linear
// in the amplitudes, P(f, ζ) = Σ A_k e^{(σ + iω_d)(t_k − t_N)}, so for fixed N the set of
// shapers with |P| ≤ vtol everywhere is convex (a second-order cone per frequency). We solve
//   minimise  t   subject to  Re(e^{−iθ} P(f, ζ)) ≤ t  for every cut (f, ζ, θ),
//                             ΣA = 1,  A ≥ 0,
// a linear program whose cuts are the half-planes tangent to the circle |P| = t. Cuts are
// added where they are needed (Kelley's cutting planes): solve, scan V over every band and
// damping densely, refine each local maximum, add the tangent half-plane at the actual
// direction of P there, re-solve from the previous basis (dual simplex). The LP optimum is a
// lower bound on the best worst-case V at that length (the cuts relax the true constraint), and
// the scanned maximum of the current solution an upper bound, so a length is proven infeasible
// when the lower bound exceeds vtol and proven feasible when the scan stays within
// vtol·(1 + 1e-7). Feasibility is monotone in N (a shaper padded with a leading zero sample has
// the same residual), so a bracketing search on N (regula falsi on log V, see si()) gives the
// shortest grid shaper; at that length the cuts continue until the bounds meet, which returns
// the most robust of the shortest shapers.
//
// LP solver: our own dense dual simplex (DenseLp below). COIN-OR CLP (EPL-2.0, Debian
// coinor-libclp-dev) was built and measured in its place: same shapers, but 3-30x slower on
// these small dense LPs (its per-solve set-up dominates), see docs/shapers.md.

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>
#include <string>
#include <vector>

#include "design_checks.hpp"
#include "settle/design.hpp"
#include "settle/error.hpp"

namespace settle {
namespace {

using Complex = std::complex<double>;
constexpr double kTwoPi = 2.0 * std::numbers::pi;
// A shaper is accepted when its worst residual is within this relative margin of vtol (ten
// times tighter than the 1e-6 the tests allow, for maxima a scan might refine differently).
constexpr double kAccept = 1e-7;
// Intervals of the continuous-time grid: divisible by 2 and 3 so that the EI family's times
// (multiples of τ/2 over τ, 1.5τ or 2τ) are on it.
constexpr int kContinuousIntervals = 60;
// The search gives up beyond this many periods of the lowest band frequency, or samples.
constexpr double kMaxPeriods = 20.0;
constexpr int kMaxSamples = 4096;
// Scan density: frequency points per 1/T, T the shaper's length (V(f) varies on that scale).
constexpr int kScanDensity = 24;
constexpr int kMaxCutRounds = 200;

// The work one design may take, in multiply-adds of the LP (pivots and refactorisations);
// an evaluation of V at one impulse in a scan (a complex exponential) counts as kScanCost of
// them, about their ratio of run times on x86-64. A design stopped at 1e10 has run 2 to 5 s
// (docs/shapers.md); a 20 % band takes < 1e7. Counted, not timed, so that a design refused on
// one machine is refused on every machine.
constexpr double kMaxWork = 1e10;
constexpr double kScanCost = 100.0;

struct Budget {
  double used = 0.0;
  void charge(double units) {
    used += units;
    if (used > kMaxWork) {
      throw NoResult(
          "si: this specification needs more work than a design may take (more than " +
          format_number(kMaxWork) +
          " operations of the linear program and its residual scans); narrow the bands, raise "
          "the tolerance or design at a lower sample rate");
    }
  }
};

// One half-plane of the LP: Re(e^{−iθ} P(f, ζ)) ≤ t. Independent of the grid, so the cuts
// found at one length are reused at the next.
struct Cut {
  double frequency_hz = 0.0;
  double damping_ratio = 0.0;
  double theta = 0.0;
};

// A candidate shaper during the solve: impulses as (delay before the last sample [s], ≤ 0;
// amplitude), only the nonzero ones.
struct Train {
  std::vector<double> lag_s;
  std::vector<double> amplitude;
};

Complex vibration(const Train& train, double frequency_hz, double zeta) {
  const double w = kTwoPi * frequency_hz;
  const double sigma = zeta * w;
  const double wd = w * std::sqrt(1.0 - zeta * zeta);
  Complex p = 0.0;
  for (std::size_t k = 0; k < train.lag_s.size(); ++k) {
    const double lag = train.lag_s[k];
    p += train.amplitude[k] * std::exp(sigma * lag) *
         Complex(std::cos(wd * lag), std::sin(wd * lag));
  }
  return p;
}

// Brent's minimiser (golden section with parabolic steps) turned to maximise g on [a, b],
// starting from x0 inside. Returns the argmax; `best` receives g there.
template <class G>
double brent_max(const G& g, double a, double b, double x0, double g0, double& best) {
  constexpr double kGolden = 0.3819660112501051;
  const double tol = 1e-10 * std::max(std::abs(a), std::abs(b)) + 1e-300;
  double x = x0, w = x0, v = x0;
  double fx = -g0, fw = fx, fv = fx;
  double d = 0.0, e = 0.0;
  for (int iter = 0; iter < 60; ++iter) {
    const double m = 0.5 * (a + b);
    const double tol2 = 2.0 * tol;
    if (std::abs(x - m) <= tol2 - 0.5 * (b - a)) break;
    bool golden = true;
    if (std::abs(e) > tol) {
      double r = (x - w) * (fx - fv);
      double q = (x - v) * (fx - fw);
      double p = (x - v) * q - (x - w) * r;
      q = 2.0 * (q - r);
      if (q > 0.0) p = -p;
      q = std::abs(q);
      if (std::abs(p) < std::abs(0.5 * q * e) && p > q * (a - x) && p < q * (b - x)) {
        e = d;
        d = p / q;
        const double u = x + d;
        if (u - a < tol2 || b - u < tol2) d = x < m ? tol : -tol;
        golden = false;
      }
    }
    if (golden) {
      e = (x < m ? b : a) - x;
      d = kGolden * e;
    }
    const double u = std::abs(d) >= tol ? x + d : x + (d > 0 ? tol : -tol);
    const double fu = -g(u);
    if (fu <= fx) {
      (u < x ? b : a) = x;
      v = w, fv = fw, w = x, fw = fx, x = u, fx = fu;
    } else {
      (u < x ? a : b) = u;
      if (fu <= fw || w == x) {
        v = w, fv = fw, w = u, fw = fu;
      } else if (fu <= fv || v == x || v == w) {
        v = u, fv = fu;
      }
    }
  }
  best = -fx;
  return x;
}

// A refined local maximum of V over a band and its damping range.
struct Peak {
  double frequency_hz = 0.0;
  double damping_ratio = 0.0;
  double v = 0.0;
  Complex p;
};

// Scans V of `train` (length `duration_s`) over every band on a grid of `density` points per
// 1/duration in frequency (and a matching grid in damping), refines every grid maximum at or
// above `floor` by coordinate-wise Brent searches, and returns the largest V found. Band edges
// and damping ends are grid points, so maxima on the boundary are found as well.
double scan(const Train& train, const std::vector<SiBand>& bands, double duration_s, int density,
            double floor, std::vector<Peak>& peaks, Budget* budget = nullptr) {
  peaks.clear();
  double worst = 0.0;
  std::vector<double> grid;
  for (const SiBand& band : bands) {
    const double span = band.high_hz - band.low_hz;
    const int nf = std::max(9, static_cast<int>(std::ceil(span * duration_s * density)) + 1);
    // |P| changes by a factor e^{Δζ·ω·lag} with the damping, lag ∈ [−T, 0]: the same number
    // of points per unit of ω·T·Δζ as per unit of f·T.
    const double zspan = band.damping_high - band.damping_low;
    const int nz = zspan > 0.0
                       ? std::max(3, static_cast<int>(std::ceil(zspan * kTwoPi * band.high_hz *
                                                                duration_s * density / kTwoPi)) +
                                         1)
                       : 1;
    auto f_at = [&](int i) { return band.low_hz + span * i / (nf - 1); };
    auto z_at = [&](int j) {
      return nz == 1 ? band.damping_low : band.damping_low + zspan * j / (nz - 1);
    };
    if (budget) {
      budget->charge(kScanCost * nf * nz * static_cast<double>(train.lag_s.size()));
    }
    grid.assign(static_cast<std::size_t>(nf * nz), 0.0);
    for (int j = 0; j < nz; ++j) {
      for (int i = 0; i < nf; ++i) {
        grid[j * nf + i] = std::abs(vibration(train, f_at(i), z_at(j)));
        worst = std::max(worst, grid[j * nf + i]);
      }
    }
    // Coarse grid values can sit ~1 % below the refined maximum (spacing 1/(density·T)).
    const double candidate_floor = floor * (1.0 - 0.05);
    for (int j = 0; j < nz; ++j) {
      for (int i = 0; i < nf; ++i) {
        const double g = grid[j * nf + i];
        if (g < candidate_floor) continue;
        if ((i > 0 && grid[j * nf + i - 1] > g) || (i + 1 < nf && grid[j * nf + i + 1] > g) ||
            (j > 0 && grid[(j - 1) * nf + i] > g) || (j + 1 < nz && grid[(j + 1) * nf + i] > g))
          continue;
        // Skip the second of two equal neighbours (a flat top), keep the first.
        if ((i > 0 && grid[j * nf + i - 1] == g) || (j > 0 && grid[(j - 1) * nf + i] == g))
          continue;
        double f = f_at(i), z = z_at(j), v = g;
        const double f_lo = f_at(std::max(0, i - 1)), f_hi = f_at(std::min(nf - 1, i + 1));
        const double z_lo = z_at(std::max(0, j - 1)), z_hi = z_at(std::min(nz - 1, j + 1));
        double evaluations = 0.0;
        for (int sweep = 0; sweep < 12; ++sweep) {
          const double before = v;
          f = brent_max([&](double x) { return ++evaluations, std::abs(vibration(train, x, z)); },
                        f_lo, f_hi, f, v, v);
          if (nz > 1) {
            z = brent_max([&](double x) { return ++evaluations, std::abs(vibration(train, f, x)); },
                          z_lo, z_hi, z, v, v);
          }
          if (nz == 1 || v - before <= 1e-15) break;
        }
        if (budget)
          budget->charge(kScanCost * evaluations * static_cast<double>(train.lag_s.size()));
        worst = std::max(worst, v);
        if (v >= floor) peaks.push_back({f, z, v, vibration(train, f, z)});
      }
    }
  }
  return worst;
}

// The LP of one grid: columns A_0…A_N and t, row 0 is ΣA = 1, every further row a cut
// Σ_k Re(e^{−iθ} e^{(σ+iω_d)(k−N)h}) A_k − t ≤ 0. A dense dual simplex built for its shape: few
// rows (ΣA = 1 and tens of cuts), up to a few thousand columns, every cut row dense. The basis
// inverse is kept explicitly (m × m) and refactored every 50 pivots. Adding a cut keeps the basis
// dual feasible (its slack enters the basis), so each re-solve continues from the last optimum. The
// costs of A_1…A_N are perturbed by < 2e-11 to break the massive dual degeneracy of a zero-cost
// simplex (anti-cycling); bound() subtracts the perturbation so it stays a bound.
class DenseLp {
 public:
  DenseLp(double h_s, int n, Budget& budget) : budget_(budget), h_s_(h_s), n_(n), cols_(n + 2) {
    cost_.assign(static_cast<std::size_t>(cols_), 0.0);
    for (int k = 1; k <= n; ++k) {
      const double frac = std::fmod(k * 0.6180339887498949, 1.0);
      cost_[static_cast<std::size_t>(k)] = kPerturbation * (1.0 + frac);
    }
    cost_.back() = 1.0;
    rows_.assign(static_cast<std::size_t>(cols_), 1.0);  // row 0: ΣA = 1 (t has 0)
    rows_.back() = 0.0;
    m_ = 1;
    head_ = {0};  // A_0 basic in row 0
    binv_ = {1.0};
    xb_ = {1.0};
    basic_.assign(static_cast<std::size_t>(cols_), false);
    basic_[0] = true;
    reduced_.assign(cost_.begin(), cost_.end());
    reduced_[0] = 0.0;
  }

  void add(const std::vector<Cut>& cuts, std::size_t from) {
    for (std::size_t r = from; r < cuts.size(); ++r) add_row(cuts[r]);
  }

  bool solve() {
    const int max_iter = 20 * (m_ + cols_) + 1000;
    for (int iter = 0; iter < max_iter; ++iter) {
      // α over every column, then the pivot's two m × m updates.
      budget_.charge(static_cast<double>(m_) * (cols_ + 3.0 * m_));
      if (since_refactor_ >= 50 && !refactor()) return false;
      // Leaving row: the most negative basic value.
      int r = -1;
      double most = -1e-13;
      for (int i = 0; i < m_; ++i) {
        if (xb_[static_cast<std::size_t>(i)] < most) most = xb_[static_cast<std::size_t>(i)], r = i;
      }
      if (r < 0) {  // optimal
        x_.assign(static_cast<std::size_t>(cols_), 0.0);
        for (int i = 0; i < m_; ++i) {
          const int j = head_[static_cast<std::size_t>(i)];
          if (j < cols_) x_[static_cast<std::size_t>(j)] = xb_[static_cast<std::size_t>(i)];
        }
        return true;
      }
      const double* rho = &binv_[static_cast<std::size_t>(r * m_)];
      // α_j = ρ·a_j for every column: structural columns from the dense rows, slacks = ρ_i.
      alpha_.assign(static_cast<std::size_t>(cols_ + m_ - 1), 0.0);
      for (int i = 0; i < m_; ++i) {
        const double ri = rho[i];
        if (ri == 0.0) continue;
        const double* row = &rows_[static_cast<std::size_t>(i) * static_cast<std::size_t>(cols_)];
        for (int j = 0; j < cols_; ++j) alpha_[static_cast<std::size_t>(j)] += ri * row[j];
        if (i > 0) alpha_[static_cast<std::size_t>(cols_ + i - 1)] = ri;
      }
      // Harris ratio test: the largest |α| among the nearly tied ratios d_j / −α_j.
      double limit = std::numeric_limits<double>::infinity();
      const int total = cols_ + m_ - 1;
      for (int j = 0; j < total; ++j) {
        const double a = alpha_[static_cast<std::size_t>(j)];
        if (is_basic(j) || a >= -kPivot) continue;
        limit = std::min(limit, (std::max(0.0, reduced(j)) + kDualTol) / -a);
      }
      if (!std::isfinite(limit)) return false;  // primal infeasible: cannot happen here
      int q = -1;
      double best = 0.0;
      for (int j = 0; j < total; ++j) {
        const double a = alpha_[static_cast<std::size_t>(j)];
        if (is_basic(j) || a >= -kPivot) continue;
        if (std::max(0.0, reduced(j)) / -a <= limit && -a > best) best = -a, q = j;
      }
      pivot(r, q);
    }
    return false;
  }

  [[nodiscard]] double bound() const { return x_.back() - 2.0 * kPerturbation; }
  /// True when the slack of cut row r (0-based, row 0 = ΣA = 1 excluded) is nonbasic.
  [[nodiscard]] bool binding(int r) const { return !slack_basic_[static_cast<std::size_t>(r)]; }
  [[nodiscard]] const double* amplitudes() const { return x_.data(); }

 private:
  static constexpr double kPerturbation = 1e-11;
  static constexpr double kPivot = 1e-9;
  static constexpr double kDualTol = 1e-12;

  [[nodiscard]] bool is_basic(int j) const {
    return j < cols_ ? basic_[static_cast<std::size_t>(j)]
                     : slack_basic_[static_cast<std::size_t>(j - cols_)];
  }
  [[nodiscard]] double reduced(int j) const {
    return j < cols_ ? reduced_[static_cast<std::size_t>(j)]
                     : slack_reduced_[static_cast<std::size_t>(j - cols_)];
  }
  double& reduced_ref(int j) {
    return j < cols_ ? reduced_[static_cast<std::size_t>(j)]
                     : slack_reduced_[static_cast<std::size_t>(j - cols_)];
  }
  void set_basic(int j, bool b) {
    if (j < cols_)
      basic_[static_cast<std::size_t>(j)] = b;
    else
      slack_basic_[static_cast<std::size_t>(j - cols_)] = b;
  }
  // Column j of the constraint matrix (structural or slack), dense, length m.
  void column(int j, std::vector<double>& out) const {
    out.assign(static_cast<std::size_t>(m_), 0.0);
    if (j < cols_) {
      for (int i = 0; i < m_; ++i)
        out[static_cast<std::size_t>(i)] =
            rows_[static_cast<std::size_t>(i) * static_cast<std::size_t>(cols_) +
                  static_cast<std::size_t>(j)];
    } else {
      out[static_cast<std::size_t>(j - cols_ + 1)] = 1.0;
    }
  }

  void add_row(const Cut& cut) {
    const double w = kTwoPi * cut.frequency_hz;
    const double sigma = cut.damping_ratio * w;
    const double wd = w * std::sqrt(1.0 - cut.damping_ratio * cut.damping_ratio);
    const Complex step = std::exp(Complex(-sigma * h_s_, -wd * h_s_));
    Complex c = std::exp(Complex(0.0, -cut.theta));
    const std::size_t base = rows_.size();
    rows_.resize(base + static_cast<std::size_t>(cols_));
    for (int k = n_; k >= 0; --k) {
      rows_[base + static_cast<std::size_t>(k)] = c.real();
      c *= step;
    }
    rows_[base + static_cast<std::size_t>(n_) + 1] = -1.0;
    const double* row = &rows_[base];
    // New slack basic: B' = [[B, 0], [a_B, 1]], B'^{-1} = [[B^{-1}, 0], [−a_B B^{-1}, 1]].
    const int m = m_ + 1;
    std::vector<double> binv(static_cast<std::size_t>(m * m), 0.0);
    for (int i = 0; i < m_; ++i)
      std::copy_n(&binv_[static_cast<std::size_t>(i * m_)], m_,
                  &binv[static_cast<std::size_t>(i * m)]);
    double value = 0.0;  // a·x of the current solution
    for (int i = 0; i < m_; ++i) {
      const int j = head_[static_cast<std::size_t>(i)];
      const double aj = j < cols_ ? row[j] : 0.0;
      if (aj == 0.0) continue;
      value += aj * xb_[static_cast<std::size_t>(i)];
      for (int k = 0; k < m_; ++k)
        binv[static_cast<std::size_t>(m_ * m + k)] -=
            aj * binv_[static_cast<std::size_t>(i * m_ + k)];
    }
    binv[static_cast<std::size_t>(m_ * m + m_)] = 1.0;
    binv_ = std::move(binv);
    head_.push_back(cols_ + m_ - 1);
    xb_.push_back(-value);
    slack_basic_.push_back(true);
    slack_reduced_.push_back(0.0);
    m_ = m;
  }

  void pivot(int r, int q) {
    std::vector<double>& u = work_;
    column(q, col_);
    u.assign(static_cast<std::size_t>(m_), 0.0);
    for (int i = 0; i < m_; ++i) {
      double s = 0.0;
      const double* bi = &binv_[static_cast<std::size_t>(i * m_)];
      for (int k = 0; k < m_; ++k) s += bi[k] * col_[static_cast<std::size_t>(k)];
      u[static_cast<std::size_t>(i)] = s;
    }
    const double a_rq = alpha_[static_cast<std::size_t>(q)];
    const double theta_d = reduced(q) / a_rq;  // ≤ 0
    const int total = cols_ + m_ - 1;
    for (int j = 0; j < total; ++j) {
      if (!is_basic(j)) reduced_ref(j) -= theta_d * alpha_[static_cast<std::size_t>(j)];
    }
    const int leaving = head_[static_cast<std::size_t>(r)];
    reduced_ref(leaving) = -theta_d;
    reduced_ref(q) = 0.0;
    const double ur = u[static_cast<std::size_t>(r)];
    const double theta_p = xb_[static_cast<std::size_t>(r)] / ur;
    for (int i = 0; i < m_; ++i)
      xb_[static_cast<std::size_t>(i)] -= theta_p * u[static_cast<std::size_t>(i)];
    xb_[static_cast<std::size_t>(r)] = theta_p;
    double* br = &binv_[static_cast<std::size_t>(r * m_)];
    for (int k = 0; k < m_; ++k) br[k] /= ur;
    for (int i = 0; i < m_; ++i) {
      if (i == r || u[static_cast<std::size_t>(i)] == 0.0) continue;
      double* bi = &binv_[static_cast<std::size_t>(i * m_)];
      const double ui = u[static_cast<std::size_t>(i)];
      for (int k = 0; k < m_; ++k) bi[k] -= ui * br[k];
    }
    set_basic(leaving, false);
    set_basic(q, true);
    head_[static_cast<std::size_t>(r)] = q;
    ++since_refactor_;
  }

  // Rebuilds B^{-1}, x_B, the reduced costs and x from the basis, removing drift.
  bool refactor() {
    budget_.charge(static_cast<double>(m_) * m_ * m_ + static_cast<double>(m_) * cols_);
    Eigen::MatrixXd b(m_, m_);
    for (int i = 0; i < m_; ++i) {
      column(head_[static_cast<std::size_t>(i)], col_);
      for (int k = 0; k < m_; ++k) b(k, i) = col_[static_cast<std::size_t>(k)];
    }
    const Eigen::PartialPivLU<Eigen::MatrixXd> lu(b);
    const Eigen::MatrixXd inv = lu.inverse();
    if (!inv.allFinite()) return false;
    for (int i = 0; i < m_; ++i)
      for (int k = 0; k < m_; ++k) binv_[static_cast<std::size_t>(i * m_ + k)] = inv(i, k);
    for (int i = 0; i < m_; ++i) xb_[static_cast<std::size_t>(i)] = inv(i, 0);  // b = e_0
    // Duals y = c_B B^{-1}; reduced costs d_j = c_j − y·a_j.
    Eigen::VectorXd cb(m_);
    for (int i = 0; i < m_; ++i) {
      const int j = head_[static_cast<std::size_t>(i)];
      cb(i) = j < cols_ ? cost_[static_cast<std::size_t>(j)] : 0.0;
    }
    const Eigen::VectorXd y = inv.transpose() * cb;
    for (int j = 0; j < cols_; ++j) {
      double s = cost_[static_cast<std::size_t>(j)];
      for (int i = 0; i < m_; ++i)
        s -= y(i) * rows_[static_cast<std::size_t>(i) * static_cast<std::size_t>(cols_) +
                          static_cast<std::size_t>(j)];
      reduced_[static_cast<std::size_t>(j)] = basic_[static_cast<std::size_t>(j)] ? 0.0 : s;
    }
    for (int i = 1; i < m_; ++i)
      slack_reduced_[static_cast<std::size_t>(i - 1)] =
          slack_basic_[static_cast<std::size_t>(i - 1)] ? 0.0 : -y(i);
    x_.assign(static_cast<std::size_t>(cols_), 0.0);
    for (int i = 0; i < m_; ++i) {
      const int j = head_[static_cast<std::size_t>(i)];
      if (j < cols_) x_[static_cast<std::size_t>(j)] = xb_[static_cast<std::size_t>(i)];
    }
    since_refactor_ = 0;
    return true;
  }

  Budget& budget_;
  double h_s_;
  int n_, cols_, m_ = 0;
  std::vector<double> cost_, rows_, binv_, xb_, reduced_, slack_reduced_, x_, alpha_, col_, work_;
  std::vector<int> head_;
  std::vector<bool> basic_, slack_basic_;
  int since_refactor_ = 0;
};

struct LengthResult {
  bool feasible = false;
  double worst = std::numeric_limits<double>::infinity();  // scanned max V of `amplitudes`
  double bound = 0.0;                                      // LP lower bound on the min-max V
  std::vector<double> amplitudes;                          // A_0…A_N
  int rounds = 0;                                          // LP solves spent on this length
};

Train train_of(const std::vector<double>& amps, double h_s) {
  Train t;
  const int n = static_cast<int>(amps.size()) - 1;
  for (int k = 0; k <= n; ++k) {
    if (amps[static_cast<std::size_t>(k)] > 0.0) {
      t.lag_s.push_back((k - n) * h_s);
      t.amplitude.push_back(amps[static_cast<std::size_t>(k)]);
    }
  }
  return t;
}

class Solver {
 public:
  explicit Solver(const SiSpec& spec) : spec_(spec) {
    // Seed cuts: an octagon at both edges and the centre of each band, at both damping ends,
    // so the first LP is bounded away from the trivial single impulse.
    for (const SiBand& b : spec.bands) {
      for (double f : {b.low_hz, 0.5 * (b.low_hz + b.high_hz), b.high_hz}) {
        for (double z : {b.damping_low, b.damping_high}) {
          for (int k = 0; k < 8; ++k) cuts_.push_back({f, z, kTwoPi * k / 8});
          if (b.damping_low == b.damping_high) break;
        }
      }
    }
    seeds_ = cuts_.size();
    last_active_.assign(cuts_.size(), 0);
  }

  // Decides whether N intervals of h seconds can meet the spec; with `optimise`, goes on to
  // the min-max solution at that length (scanning twice as densely).
  LengthResult solve(double h_s, int n, bool optimise) {
    ++probe_;
    // The LP starts from the seeds and the cuts that were binding in the last two probes:
    // lengths close to each other share their critical frequencies, and a cut not loaded
    // is found again by the scan if it matters.
    std::vector<Cut> loaded;
    std::vector<std::size_t> origin;
    for (std::size_t c = 0; c < cuts_.size(); ++c) {
      if (c < seeds_ || last_active_[c] >= probe_ - 2) {
        loaded.push_back(cuts_[c]);
        origin.push_back(c);
      }
    }
    DenseLp lp(h_s, n, budget_);
    lp.add(loaded, 0);
    LengthResult out = run(lp, h_s, n, optimise, loaded, origin);
    for (std::size_t r = 0; r < loaded.size(); ++r) {
      if (lp.binding(static_cast<int>(r))) last_active_[origin[r]] = probe_;
    }
    return out;
  }

 private:
  LengthResult run(DenseLp& lp, double h_s, int n, bool optimise, std::vector<Cut>& loaded,
                   std::vector<std::size_t>& origin) {
    LengthResult out;
    const double duration = n * h_s;
    const double accept = spec_.vtol * (1.0 + kAccept);
    const int density = optimise ? 2 * kScanDensity : kScanDensity;
    std::vector<double> amps(static_cast<std::size_t>(n) + 1);
    std::vector<Peak> peaks;
    for (int round = 0; round < kMaxCutRounds; ++round) {
      out.rounds = round + 1;
      if (!lp.solve()) {
        throw NoResult("si: the linear program at " + std::to_string(n) +
                       " intervals could not be solved (simplex stalled)");
      }
      out.bound = lp.bound();
      if (out.bound > accept) return out;  // proven infeasible: a relaxation exceeds vtol
      const double* x = lp.amplitudes();
      double sum = 0.0;
      for (int k = 0; k <= n; ++k) {
        amps[static_cast<std::size_t>(k)] = x[k] > 1e-13 ? x[k] : 0.0;
        sum += amps[static_cast<std::size_t>(k)];
      }
      for (double& a : amps) a /= sum;
      const double floor = std::max(out.bound, 1e-3 * spec_.vtol) * (1.0 + 1e-9);
      const double worst =
          scan(train_of(amps, h_s), spec_.bands, duration, density, floor, peaks, &budget_);
      if (worst < out.worst) {
        out.worst = worst;
        out.amplitudes = amps;
      }
      if (out.worst <= accept) {
        out.feasible = true;
        if (!optimise || out.worst - out.bound <= 1e-4 * spec_.vtol) return out;
      }
      const std::size_t from = loaded.size();
      for (const Peak& p : peaks) {
        if (p.v <= floor) continue;
        cuts_.push_back({p.frequency_hz, p.damping_ratio, std::arg(p.p)});
        last_active_.push_back(probe_);
        loaded.push_back(cuts_.back());
        origin.push_back(cuts_.size() - 1);
      }
      if (loaded.size() == from) return out;  // nothing left to cut: the bounds have met
      lp.add(loaded, from);
    }
    return out;
  }

  const SiSpec& spec_;
  Budget budget_;
  std::vector<Cut> cuts_;         // every cut found so far, seeds first
  std::size_t seeds_ = 0;         // number of seed cuts
  std::vector<int> last_active_;  // per cut: the last probe in which it was binding
  int probe_ = 2;
};

void validate(const SiSpec& spec) {
  detail::check_vtol(spec.vtol, "si");
  if (!std::isfinite(spec.sample_rate_hz) || spec.sample_rate_hz < 0.0) {
    throw InvalidArgument("si sample rate " + format_number(spec.sample_rate_hz) +
                          " Hz must be finite and > 0 (or 0 for continuous time)");
  }
  if (spec.bands.empty()) {
    throw InvalidArgument("si specification has no frequency band; it needs at least one");
  }
  double lowest = std::numeric_limits<double>::infinity(), highest = 0.0;
  for (const SiBand& b : spec.bands) {
    const std::string what =
        "si band " + format_number(b.low_hz) + ".." + format_number(b.high_hz) + " Hz";
    if (!std::isfinite(b.low_hz) || !std::isfinite(b.high_hz) || b.low_hz <= 0.0 ||
        b.high_hz <= b.low_hz) {
      throw InvalidArgument(what + " must satisfy 0 < low < high, both finite");
    }
    if (b.low_hz < kMinDesignFrequencyHz || b.high_hz > kMaxDesignFrequencyHz) {
      throw InvalidArgument(what + " must lie within [" + format_number(kMinDesignFrequencyHz) +
                            ", " + format_number(kMaxDesignFrequencyHz) + "] Hz");
    }
    if (!std::isfinite(b.damping_low) || !std::isfinite(b.damping_high) || b.damping_low < 0.0 ||
        b.damping_high >= 1.0 || b.damping_high < b.damping_low) {
      throw InvalidArgument(what + ": damping range " + format_number(b.damping_low) + ".." +
                            format_number(b.damping_high) + " must satisfy 0 ≤ low ≤ high < 1");
    }
    if (spec.sample_rate_hz > 0.0 && b.high_hz >= 0.5 * spec.sample_rate_hz) {
      throw InvalidArgument(what + " reaches " + format_number(b.high_hz) +
                            " Hz, at or above the Nyquist frequency " +
                            format_number(0.5 * spec.sample_rate_hz) + " Hz of the " +
                            format_number(spec.sample_rate_hz) + " Hz command rate");
    }
    lowest = std::min(lowest, b.low_hz);
    highest = std::max(highest, b.high_hz);
  }
  // Bounds the scan grids (points per band ∝ highest/lowest) well inside an int.
  if (highest > kMaxSiBandRatio * lowest) {
    throw InvalidArgument("si bands from " + format_number(lowest) + " to " +
                          format_number(highest) + " Hz span a ratio of " +
                          format_number(highest / lowest) + "; one design covers at most " +
                          format_number(kMaxSiBandRatio) + " (design the far modes separately)");
  }
}

// No positive shaper shorter than this meets vtol at (f, ζ): all its vectors lie in a cone of
// half-angle ω_d·T/2 and weigh at least e^{−σT} in total, so |P| ≥ cos(ω_d·T/2)·e^{−σT}.
double length_lower_bound(const SiSpec& spec) {
  double bound = 0.0;
  for (const SiBand& b : spec.bands) {
    const double w = kTwoPi * b.high_hz;
    const double sigma = b.damping_low * w;
    const double wd = w * std::sqrt(1.0 - b.damping_low * b.damping_low);
    double lo = 0.0, hi = std::numbers::pi / wd;
    for (int i = 0; i < 60; ++i) {
      const double mid = 0.5 * (lo + hi);
      (std::cos(0.5 * wd * mid) * std::exp(-sigma * mid) > spec.vtol ? lo : hi) = mid;
    }
    bound = std::max(bound, lo);
  }
  return bound;
}

// The shaper of an LP solution, checked with the library's own residual_vibration(). The LP
// measures V from the last sample N; residual_vibration() from the last nonzero impulse. If
// the LP left A_N = 0 (possible with damping, where V from an earlier end is e^{σΔt} larger),
// a share λ of amplitude moves to sample N: |P| ≤ (1 − λ)·worst + λ stays within vtol.
Shaper to_shaper(const SiSpec& spec, std::vector<double> amps, double worst, double h_s) {
  const double accept = spec.vtol * (1.0 + kAccept);
  if (amps.back() <= 1e-9 && worst < accept) {
    const double lambda = 0.5 * (accept - worst) / (1.0 - worst);
    for (double& a : amps) a *= 1.0 - lambda;
    amps.back() += lambda;
  }
  std::vector<Impulse> impulses;
  double sum = 0.0;
  for (double a : amps) sum += a;
  for (std::size_t k = 0; k < amps.size(); ++k) {
    if (amps[k] > 0.0) impulses.push_back({static_cast<double>(k) * h_s, amps[k] / sum});
  }
  std::vector<Mode> modes;
  for (const SiBand& b : spec.bands) {
    modes.push_back({0.5 * (b.low_hz + b.high_hz), 0.5 * (b.damping_low + b.damping_high)});
  }
  Shaper shaper = make_shaper("si", std::move(modes), std::move(impulses), spec.sample_rate_hz);
  Train train;
  for (const Impulse& p : shaper.impulses) {
    train.lag_s.push_back(p.time_s - shaper.duration_s());
    train.amplitude.push_back(p.amplitude);
  }
  std::vector<Peak> peaks;
  scan(train, spec.bands, shaper.duration_s(), 2 * kScanDensity, 0.9 * spec.vtol, peaks);
  for (const Peak& p : peaks) {
    const double v = residual_vibration(shaper, Mode{p.frequency_hz, p.damping_ratio});
    if (v > spec.vtol * (1.0 + 1e-6)) {
      throw NoResult("si: the designed shaper has V = " + format_number(v) + " at " +
                     format_number(p.frequency_hz) + " Hz, ζ = " + format_number(p.damping_ratio) +
                     ", above vtol " + format_number(spec.vtol) + " (internal error)");
    }
  }
  return shaper;
}

[[noreturn]] void too_long(const SiSpec& spec, double max_s, const std::string& why) {
  throw NoResult("si: no positive shaper of at most " + format_number(max_s) + " s (" + why +
                 ") keeps V <= " + format_number(spec.vtol) +
                 " over the given bands; widen the tolerance or narrow the bands");
}

}  // namespace

std::string SiBand::to_string() const {
  return "SiBand{" + format_number(low_hz) + ", " + format_number(high_hz) + ", " +
         format_number(damping_low) + ", " + format_number(damping_high) + "}";
}

std::string SiSpec::to_string() const {
  std::string s = "SiSpec{{";
  for (std::size_t i = 0; i < bands.size(); ++i) s += (i ? ", " : "") + bands[i].to_string();
  return s + "}, " + format_number(vtol) + ", " + format_number(sample_rate_hz) + "}";
}

Shaper si(const SiSpec& spec) {
  validate(spec);
  double lowest = spec.bands.front().low_hz;
  for (const SiBand& b : spec.bands) lowest = std::min(lowest, b.low_hz);
  const double max_s = kMaxPeriods / lowest;
  const bool on_grid = spec.sample_rate_hz > 0.0;
  // The search variable x is the length: samples on a grid, seconds in continuous time (on
  // kContinuousIntervals intervals). t(x), the best worst-case V at length x, falls with x;
  // each probe brackets it (the LP bound when infeasible, the scanned V when feasible), and
  // the next length is where log t interpolated between the bracketing probes meets vtol
  // (regula falsi, bisecting when one side repeats), so a design takes a handful of LPs.
  const double h_grid = on_grid ? 1.0 / spec.sample_rate_hz : 0.0;
  const int m = kContinuousIntervals;
  double highest = 0.0;
  for (const SiBand& b : spec.bands) highest = std::max(highest, b.high_hz);
  // Limits of the search, and why: on a grid, the sample budget; in continuous time the
  // 60-interval grid must keep two points per period of the highest frequency (beyond that it
  // aliases into the band, where V of a uniform grid returns to 1).
  const double alias_s = m / (2.0 * highest);
  const double max_x = on_grid ? std::min<double>(kMaxSamples, std::floor(max_s / h_grid))
                               : std::min(max_s, alias_s);
  const std::string limit =
      on_grid ? (max_x == kMaxSamples ? std::to_string(kMaxSamples) + " samples"
                                      : format_number(kMaxPeriods) + " periods of the lowest band")
              : (max_x == alias_s
                     ? std::to_string(m) + " intervals at two per period of the highest frequency"
                     : format_number(kMaxPeriods) + " periods of the lowest band");
  Solver solver(spec);
  auto probe = [&](double x, bool optimise) {
    return on_grid ? solver.solve(h_grid, static_cast<int>(x), optimise)
                   : solver.solve(x / m, m, optimise);
  };
  struct Probe {
    double x = 0.0, t = 1.0;
  };
  auto crossing = [&](const Probe& a, const Probe& b) {
    const double la = std::log(a.t), lb = std::log(b.t);
    if (!(la > lb)) return 0.5 * (a.x + b.x);
    return a.x + (la - std::log(spec.vtol)) / (la - lb) * (b.x - a.x);
  };
  // No shaper shorter than the cone bound can meet vtol at the highest frequency. The first
  // probe is a guess from the EI family at vtol = 5 % (length ≈ 0.5 + 1.2·width periods:
  // ZV, EI, 2- and 3-hump EI lie near that line); a single impulse (length 0, V = 1
  // everywhere) anchors the extrapolation until two probes are infeasible.
  const double lower = length_lower_bound(spec) / (on_grid ? h_grid : 1.0);
  const double floor_x = on_grid ? std::ceil(lower) : lower;
  double guess_s = 0.0;
  for (const SiBand& b : spec.bands) {
    const double fc = 0.5 * (b.low_hz + b.high_hz);
    guess_s = std::max(guess_s, (0.5 + 1.2 * (b.high_hz - b.low_hz) / fc) / fc);
  }
  Probe bad{0.0, 1.0};
  Probe good{-1.0, 0.0};
  double x = std::max(floor_x, on_grid ? std::ceil(guess_s / h_grid) : guess_s);
  auto estimate = [](const LengthResult& r) {
    return r.feasible ? (r.bound > 0.0 ? std::sqrt(r.bound * r.worst) : r.worst) : r.bound;
  };
  while (true) {
    if (x > max_x) {
      too_long(spec, on_grid ? max_x * h_grid : max_x, limit);
    }
    const LengthResult r = probe(x, false);
    const Probe p{x, estimate(r)};
    if (r.feasible) {
      good = p;
      break;
    }
    // Extrapolate log t through the last infeasible probes, aiming 5 % past the crossing so
    // the next probe is likely feasible; at least 5 % longer, at most twice as long.
    const double next = std::clamp(1.05 * crossing(bad, p), 1.05 * x, 2.0 * x);
    bad = p;
    x = on_grid ? std::max(x + 1.0, std::ceil(next)) : next;
    if (x > max_x && bad.x < max_x) x = max_x;
  }
  int same_side = 0;
  bool last_good = true;
  while (true) {
    const double gap = good.x - std::max(bad.x, floor_x - (on_grid ? 1.0 : 0.0));
    if (on_grid ? gap <= 1.0 : gap <= 1e-4 * good.x) break;
    double next = same_side >= 2 ? 0.5 * (bad.x + good.x) : crossing(bad, good);
    const double margin = on_grid ? 1.0 : 0.02 * gap;
    next = std::clamp(next, std::max(bad.x + margin, floor_x), good.x - margin);
    x = on_grid ? std::ceil(next) : next;
    if (on_grid) x = std::clamp(x, bad.x + 1.0, good.x - 1.0);
    const LengthResult r = probe(x, false);
    const bool feasible = r.feasible;
    same_side = feasible == last_good ? same_side + 1 : 1;
    last_good = feasible;
    (feasible ? good : bad) = Probe{x, estimate(r)};
  }
  const LengthResult best = probe(good.x, true);
  if (!best.feasible) {
    throw NoResult("si: the design at " + format_number(good.x) + (on_grid ? " samples" : " s") +
                   " did not verify (internal error)");
  }
  return to_shaper(spec, best.amplitudes, best.worst, on_grid ? h_grid : good.x / m);
}

}  // namespace settle
