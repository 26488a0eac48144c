#pragma once
/// \file range.hpp
/// Range: a closed interval of a quantity, as the designs, the identification and tune take it.

namespace settle {

/// A closed interval [low, high] of a quantity (frequency [Hz] or damping ratio).
struct Range {
  double low = 0.0;
  double high = 0.0;
  friend bool operator==(const Range&, const Range&) = default;
};

}  // namespace settle
