#pragma once
/// \file error.hpp
/// The settle::Error hierarchy. Invalid input found at setup throws one of these, with a
/// message that names the value, where it came from and the allowed range. Expected outcomes
/// (no decay found, an ill-conditioned fit) are not errors: they come back as a status.

#include <stdexcept>
#include <string>

namespace settle {

/// Base of every exception settle throws on purpose.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A parameter passed by the caller is outside its allowed range (a damping ratio of 1.2, a
/// reversed band, an unknown shaper name). The CLI maps it to exit code 2 (bad usage).
class InvalidArgument : public Error {
 public:
  using Error::Error;
};

/// Data read from a file or a stream is malformed or inconsistent (a NaN in a CSV row,
/// non-increasing time, a missing column). The CLI maps it to exit code 3 (bad input data).
class InvalidData : public Error {
 public:
  using Error::Error;
};

/// A file could not be opened, read or written. The CLI maps it to exit code 3.
class IoError : public Error {
 public:
  using Error::Error;
};

/// Nothing could be computed from valid input (no decaying mode in a record, an infeasible
/// specification). The CLI maps it to exit code 4 (no result).
class NoResult : public Error {
 public:
  using Error::Error;
};

/// Formats a double the way settle's messages and to_string() do: shortest round-trip form.
std::string format_number(double value);

}  // namespace settle
