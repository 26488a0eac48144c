#pragma once
/// \file error.hpp
/// The settle::Error hierarchy and the rule for what is an error. Invalid input throws one of
/// these, with a message that names the value, where it came from and the allowed range
/// (InvalidArgument, InvalidData, IoError). An expected outcome on valid input — no decay in a
/// record, no shaper that meets a specification, no stable rest at a pose, no servo lag a log
/// explains — is not an error where a caller goes on from it: those functions return a status
/// (IdentifyResult::status, or an Outcome from try_design(), Robot::try_modes(),
/// estimate_servo()). The functions that return only a value (design(), si(), ei3(),
/// Robot::modes(), the fits) are for callers to whom "nothing" ends the work: they throw
/// NoResult, which the CLI reports with exit code 4.

#include <optional>
#include <stdexcept>
#include <string>
#include <utility>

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

/// The result of a computation on valid input that may find nothing: the value, or a message
/// saying why there is none.
template <class T>
struct Outcome {
  /// The value; empty when there is none.
  std::optional<T> value;
  /// Why there is no value (empty when there is one).
  std::string message;

  [[nodiscard]] bool ok() const { return value.has_value(); }
  /// The value, or NoResult with the message.
  [[nodiscard]] T take() && {
    if (!value) throw NoResult(message);
    return std::move(*value);
  }
};

/// Formats a double the way settle's messages and to_string() do: shortest round-trip form.
std::string format_number(double value);

}  // namespace settle
