#pragma once
// Shared pieces of the settle command-line tool: exit codes, output format, the shaper options
// that design, sensitivity and shape have in common.

#include <CLI/CLI.hpp>
#include <functional>
#include <iosfwd>
#include <optional>
#include <string>
#include <vector>

#include "settle/design.hpp"
#include "settle/io.hpp"
#include "settle/pose_model.hpp"

namespace settle::cli {

/// Exit codes of the command-line contract (README.md): 1 is an internal failure (a bug, or
/// out of memory), never a crash.
enum ExitCode : int {
  kOk = 0,
  kFailure = 1,
  kBadUsage = 2,
  kBadInput = 3,
  kNoResult = 4,
  /// A robot fault before any motion was sent (connection, protocol, robot not ready).
  kRobotFault = 5,
  /// A motion was started and then stopped (fault, protective stop, Ctrl-C).
  kMotionStopped = 6,
};

/// Output format of a command that prints a result.
enum class Format { text, json };

/// Adds `--format text|json` to a command.
void add_format_option(CLI::App& command, Format& format);

/// The shaper options of `settle design` (also used by sensitivity and shape).
struct ShaperOptions {
  std::string shaper;
  std::optional<double> frequency_hz;
  std::string damping = "0";       // "Z" or, for si, "ZLO:ZHI"
  std::vector<std::string> modes;  // "F:Z" repeated
  std::optional<double> vtol;      // ei, ei2, ei3, si only (default 0.05)
  std::string band_hz;             // "LO:HI"
  double sample_rate_hz = 0.0;
};

/// Adds --shaper, --frequency-hz, --damping, --mode, --vtol, --band-hz, --sample-rate-hz.
/// With `required_shaper` false, --shaper is optional (shape can take --model instead).
void add_shaper_options(CLI::App& command, ShaperOptions& options, bool required_shaper = true);

/// Turns the parsed options into a design request; throws settle::InvalidArgument on
/// inconsistent or malformed values.
DesignRequest to_design_request(const ShaperOptions& options);

/// The options of the robot, the pose and the payload, declared by every command that takes
/// them with one help text (`role` appended: what the command does with it).
/// --robot NAME|FILE.
CLI::Option* add_robot_option(CLI::App& command, std::string& robot, const std::string& role);
/// --pose-deg A,B,C,… as text (parse_pose_deg() reads it).
CLI::Option* add_pose_option(CLI::App& command, std::string& pose_deg, const std::string& role);
/// --pose-deg A,B,C,… as a list of angles [deg].
CLI::Option* add_pose_option(CLI::App& command, std::vector<double>& pose_deg,
                             const std::string& role);
/// The help text of --payload-kg: the shared sentence, then `role`.
std::string payload_help(const std::string& role);
/// --payload-kg M for a value, optional value, list or text (a range) `payload`.
template <class T>
CLI::Option* add_payload_option(CLI::App& command, T& payload, const std::string& role) {
  return command.add_option("--payload-kg", payload, payload_help(role));
}

/// Six comma-separated finite angles [deg] (--pose-deg) in radians; throws InvalidArgument
/// naming the bad field or the count. The limits are the robot's (checked by the caller).
JointPose parse_pose_deg(const std::string& text);

/// Refuses (InvalidArgument: `where` followed by the prediction and the way out) a prediction
/// clamped to the training range or whose 1-std spread exceeds 25 % of its frequency: far
/// outside the calibration, where the model's widened std says it no longer knows
/// (docs/trajectories.md). Callers skip it with --allow-extrapolation.
void check_prediction(const ModePrediction& p, const std::string& where);

/// Progress of a long run on stderr, as (done, total) units arrive: on a terminal one line
/// redrawn in place ("label: done/total unit, rate/s, time left"); otherwise (a log file) a
/// plain line every 30 s once the run has taken 10 s, so short runs and pipes stay quiet.
/// The rate counts the units past `already_done` (those a resumed run started with). Not
/// thread-safe: call it from one thread at a time.
std::function<void(std::size_t done, std::size_t total)> stderr_progress(
    std::string label, std::string unit, std::size_t already_done = 0);

/// Registers a subcommand. Every file cmd_*.cpp provides one of these; main.cpp calls them.
void register_design(CLI::App& app);
void register_sensitivity(CLI::App& app);
void register_fit(CLI::App& app);
void register_predict(CLI::App& app);
void register_modes(CLI::App& app);
void register_simulate(CLI::App& app);
void register_shape(CLI::App& app);
void register_trajectory(CLI::App& app);
void register_evaluate(CLI::App& app);
void register_demo(CLI::App& app);
void register_calibrate(CLI::App& app);
void register_identify(CLI::App& app);
void register_run(CLI::App& app);
void register_record(CLI::App& app);
void register_tune(CLI::App& app);

/// A check for an option read into an unsigned count: rejects a leading minus sign (the
/// conversion would wrap "-1" to 18446744073709551615) with a message naming the value.
CLI::Validator non_negative_count();

/// Parses a band "LO:HI" [Hz] given to option `what`; throws InvalidArgument if malformed.
Range parse_band(const std::string& text, const std::string& what);

/// The time stamps and signal columns of an accelerometer record (settle identify, tune).
struct RecordColumns {
  /// Time of every row [s]: the time column, or row / rate for a uniformly sampled file.
  std::vector<double> time_s;
  /// The signal columns to identify, at least one.
  std::vector<std::string> signals;
};

/// Checks a record's --time / rate options before the file is read: not both, and the rate
/// (option `rate_option`) in (0, 1e9] Hz. Throws InvalidArgument.
void check_record_options(const std::string& time, const std::optional<double>& rate_hz,
                          const std::string& rate_option);

/// The record's columns: `time` names the time column (empty: time_s) unless `rate_hz` samples
/// a file without one uniformly from 0; `signal` lists columns "A,B,C" (empty: the first column
/// that is not the time). Throws InvalidArgument for a rate with a file that has a time column,
/// InvalidData for a missing column.
RecordColumns record_columns(const CsvTable& table, const std::string& time,
                             const std::optional<double>& rate_hz, const std::string& signal,
                             const std::string& rate_option);

/// Flushes stdout; throws IoError with the reason when what was written did not get through
/// (a full disk, a closed descriptor), so that a lost result is never exit 0.
void flush_stdout();

/// Writes text to a file atomically or, for "-" or empty, to stdout (see flush_stdout()).
void write_output(const std::string& path, const std::string& content);

}  // namespace settle::cli
