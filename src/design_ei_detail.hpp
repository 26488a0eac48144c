#pragma once
// The EI family's Newton solve, reachable by bench/ei_seed_fit.cpp (which fits the warm start
// of design_ei_seed.inc to its results) and by tests/test_design.cpp (which checks that the
// warm start and the published start reach the same shaper).

#include <array>

namespace settle::detail {

/// Where the Newton solve of the m-hump EI constraints starts.
enum class EiStart {
  /// The fitted warm start (design_ei_seed.inc) inside its domain (ei_warm_start_domain()),
  /// the published start elsewhere; the published start, then continuation, if that fails.
  automatic,
  /// Singhose's 1997 curve fit (m = 1) or the undamped closed forms with damped times and
  /// geometric amplitude decay (m = 2, 3); continuation in ζ from ζ = 0 if that fails.
  published,
};

/// The unknowns of the m-hump EI, m + 2 impulses: amplitudes A_0…A_{m+1}, times t_1…t_{m+1}
/// in units of 1/f_n (t_0 = 0), then the free zero and the free hump frequencies as ratios
/// f / f_n (the middle feature is pinned at 1 and not listed). 7, 11 or 15 values.
struct EiSolution {
  int size = 0;                ///< number of unknowns: 7, 11 or 15
  std::array<double, 15> x{};  ///< the unknowns, x[0, size)
  int newton_steps = 0;        ///< Newton steps taken, over every start tried
};

/// Solves the constraints of the `humps`-hump EI (1, 2 or 3) at damping ratio `zeta` and
/// tolerance `vtol` (both already checked); false when no positive solution was found.
bool solve_ei(int humps, double zeta, double vtol, EiStart start, EiSolution& out);

/// The fitted warm start's domain: ζ ∈ [0, zeta_max], V ∈ [vtol_low, vtol_high].
struct EiWarmStartDomain {
  double zeta_max = 0.0;
  double vtol_low = 0.0;
  double vtol_high = 0.0;
};

/// Degree of the fitted warm start's Chebyshev polynomials, in ζ and in √V alike.
inline constexpr int kEiWarmStartDegree = 6;

/// The domain of the fitted warm start of the `humps`-hump EI (1, 2 or 3).
EiWarmStartDomain ei_warm_start_domain(int humps);

/// The published start of the `humps`-hump EI at (zeta, vtol), packed like EiSolution::x:
/// the base that the fitted warm start corrects. Returns the number of unknowns.
int ei_published_start(int humps, double zeta, double vtol, std::array<double, 15>& x);

}  // namespace settle::detail
