#include "cli.hpp"

#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <iostream>
#include <memory>
#include <numbers>
#include <sstream>

#include "settle/error.hpp"
#include "settle/io.hpp"

namespace settle::cli {

void add_format_option(CLI::App& command, Format& format) {
  command.add_option("--format", format, "Output format: text (for people, the default) or json")
      ->transform(CLI::CheckedTransformer(
          std::map<std::string, Format>{{"text", Format::text}, {"json", Format::json}},
          CLI::ignore_case));
}

namespace {

std::string with_role(std::string base, const std::string& role) {
  return role.empty() ? base : base + "; " + role;
}

}  // namespace

CLI::Option* add_robot_option(CLI::App& command, std::string& robot, const std::string& role) {
  return command.add_option(
      "--robot", robot,
      with_role("Robot description: a name in the robot data folder (cr16, cr16-linear, rig; "
                "share/settle/robots once installed, $SETTLE_DATA_DIR/robots if set) or a path "
                "to its JSON file",
                role));
}

CLI::Option* add_pose_option(CLI::App& command, std::string& pose_deg, const std::string& role) {
  return command.add_option(
      "--pose-deg", pose_deg,
      with_role("Commanded joint angles [deg], comma-separated, one per motor", role));
}

CLI::Option* add_pose_option(CLI::App& command, std::vector<double>& pose_deg,
                             const std::string& role) {
  return command
      .add_option("--pose-deg", pose_deg,
                  with_role("Commanded joint angles [deg], comma-separated, one per motor", role))
      ->delimiter(',');
}

std::string payload_help(const std::string& role) {
  return with_role("Payload on the flange [kg], within the description's limit (cr16: 16)", role);
}

void add_shaper_options(CLI::App& command, ShaperOptions& o, bool required_shaper) {
  std::string names;
  for (ShaperKind k : kAllShaperKinds)
    names += (names.empty() ? "" : ", ") + std::string(to_string(k));
  auto* shaper = command.add_option("--shaper", o.shaper, "Shaper design: " + names);
  if (required_shaper) shaper->required();
  command.add_option("--frequency-hz", o.frequency_hz, "Natural frequency of the mode [Hz]");
  command
      .add_option("--damping", o.damping,
                  "Damping ratio of the mode, in [0, 1); for si also a range ZLO:ZHI")
      ->capture_default_str();
  command.add_option("--mode", o.modes,
                     "A mode F:Z (frequency [Hz]:damping ratio), repeated for several modes, "
                     "instead of --frequency-hz/--damping");
  command.add_option("--vtol", o.vtol,
                     "Tolerated residual vibration of ei, ei2, ei3 and si, in [1e-5, 1) "
                     "(default 0.05)");
  command.add_option("--band-hz", o.band_hz,
                     "si: frequency band LO:HI [Hz] the shaper must cover (default f ± 20 %)");
  command
      .add_option("--sample-rate-hz", o.sample_rate_hz,
                  "Command rate [Hz] the impulses must lie on; 0 = continuous time")
      ->capture_default_str();
}

namespace {

double parse_number(std::string_view text, const std::string& what) {
  double value = 0.0;
  const auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (text.empty() || ec != std::errc() || ptr != text.data() + text.size()) {
    throw InvalidArgument(what + ": '" + std::string(text) + "' is not a number");
  }
  if (!std::isfinite(value)) {
    throw InvalidArgument(what + ": '" + std::string(text) + "' is not a finite number");
  }
  return value;
}

// Splits "A:B"; a single number gives A == B when `allow_single`.
std::pair<double, double> parse_pair(const std::string& text, const std::string& what,
                                     bool allow_single) {
  const auto colon = text.find(':');
  if (colon == std::string::npos) {
    if (!allow_single) throw InvalidArgument(what + ": '" + text + "' must be of the form A:B");
    const double v = parse_number(text, what);
    return {v, v};
  }
  return {parse_number(std::string_view(text).substr(0, colon), what),
          parse_number(std::string_view(text).substr(colon + 1), what)};
}

// The mode as the user gave it, checked against what a design accepts, in the options' words.
void check_option_mode(const Mode& mode, const std::string& option) {
  mode.validate(option);
  if (mode.frequency_hz < kMinDesignFrequencyHz || mode.frequency_hz > kMaxDesignFrequencyHz) {
    throw InvalidArgument("frequency " + format_number(mode.frequency_hz) + " Hz of " + option +
                          " must be in [" + format_number(kMinDesignFrequencyHz) + ", " +
                          format_number(kMaxDesignFrequencyHz) + "] Hz");
  }
}

}  // namespace

DesignRequest to_design_request(const ShaperOptions& o) {
  DesignRequest request;
  request.kind = parse_shaper_kind(o.shaper);
  if (o.vtol) {
    if (request.kind != ShaperKind::ei && request.kind != ShaperKind::ei2 &&
        request.kind != ShaperKind::ei3 && request.kind != ShaperKind::si) {
      throw InvalidArgument("--vtol applies to ei, ei2, ei3 and si; " + o.shaper +
                            " has no tolerance to set");
    }
    request.vtol = *o.vtol;
  }
  request.sample_rate_hz = o.sample_rate_hz;
  const bool is_si = request.kind == ShaperKind::si;
  const auto [zeta_lo, zeta_hi] = parse_pair(o.damping, "--damping", true);
  if (zeta_lo != zeta_hi) {
    if (!is_si)
      throw InvalidArgument("--damping " + o.damping +
                            ": a range of damping ratios applies to si "
                            "only; " +
                            o.shaper + " takes one value");
    request.damping_range = Range{zeta_lo, zeta_hi};
  }
  if (!o.band_hz.empty()) {
    if (!is_si) throw InvalidArgument("--band-hz is only meaningful for si");
    const auto [lo, hi] = parse_pair(o.band_hz, "--band-hz", false);
    if (!(lo >= kMinDesignFrequencyHz && hi <= kMaxDesignFrequencyHz)) {
      throw InvalidArgument("--band-hz " + o.band_hz + ": the band must lie within [" +
                            format_number(kMinDesignFrequencyHz) + ", " +
                            format_number(kMaxDesignFrequencyHz) + "] Hz");
    }
    request.band_hz = Range{lo, hi};
  }
  if (!o.modes.empty()) {
    if (o.frequency_hz) throw InvalidArgument("give either --mode or --frequency-hz, not both");
    for (const auto& m : o.modes) {
      const auto [f, z] = parse_pair(m, "--mode", false);
      request.modes.push_back({f, z});
      check_option_mode(request.modes.back(), "--mode " + m);
    }
  } else if (o.frequency_hz) {
    request.modes.push_back({*o.frequency_hz, 0.5 * (zeta_lo + zeta_hi)});
    check_option_mode(request.modes.back(), "--frequency-hz " + format_number(*o.frequency_hz) +
                                                " --damping " + o.damping);
  } else if (request.band_hz) {
    // si over a band alone: the band defines the frequencies; the mode is its centre.
    request.modes.push_back(
        {0.5 * (request.band_hz->low + request.band_hz->high), 0.5 * (zeta_lo + zeta_hi)});
  } else {
    throw InvalidArgument(
        "no mode given: use --frequency-hz F --damping Z, --mode F:Z, or for si --band-hz LO:HI");
  }
  return request;
}

CLI::Validator non_negative_count() {
  return CLI::Validator(
      [](std::string& text) {
        const auto first = text.find_first_not_of(" \t");
        if (first != std::string::npos && text[first] == '-')
          return "the count " + text + " must be a whole number >= 0";
        return std::string();
      },
      "UINT");
}

Range parse_band(const std::string& text, const std::string& what) {
  const auto [lo, hi] = parse_pair(text, what, false);
  return {lo, hi};
}

void check_record_options(const std::string& time, const std::optional<double>& rate_hz,
                          const std::string& rate_option) {
  if (!time.empty() && rate_hz)
    throw InvalidArgument("give either --time or " + rate_option + ", not both");
  if (rate_hz && !(*rate_hz > 0.0 && *rate_hz <= 1e9))
    throw InvalidArgument(rate_option + " " + format_number(*rate_hz) + " must be in (0, 1e9] Hz");
}

RecordColumns record_columns(const CsvTable& table, const std::string& time,
                             const std::optional<double>& rate_hz, const std::string& signal,
                             const std::string& rate_option) {
  const bool uniform = rate_hz.has_value();
  const std::string time_name = time.empty() ? "time_s" : time;
  if (uniform && table.has(time_name))
    throw InvalidArgument(table.source + " has a " + time_name + " column: " + rate_option +
                          " is for a file without one; leave it out "
                          "(or name the time column with --time and no rate)");
  RecordColumns out;
  if (uniform) {
    for (std::size_t i = 0; i < table.rows(); ++i)
      out.time_s.push_back(static_cast<double>(i) / *rate_hz);
  } else {
    out.time_s = table.column(time_name);
  }
  std::stringstream names(signal);
  for (std::string name; std::getline(names, name, ',');) out.signals.push_back(name);
  if (out.signals.empty()) {
    for (const std::string& c : table.columns) {
      if (c != time_name || uniform) {
        out.signals.push_back(c);
        break;
      }
    }
    if (out.signals.empty())
      throw InvalidData(table.source + ": no column to identify besides '" + time_name + "'");
  }
  return out;
}

void flush_stdout() {
  std::cout.flush();
  if (!std::cout || std::fflush(stdout) != 0) {
    const int error = errno;
    throw IoError(std::string("cannot write to standard output") +
                  (error ? std::string(": ") + std::strerror(error) : std::string()));
  }
}

void write_output(const std::string& path, const std::string& content) {
  if (path.empty() || path == "-") {
    errno = 0;
    std::cout << content;
    flush_stdout();
  } else {
    write_file_atomic(path, content);
  }
}

JointPose parse_pose_deg(const std::string& text) {
  std::vector<double> angles;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = text.find(',', start);
    const std::string field =
        text.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    double value = 0.0;
    const auto [ptr, ec] = std::from_chars(field.data(), field.data() + field.size(), value);
    if (field.empty() || ec != std::errc() || ptr != field.data() + field.size() ||
        !std::isfinite(value)) {
      throw InvalidArgument("--pose-deg: '" + field + "' is not a finite angle in degrees");
    }
    angles.push_back(value);
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  if (angles.size() != kPoseJointCount) {
    throw InvalidArgument("--pose-deg: " + std::to_string(angles.size()) +
                          " angles given, a pose has 6 (joint 1 to joint 6, degrees)");
  }
  JointPose pose{};
  for (std::size_t j = 0; j < kPoseJointCount; ++j) pose[j] = angles[j] * std::numbers::pi / 180.0;
  return pose;
}

void check_prediction(const ModePrediction& p, const std::string& where) {
  constexpr double kMaxRelativeStd = 0.25;
  if (p.clamped || !(p.frequency_std_hz <= kMaxRelativeStd * p.frequency_hz)) {
    char line[320];
    std::snprintf(line, sizeof line,
                  " the model predicts %.4g Hz +- %.4g Hz (1 std)%s, a spread above %.0f %% of "
                  "the frequency: the pose is too far outside the calibration to shape for; "
                  "calibrate there, or pass --allow-extrapolation",
                  p.frequency_hz, p.frequency_std_hz,
                  p.clamped ? ", clamped to the training range" : "", 100 * kMaxRelativeStd);
    throw InvalidArgument(where + line);
  }
}

std::function<void(std::size_t, std::size_t)> stderr_progress(std::string label, std::string unit,
                                                              std::size_t already_done) {
  using Clock = std::chrono::steady_clock;
  const bool terminal = isatty(STDERR_FILENO) != 0;
  const Clock::time_point start = Clock::now();
  auto last_line = std::make_shared<Clock::time_point>(start);
  return [=](std::size_t done, std::size_t total) {
    const Clock::time_point now = Clock::now();
    const double elapsed = std::chrono::duration<double>(now - start).count();
    // The rate counts this run's units only: a resumed run starts with some done.
    const double rate = elapsed > 0 && done > already_done
                            ? static_cast<double>(done - already_done) / elapsed
                            : 0.0;
    char eta[64] = "";
    if (rate > 0 && done < total) {
      const double left = static_cast<double>(total - done) / rate;
      std::snprintf(eta, sizeof eta, ", %.0f min %02.0f s left", std::floor(left / 60),
                    std::fmod(left, 60.0));
    }
    char line[256];
    std::snprintf(line, sizeof line, "%s: %zu/%zu %s, %.2f/s%s", label.c_str(), done, total,
                  unit.c_str(), rate, eta);
    if (terminal) {
      std::fprintf(stderr, "\r%s\x1b[K%s", line, done == total ? "\n" : "");
    } else {
      if (elapsed < 10.0 || std::chrono::duration<double>(now - *last_line).count() < 30.0) return;
      *last_line = now;
      std::fprintf(stderr, "%s\n", line);
    }
    std::fflush(stderr);
  };
}

}  // namespace settle::cli
