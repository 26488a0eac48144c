#pragma once
// Argument checks shared by the designs (design.cpp, design_ei.cpp, design_si.cpp).

#include <string_view>

#include "settle/mode.hpp"

namespace settle::detail {

/// Throws InvalidArgument unless `mode` is a valid mode (Mode::validate()) whose frequency is
/// in [kMinDesignFrequencyHz, kMaxDesignFrequencyHz] and, on a grid (sample_rate_hz > 0),
/// below the rate's Nyquist frequency; `sample_rate_hz` must be finite and ≥ 0.
void check_design_mode(const Mode& mode, double sample_rate_hz);

/// Throws InvalidArgument unless vtol is in [kMinVtol, 1); `who` names the design ("ei2").
void check_vtol(double vtol, std::string_view who);

}  // namespace settle::detail
