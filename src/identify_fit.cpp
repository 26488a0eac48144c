// The estimators of identification: Matrix Pencil, nonlinear least squares, the linear
// amplitude solve and the covariance, the two peak-based logarithmic-decrement methods.

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "identify_detail.hpp"

namespace settle::detail {

namespace {

constexpr double kPi = std::numbers::pi;

using Eigen::MatrixXd;
using Eigen::VectorXd;

Eigen::Index params(std::size_t k) {
  return static_cast<Eigen::Index>(1 + 4 * k);
}

// Model values at every sample and, when `jacobian` is given, the derivatives with respect
// to θ = [c, σ_0, ω_0, a_0, b_0, …]. On a uniform grid e^{λτ} advances by one complex
// rotation per sample instead of an exp and a sincos (the rounding grows like n ε, below
// 1e-12 for the longest records), which makes the fit several times faster.
void evaluate(const Samples& s, double offset, const std::vector<Component>& comps, VectorXd& model,
              MatrixXd* jacobian) {
  const auto n = static_cast<Eigen::Index>(s.size());
  model.setConstant(n, offset);
  if (jacobian) {
    jacobian->resize(n, params(comps.size()));
    jacobian->col(0).setOnes();
  }
  for (std::size_t k = 0; k < comps.size(); ++k) {
    const Component& c = comps[k];
    const Eigen::Index col = 1 + 4 * static_cast<Eigen::Index>(k);
    double re = 0.0, im = 0.0, step_re = 0.0, step_im = 0.0;
    if (s.uniform && n > 0) {
      const double e0 = std::exp(-c.sigma * s.tau[0]);
      re = e0 * std::cos(c.omega * s.tau[0]);
      im = e0 * std::sin(c.omega * s.tau[0]);
      const double es = std::exp(-c.sigma / s.rate_hz);
      step_re = es * std::cos(c.omega / s.rate_hz);
      step_im = es * std::sin(c.omega / s.rate_hz);
    }
    for (Eigen::Index i = 0; i < n; ++i) {
      const double t = s.tau[static_cast<std::size_t>(i)];
      if (!s.uniform) {
        const double e = std::exp(-c.sigma * t);
        re = e * std::cos(c.omega * t);
        im = e * std::sin(c.omega * t);
      }
      const double v = c.a * re + c.b * im;
      model(i) += v;
      if (jacobian) {
        (*jacobian)(i, col) = -t * v;
        (*jacobian)(i, col + 1) = t * (c.b * re - c.a * im);
        (*jacobian)(i, col + 2) = re;
        (*jacobian)(i, col + 3) = im;
      }
      if (s.uniform) {
        const double r = re * step_re - im * step_im;
        im = re * step_im + im * step_re;
        re = r;
        if (std::abs(re) + std::abs(im) < 1e-250) re = im = 0.0;  // no denormals
      }
    }
  }
}

double residual_ss(const Samples& s, double offset, const std::vector<Component>& comps) {
  VectorXd model;
  evaluate(s, offset, comps, model, nullptr);
  double rss = 0.0;
  for (std::size_t i = 0; i < s.size(); ++i) {
    const double r = s.y[i] - model(static_cast<Eigen::Index>(i));
    rss += r * r;
  }
  return rss;
}

void unpack(const VectorXd& theta, double& offset, std::vector<Component>& comps) {
  offset = theta(0);
  for (std::size_t k = 0; k < comps.size(); ++k) {
    const Eigen::Index col = 1 + 4 * static_cast<Eigen::Index>(k);
    comps[k] = {theta(col), theta(col + 1), theta(col + 2), theta(col + 3)};
  }
}

VectorXd pack(double offset, const std::vector<Component>& comps) {
  VectorXd theta(params(comps.size()));
  theta(0) = offset;
  for (std::size_t k = 0; k < comps.size(); ++k) {
    const Eigen::Index col = 1 + 4 * static_cast<Eigen::Index>(k);
    theta.segment(col, 4) << comps[k].sigma, comps[k].omega, comps[k].a, comps[k].b;
  }
  return theta;
}

double mean_of(std::span<const double> y) {
  double m = 0.0;
  for (double v : y) m += v;
  return y.empty() ? 0.0 : m / static_cast<double>(y.size());
}

// An extremum of the decay: time [s] and value (a least-squares parabola through the samples
// around a sample extremum), with their variances per unit noise variance.
struct Extremum {
  double time_s = 0.0;
  double value = 0.0;
  double time_var = 0.0;   // var(time) / σ² [s² per unit²]
  double value_var = 0.0;  // var(value) / σ²
};

// The extrema of successive half-cycles of uniform samples, split by a Schmitt trigger of
// hysteresis h so that noise cannot split a half-cycle. A half-cycle cut by either end of the
// record is dropped; the sequence stops where the half-period turns irregular (a mode no
// longer dominates) or the extremum falls below 2h.
std::vector<Extremum> half_cycle_extrema(const Samples& s, double mean, double h) {
  const std::size_t n = s.size();
  std::vector<Extremum> out;
  int state = 0;
  std::size_t best = 0;
  std::vector<std::size_t> raw;
  for (std::size_t i = 0; i < n; ++i) {
    const double v = s.y[i] - mean;
    const int now = v > h ? 1 : (v < -h ? -1 : state);
    if (now != state) {
      if (state != 0) raw.push_back(best);
      state = now;
      best = i;
    } else if (state != 0 && (s.y[i] - s.y[best]) * state > 0) {
      best = i;
    }
  }
  // The parabola spans ±1/8 of a period (the half-period from the sample extrema): through
  // three samples only, an oversampled peak's top follows the noise, and the largest of the
  // noisy samples near it reads high by a fraction of the noise, more for the small late peaks
  // (which biases the decrement). Over ±T/8 the cosine's quartic term is 1.6 % of the
  // curvature, the same fraction for every peak: no bias in their ratio.
  std::vector<std::size_t> gaps;
  for (std::size_t k = 1; k < raw.size(); ++k) gaps.push_back(raw[k] - raw[k - 1]);
  std::size_t half = 8;
  if (!gaps.empty()) {
    std::nth_element(gaps.begin(), gaps.begin() + static_cast<std::ptrdiff_t>(gaps.size() / 2),
                     gaps.end());
    half = gaps[gaps.size() / 2];
  }
  const auto reach = static_cast<std::ptrdiff_t>(std::max<std::size_t>(1, (half + 2) / 4));
  // The last half-cycle is open (the record ends inside it); the first may be cut by the
  // window start, recognisable by its extremum on the first sample.
  for (const std::size_t i : raw) {
    if (i == 0 || i + 1 >= n) continue;
    const auto c = static_cast<std::ptrdiff_t>(i);
    const std::ptrdiff_t w = std::min({reach, c, static_cast<std::ptrdiff_t>(n) - 1 - c});
    // Least squares on x = −w … w (symmetric: the normal equations decouple into (c0, c2), c1).
    double s0 = 0, s2 = 0, s4 = 0, sy = 0, sxy = 0, sx2y = 0;
    for (std::ptrdiff_t x = -w; x <= w; ++x) {
      const double y = s.y[static_cast<std::size_t>(c + x)] - mean;
      const auto xd = static_cast<double>(x);
      s0 += 1.0;
      s2 += xd * xd;
      s4 += xd * xd * xd * xd;
      sy += y;
      sxy += xd * y;
      sx2y += xd * xd * y;
    }
    const double det = s0 * s4 - s2 * s2;
    const double c0 = (s4 * sy - s2 * sx2y) / det, c2 = (s0 * sx2y - s2 * sy) / det;
    const double c1 = sxy / s2;
    const double shift =
        c2 != 0.0 ? std::clamp(-c1 / (2.0 * c2), -static_cast<double>(w), static_cast<double>(w))
                  : 0.0;
    const double h2 = 1.0 / (s.rate_hz * s.rate_hz);
    out.push_back({s.tau[0] + (static_cast<double>(i) + shift) / s.rate_hz,
                   c0 + c1 * shift + c2 * shift * shift,
                   h2 / (s2 * 4.0 * std::max(c2 * c2, 1e-300)), s4 / det});
  }
  if (out.size() < 3) return out;
  std::vector<double> first;
  for (std::size_t i = 1; i < out.size() && i <= 6; ++i)
    first.push_back(out[i].time_s - out[i - 1].time_s);
  std::nth_element(first.begin(), first.begin() + static_cast<std::ptrdiff_t>(first.size() / 2),
                   first.end());
  const double half_period = first[first.size() / 2];
  std::size_t keep = 1;
  for (; keep < out.size(); ++keep) {
    const double d = out[keep].time_s - out[keep - 1].time_s;
    if (std::abs(d - half_period) > 0.35 * half_period) break;
    if (std::abs(out[keep].value) < 2.0 * h) break;
    if (out[keep].value * out[keep - 1].value > 0.0) break;
  }
  out.resize(keep);
  return out;
}

// A one-component fit from (σ, ω) with their variances: amplitudes by linear least squares,
// the covariance assembled from the variances of the peak method and the linear solve.
ModelFit peak_method_fit(const Samples& s, double sigma, double omega, double var_sigma,
                         double var_omega) {
  ModelFit fit;
  std::vector<Component> comps{{sigma, omega, 0.0, 0.0}};
  double offset = 0.0, rss = 0.0;
  if (!solve_amplitudes(s, comps, offset, rss)) return fit;
  fit.components = comps;
  fit.offset = offset;
  fit.rss = rss;
  const double dof = static_cast<double>(s.size()) - 5.0;
  fit.noise_var = dof > 0 ? rss / dof : rss;
  MatrixXd cov = model_covariance(s, offset, comps, fit.noise_var);
  if (cov.size() == 0) cov = MatrixXd::Zero(5, 5);
  // The peak method's own (σ, ω) spread replaces the least-squares one: it is what this
  // estimator achieves, not what the data would allow.
  cov.row(1).setZero();
  cov.col(1).setZero();
  cov.row(2).setZero();
  cov.col(2).setZero();
  cov(1, 1) = var_sigma;
  cov(2, 2) = var_omega;
  fit.covariance = cov;
  fit.order = 2;
  return fit;
}

MatrixXd covariance_from_jacobian(const MatrixXd& jac, double noise_var) {
  const MatrixXd a = jac.transpose() * jac;
  // Scale to unit diagonal first: the parameters span many orders of magnitude (σ ~ 1/s,
  // ω ~ 100 rad/s, amplitudes in g), and the decision "singular or not" must not depend on it.
  VectorXd scale = a.diagonal().cwiseSqrt();
  for (Eigen::Index i = 0; i < scale.size(); ++i) {
    if (!(scale(i) > 0.0)) return {};
    scale(i) = 1.0 / scale(i);
  }
  const MatrixXd as = scale.asDiagonal() * a * scale.asDiagonal();
  Eigen::SelfAdjointEigenSolver<MatrixXd> eig(as);
  if (eig.info() != Eigen::Success) return {};
  // Pseudo-inverse: a direction with an eigenvalue below 1e-12 of the largest is not
  // identified by the data (two nuisance components that have become indistinguishable, say).
  // It is left out, and every parameter it involves gets an infinite variance, so that a
  // mode is never reported more certain than the data make it.
  const VectorXd& ev = eig.eigenvalues();
  const double cutoff = 1e-12 * ev.maxCoeff();
  MatrixXd inv = MatrixXd::Zero(as.rows(), as.cols());
  std::vector<Eigen::Index> unidentified;
  for (Eigen::Index k = 0; k < ev.size(); ++k) {
    const VectorXd v = eig.eigenvectors().col(k);
    if (ev(k) > cutoff) {
      inv += v * v.transpose() / ev(k);
    } else {
      for (Eigen::Index i = 0; i < v.size(); ++i)
        if (std::abs(v(i)) > 1e-3) unidentified.push_back(i);
    }
  }
  MatrixXd cov = noise_var * (scale.asDiagonal() * inv * scale.asDiagonal());
  for (Eigen::Index i : unidentified) cov(i, i) = std::numeric_limits<double>::infinity();
  return cov;
}

}  // namespace

double Component::amplitude() const {
  return std::hypot(a, b);
}

std::vector<double> residuals(const Samples& s, double offset,
                              const std::vector<Component>& comps) {
  VectorXd model;
  evaluate(s, offset, comps, model, nullptr);
  std::vector<double> r(s.size());
  for (std::size_t i = 0; i < s.size(); ++i) r[i] = s.y[i] - model(static_cast<Eigen::Index>(i));
  return r;
}

double component_energy(const Samples& s, const Component& c) {
  VectorXd model;
  evaluate(s, 0.0, {c}, model, nullptr);
  return model.squaredNorm();
}

bool solve_amplitudes(const Samples& s, std::vector<Component>& comps, double& offset,
                      double& rss) {
  const auto n = static_cast<Eigen::Index>(s.size());
  const auto cols = static_cast<Eigen::Index>(1 + 2 * comps.size());
  if (n <= cols) return false;
  // The basis is the part of the Jacobian that belongs to the offset and the amplitudes.
  VectorXd model;
  MatrixXd jac;
  evaluate(s, 0.0, comps, model, &jac);
  MatrixXd basis(n, cols);
  basis.col(0) = jac.col(0);
  for (std::size_t k = 0; k < comps.size(); ++k) {
    const auto j = static_cast<Eigen::Index>(k);
    basis.col(1 + 2 * j) = jac.col(3 + 4 * j);
    basis.col(2 + 2 * j) = jac.col(4 + 4 * j);
  }
  const VectorXd y = Eigen::Map<const VectorXd>(s.y.data(), n);
  Eigen::ColPivHouseholderQR<MatrixXd> qr(basis);
  qr.setThreshold(1e-12);
  if (qr.rank() < cols) return false;
  const VectorXd x = qr.solve(y);
  offset = x(0);
  for (std::size_t k = 0; k < comps.size(); ++k) {
    comps[k].a = x(1 + 2 * static_cast<Eigen::Index>(k));
    comps[k].b = x(2 + 2 * static_cast<Eigen::Index>(k));
  }
  rss = (y - basis * x).squaredNorm();
  return true;
}

MatrixXd model_covariance(const Samples& s, double offset, const std::vector<Component>& comps,
                          double noise_var, bool with_offset) {
  VectorXd model;
  MatrixXd jac;
  evaluate(s, offset, comps, model, &jac);
  if (!with_offset) {
    // Known offset: the Fisher information of the remaining parameters alone.
    MatrixXd inner = covariance_from_jacobian(jac.rightCols(jac.cols() - 1), noise_var);
    if (inner.size() == 0) return {};
    MatrixXd full = MatrixXd::Zero(jac.cols(), jac.cols());
    full.bottomRightCorner(jac.cols() - 1, jac.cols() - 1) = inner;
    return full;
  }
  return covariance_from_jacobian(jac, noise_var);
}

std::vector<Component> matrix_pencil(std::span<const double> y, double rate_hz,
                                     std::size_t min_order, std::size_t& order,
                                     std::size_t max_pencil) {
  order = 0;
  const std::size_t n = y.size();
  std::vector<Component> out;
  if (n < 9) return out;
  const double mean = mean_of(y);
  // Pencil parameter L between N/3 and N/2 is best for noise (Hua & Sarkar 1990); capping it
  // bounds the cost for long records, where the nonlinear refinement recovers the accuracy.
  const std::size_t pencil =
      std::clamp<std::size_t>(n / 3, 2, std::max<std::size_t>(max_pencil, 2));
  const std::size_t cols = pencil + 1, rows = n - pencil;
  // Gram matrix of the Hankel matrix Y (rows × cols, Y_rj = y[r + j]) in O(N L): each entry
  // follows from its upper-left neighbour by adding one product and removing another.
  MatrixXd gram(cols, cols);
  for (std::size_t j = 0; j < cols; ++j) {
    double g = 0.0;
    for (std::size_t r = 0; r < rows; ++r) g += (y[r] - mean) * (y[r + j] - mean);
    gram(0, static_cast<Eigen::Index>(j)) = g;
  }
  for (std::size_t i = 0; i + 1 < cols; ++i) {
    for (std::size_t j = i; j + 1 < cols; ++j) {
      gram(static_cast<Eigen::Index>(i + 1), static_cast<Eigen::Index>(j + 1)) =
          gram(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)) +
          (y[rows + i] - mean) * (y[rows + j] - mean) - (y[i] - mean) * (y[j] - mean);
    }
  }
  for (std::size_t i = 0; i < cols; ++i)
    for (std::size_t j = 0; j < i; ++j)
      gram(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)) =
          gram(static_cast<Eigen::Index>(j), static_cast<Eigen::Index>(i));
  Eigen::SelfAdjointEigenSolver<MatrixXd> eig(gram);
  if (eig.info() != Eigen::Success) return out;
  // Singular values, largest first.
  std::vector<double> sv(cols);
  for (std::size_t i = 0; i < cols; ++i)
    sv[i] = std::sqrt(std::max(0.0, eig.eigenvalues()(static_cast<Eigen::Index>(cols - 1 - i))));
  // Order: singular values above the edge of the noise bulk. The bulk is located by the
  // median singular value (noise dominates it while the model order is below L/2); for white
  // noise in a Hankel matrix of aspect ratio β = cols/rows the largest noise singular value
  // stays below (1 + 3√β) times the median (measured over 10⁴ records of 30 … 15000
  // samples; the Marchenko–Pastur edge, 1 + √β for i.i.d. entries, is too low for Hankel
  // structure).
  std::vector<double> sorted = sv;
  std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(cols / 2),
                   sorted.end());
  const double median = sorted[cols / 2];
  const double beta = static_cast<double>(cols) / static_cast<double>(rows);
  const double edge = std::max(median * (1.0 + 3.0 * std::sqrt(beta)), 1e-13 * sv[0]);
  std::size_t m = 0;
  while (m < cols && sv[m] > edge) ++m;
  m = std::min(std::max(m, min_order), cols / 2);
  order = m;
  if (m == 0) return out;
  // Poles: eigenvalues of V1⁺ V2, V the leading right singular vectors (eigenvectors of the
  // Gram matrix), V1 without its last row, V2 without its first.
  MatrixXd v(cols, m);
  for (std::size_t k = 0; k < m; ++k)
    v.col(static_cast<Eigen::Index>(k)) =
        eig.eigenvectors().col(static_cast<Eigen::Index>(cols - 1 - k));
  const auto l = static_cast<Eigen::Index>(cols - 1);
  const MatrixXd z = v.topRows(l).colPivHouseholderQr().solve(v.bottomRows(l));
  Eigen::EigenSolver<MatrixXd> poles(z, false);
  if (poles.info() != Eigen::Success) return out;
  for (Eigen::Index k = 0; k < poles.eigenvalues().size(); ++k) {
    const std::complex<double> p = poles.eigenvalues()(k);
    if (!(p.imag() > 1e-9) || std::abs(p) < 1e-6) continue;  // one per pair; no real poles
    const std::complex<double> s = std::log(p) * rate_hz;
    out.push_back({-s.real(), s.imag(), 0.0, 0.0});
  }
  std::sort(out.begin(), out.end(),
            [](const Component& a, const Component& b) { return a.omega < b.omega; });
  return out;
}

ModelFit nonlinear_fit(const Samples& s, std::vector<Component> comps, double offset,
                       std::size_t max_iterations) {
  ModelFit fit;
  const std::size_t n = s.size();
  const auto p = params(comps.size());
  VectorXd theta = pack(offset, comps);
  VectorXd model;
  MatrixXd jac;
  evaluate(s, offset, comps, model, &jac);
  const VectorXd y = Eigen::Map<const VectorXd>(s.y.data(), static_cast<Eigen::Index>(n));
  VectorXd r = y - model;
  double rss = r.squaredNorm();
  double lambda = 1e-3;
  const double omega_max = s.uniform ? kPi * s.rate_hz : std::numeric_limits<double>::infinity();
  fit.converged = false;
  std::size_t it = 0;
  for (; it < max_iterations; ++it) {
    MatrixXd a = MatrixXd::Zero(p, p);
    a.selfadjointView<Eigen::Lower>().rankUpdate(jac.transpose());
    a.triangularView<Eigen::StrictlyUpper>() = a.transpose();
    const VectorXd g = jac.transpose() * r;
    const VectorXd d = a.diagonal().cwiseMax(1e-300);
    bool accepted = false;
    double new_rss = rss;
    VectorXd new_theta;
    for (int tries = 0; tries < 30; ++tries) {
      MatrixXd m = a;
      m.diagonal() += lambda * d;
      const VectorXd step = m.ldlt().solve(g);
      new_theta = theta + step;
      std::vector<Component> trial = comps;
      double trial_offset = 0.0;
      unpack(new_theta, trial_offset, trial);
      bool valid = step.allFinite();
      for (const Component& c : trial) valid = valid && c.omega > 0.0 && c.omega < omega_max;
      if (valid) {
        new_rss = residual_ss(s, trial_offset, trial);
        if (new_rss < rss) {
          accepted = true;
          break;
        }
      }
      lambda *= 4.0;
      if (lambda > 1e16) break;
    }
    if (!accepted) {
      fit.converged = true;  // no step reduces the residual: a minimum to working precision
      break;
    }
    // Converged when the step lowered the RSS by less than 1e-4 σ̂² (σ̂² = RSS / (N − P)):
    // a change of one standard deviation in any parameter raises the RSS by σ̂², so no
    // parameter moved by more than 1 % of its spread. Also stop at a relative change of
    // 1e-12 (noise-free data).
    const double dof = std::max(1.0, static_cast<double>(n) - static_cast<double>(p));
    const bool small =
        rss - new_rss < 1e-4 * new_rss / dof || rss - new_rss < 1e-12 * std::max(rss, 1e-300);
    theta = new_theta;
    unpack(theta, offset, comps);
    rss = new_rss;
    lambda = std::max(lambda / 3.0, 1e-12);
    evaluate(s, offset, comps, model, &jac);
    r = y - model;
    if (small) {
      fit.converged = true;
      break;
    }
  }
  fit.iterations = std::min(it + 1, max_iterations);
  fit.offset = offset;
  fit.components = comps;
  fit.rss = rss;
  const double dof = static_cast<double>(n) - static_cast<double>(p);
  fit.noise_var = dof > 0 ? rss / dof : rss;
  return fit;
}

ModelFit log_decrement(const Samples& s, double noise_std) {
  const double mean = mean_of(s.y);
  double peak = 0.0;
  for (double v : s.y) peak = std::max(peak, std::abs(v - mean));
  const std::vector<Extremum> ext =
      half_cycle_extrema(s, mean, std::max(3.0 * noise_std, 0.02 * peak));
  if (ext.size() < 4) return {};
  // Period: the extremum times against their half-cycle count, by least squares (successive
  // extrema alternate in sign and lie half a period apart, so extremum i is half-cycle i).
  const std::size_t m = ext.size();
  VectorXd k(static_cast<Eigen::Index>(m)), t(static_cast<Eigen::Index>(m));
  for (std::size_t i = 0; i < m; ++i) {
    t(static_cast<Eigen::Index>(i)) = ext[i].time_s;
    k(static_cast<Eigen::Index>(i)) = static_cast<double>(i);
  }
  const double km = k.mean(), tm = t.mean();
  const double skk = (k.array() - km).square().sum();
  const double half_period = ((k.array() - km) * (t.array() - tm)).sum() / skk;
  const VectorXd t_resid = (t.array() - tm) - half_period * (k.array() - km);
  const double t_res = t_resid.squaredNorm();
  // Residuals correlated from one extremum to the next (a weaker line beating with the mode
  // shifts successive extrema alike) make the slope less certain than the independent-error
  // formula says: by 1 + 2ρ₁ for a lag-one correlation ρ₁ ≥ 0.
  const auto lag_one = [](const VectorXd& r) {
    double num = 0.0;
    for (Eigen::Index i = 1; i < r.size(); ++i) num += r(i) * r(i - 1);
    const double den = r.squaredNorm();
    return den > 0.0 ? std::clamp(num / den, 0.0, 0.9) : 0.0;
  };
  const double var_half =
      t_res / (static_cast<double>(m) - 2.0) / skk * (1.0 + 2.0 * lag_one(t_resid));
  const double omega = kPi / half_period;
  const double var_omega = omega * omega / (half_period * half_period) * var_half;
  // Decay: the logarithm of half the peak-to-peak of successive extrema (free of the offset;
  // its cosh(σT/4) bias is the same for every pair, so the slope is unbiased) against the
  // mid time, weighted by the squared amplitude (var ln p ∝ 1/p²).
  const std::size_t q = m - 1;
  MatrixXd x(static_cast<Eigen::Index>(q), 2);
  VectorXd lp(static_cast<Eigen::Index>(q)), w(static_cast<Eigen::Index>(q));
  for (std::size_t i = 0; i < q; ++i) {
    const double amp = 0.5 * (std::abs(ext[i].value) + std::abs(ext[i + 1].value));
    x(static_cast<Eigen::Index>(i), 0) = 1.0;
    x(static_cast<Eigen::Index>(i), 1) = 0.5 * (ext[i].time_s + ext[i + 1].time_s);
    lp(static_cast<Eigen::Index>(i)) = std::log(amp);
    w(static_cast<Eigen::Index>(i)) = amp * amp;
  }
  const MatrixXd xtwx = x.transpose() * w.asDiagonal() * x;
  const VectorXd beta = xtwx.ldlt().solve(x.transpose() * w.asDiagonal() * lp);
  const VectorXd res = lp - x * beta;
  const double s2 =
      (w.array() * res.array().square()).sum() / std::max(1.0, static_cast<double>(q) - 2.0);
  // Successive half peak-to-peaks share an extremum: their errors are correlated (ρ₁ = 1/2 for
  // equal spreads, more with a beat), which for a slope over many of them raises the variance
  // the independent-error formula gives by 1 + 2ρ₁ (at least the shared extremum's factor 2).
  const VectorXd wres = w.array().sqrt() * res.array();
  const MatrixXd cov = std::max(2.0, 1.0 + 2.0 * lag_one(wres)) * s2 * xtwx.inverse();
  return peak_method_fit(s, -beta(1), omega, cov(1, 1), var_omega);
}

ModelFit two_peak(const Samples& s, double noise_std) {
  const double mean = mean_of(s.y);
  double peak = 0.0;
  for (double v : s.y) peak = std::max(peak, std::abs(v - mean));
  const std::vector<Extremum> ext =
      half_cycle_extrema(s, mean, std::max(3.0 * noise_std, 0.02 * peak));
  // The first two maxima (adjacent peaks, one damped period apart).
  const Extremum* p1 = nullptr;
  const Extremum* p2 = nullptr;
  for (const Extremum& e : ext) {
    if (e.value <= 0.0) continue;
    if (!p1) {
      p1 = &e;
    } else {
      p2 = &e;
      break;
    }
  }
  if (!p1 || !p2) return {};
  // Eq. 10 gives the damped frequency ω_d = 2π/(t2 − t1), not ω_n; eq. 11's ratio is
  // e^{ζ ω_n T_d} = e^{δ}, so ζ/√(1 − ζ²) = δ/2π exactly: ζ = δ/√(4π² + δ²), ω_n = ω_d/√(1−ζ²).
  const double period = p2->time_s - p1->time_s;
  const double delta = std::log(p1->value / p2->value);
  const double omega_d = 2.0 * kPi / period;
  const double zeta = delta / std::sqrt(4.0 * kPi * kPi + delta * delta);
  const double omega_n = omega_d / std::sqrt(1.0 - zeta * zeta);
  const double sigma = zeta * omega_n;
  // Spread by propagating the sample noise through the peaks' parabolas.
  const double n2 = noise_std * noise_std;
  const double var_period = n2 * (p1->time_var + p2->time_var);
  const double var_omega = std::pow(omega_d / period, 2) * var_period;
  const double var_delta =
      n2 * (p1->value_var / (p1->value * p1->value) + p2->value_var / (p2->value * p2->value));
  // σ = δ / T_d: both contribute.
  double var_sigma = var_delta / (period * period) + std::pow(sigma / period, 2) * var_period;
  double var_omega_total = var_omega;
  // What the noise alone explains is not all a pair of peaks can be off by: a weaker line
  // beating with the mode, a frequency drifting with amplitude, distortion. The same reading
  // on the next pairs (up to eight) shows it: the spread of the single-pair estimates, when
  // larger, is the standard deviation of the first.
  std::vector<double> sig, om;
  const Extremum* prev = nullptr;
  for (const Extremum& e : ext) {
    if (e.value <= 0.0) continue;
    if (prev && sig.size() < 8) {
      const double t = e.time_s - prev->time_s;
      const double d = std::log(prev->value / e.value);
      const double z = d / std::sqrt(4.0 * kPi * kPi + d * d);
      sig.push_back(z * (2.0 * kPi / t) / std::sqrt(1.0 - z * z));
      om.push_back(2.0 * kPi / t);
    }
    prev = &e;
  }
  if (sig.size() >= 3) {
    const auto variance = [](const std::vector<double>& v) {
      double m = 0.0, q = 0.0;
      for (double x : v) m += x;
      m /= static_cast<double>(v.size());
      for (double x : v) q += (x - m) * (x - m);
      return q / static_cast<double>(v.size() - 1);
    };
    var_sigma = std::max(var_sigma, variance(sig));
    var_omega_total = std::max(var_omega_total, variance(om));
  }
  return peak_method_fit(s, sigma, omega_d, var_sigma, var_omega_total);
}

}  // namespace settle::detail
