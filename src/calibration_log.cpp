// Calibration from a recorded log: the stops in the joint commands, each rest identified
// (calibration_log.hpp). No simulation: the twin's runs use it as a real arm's log does.

#include "settle/calibration_log.hpp"

#include <cmath>
#include <map>

#include "settle/error.hpp"
#include "settle/servo.hpp"

namespace settle {
namespace {

/// A mode counts as excited by the stop when its displacement amplitude is at least this share
/// of the dominant mode's (extract_calibration()).
constexpr double kFirstModeDisplacementShare = 0.05;
/// A free decay after a stop fills the rest that follows; a decay window on less than this
/// share of the rest means the arm moved again inside it (the drives' friction sticking and
/// slipping, a disturbance), and the modes of a short stretch between those motions are not
/// the stop's first mode (extract_calibration()).
constexpr double kMinDecayShareOfRest = 0.5;

}  // namespace

std::vector<std::pair<std::string, std::size_t>> CalibrationReport::failure_counts() const {
  std::map<std::string, std::size_t> counts;
  for (const std::string& r : reasons) {
    if (r.empty()) continue;
    ++counts[r.substr(0, r.find(':'))];
  }
  return {counts.begin(), counts.end()};
}

CalibrationReport extract_calibration(std::span<const double> time_s,
                                      std::span<const std::vector<double>> commands_rad,
                                      std::span<const std::vector<double>> acc, double payload_kg,
                                      const IdentifyOptions& options) {
  if (commands_rad.size() != kPoseJointCount) {
    throw InvalidData("calibration log: " + std::to_string(commands_rad.size()) +
                      " joint commands; 6 are needed");
  }
  if (!std::isfinite(payload_kg) || payload_kg < 0.0) {
    throw InvalidArgument("calibration log: payload " + format_number(payload_kg) +
                          " kg must be finite and >= 0");
  }
  const std::vector<Stop> stops = find_stops(time_s, commands_rad);
  CalibrationReport report;
  for (const Stop& stop : stops) {
    CalibrationSample sample;
    // The pose is the command in the middle of the rest: the stop is detected when the speed
    // falls below the threshold, a few samples before the S-curve's tail reaches the pose, and
    // the next move's first samples lie below it too.
    const std::size_t middle = stop.index + (stop.end_index - stop.index) / 2;
    for (std::size_t j = 0; j < kPoseJointCount; ++j) sample.pose_rad[j] = commands_rad[j][middle];
    sample.payload_kg = payload_kg;
    std::string reason;
    // The window is the rest after the stop; identify finds the decay's start inside it (the
    // servo lags the command by a few ms).
    const IdentifyOptions& o = options;
    const std::size_t begin = stop.index, end = stop.end_index;
    if (end - begin < 16) {
      reason =
          "too-short: the rest after the stop holds " + std::to_string(end - begin) + " samples";
    } else {
      const std::span<const double> t = time_s.subspan(begin, end - begin);
      std::vector<std::vector<double>> window;
      for (const auto& a : acc)
        window.emplace_back(a.begin() + static_cast<std::ptrdiff_t>(begin),
                            a.begin() + static_cast<std::ptrdiff_t>(end));
      const IdentifyResult r = identify_principal(t, window, o);
      const double rest_s = t.back() - t.front(), decay_s = r.segment.end_s - r.segment.start_s;
      if (!r.ok()) {
        reason = std::string(to_string(r.status)) + ": " + r.message;
      } else if (decay_s < kMinDecayShareOfRest * rest_s) {
        reason = "disturbed-rest: the free decay found covers " + format_number(decay_s) + " s (" +
                 format_number(r.segment.start_s) + " .. " + format_number(r.segment.end_s) +
                 " s) of the " + format_number(rest_s) + " s rest; the arm moved again inside it";
      } else {
        // The first mode: the lowest frequency among the modes that carry a real share of the
        // stop's displacement, identify()'s importance rule (acceleration / ω²: what the tool
        // overshoots by), at least kFirstModeDisplacementShare of the dominant mode's. A strong
        // higher mode is a wrist mode; a weak low line may be noise. A decay whose frequency
        // drifts with its amplitude is fitted with extra components next to the real mode;
        // identify() reports them as part of it.
        const IdentifiedMode* dominant = r.dominant();
        const IdentifiedMode* best = nullptr;
        for (const IdentifiedMode& m : r.modes) {
          if (m.displacement_amplitude <
              kFirstModeDisplacementShare * dominant->displacement_amplitude)
            continue;
          if (best == nullptr || m.frequency_hz < best->frequency_hz) best = &m;
        }
        if (best->damping_ratio < 0.0 || best->damping_ratio >= 1.0) {
          reason = "bad-damping: identified damping ratio " + format_number(best->damping_ratio);
        } else {
          sample.frequency_hz = best->frequency_hz;
          sample.damping_ratio = best->damping_ratio;
          sample.frequency_std_hz = best->frequency_std_hz;
          sample.damping_std = best->damping_std;
          sample.quality = r.r_squared;
        }
      }
    }
    sample.status = reason.empty() ? SampleStatus::identified : SampleStatus::failed;
    report.dataset.samples.push_back(sample);
    report.reasons.push_back(reason);
  }
  return report;
}

CalibrationReport calibration_report_from_log(const CsvTable& log, double payload_kg,
                                              const IdentifyOptions& options) {
  auto column = [&](std::size_t j) -> const std::vector<double>& {
    const std::string k = std::to_string(j + 1);
    for (const std::string& name : {"q" + k + "_cmd", "q" + k, "J" + k + "_cmd"}) {
      if (log.has(name)) return log.column(name);
    }
    throw InvalidData(log.source + ": no command column for joint " + k + " (q" + k + "_cmd, q" +
                      k + " or J" + k + "_cmd); columns are time_s, q1_cmd..q6_cmd, acc_x, " +
                      "acc_y, acc_z");
  };
  std::vector<std::vector<double>> commands;
  for (std::size_t j = 0; j < kPoseJointCount; ++j) commands.push_back(column(j));
  std::vector<std::vector<double>> acc;
  for (const char* a : {"acc_x", "acc_y", "acc_z"}) acc.push_back(log.column(a));
  CalibrationReport report =
      extract_calibration(log.column("time_s"), commands, acc, payload_kg, options);
  // Encoders, when the log has them: the servo lag.
  std::vector<std::vector<double>> encoders;
  for (std::size_t j = 0; j < kPoseJointCount; ++j) {
    const std::string k = std::to_string(j + 1);
    if (log.has("q" + k + "_actual")) {
      encoders.push_back(log.column("q" + k + "_actual"));
    } else if (log.has("J" + k + "_cmd") && log.has("J" + k)) {
      encoders.push_back(log.column("J" + k));
    }
  }
  if (encoders.size() == kPoseJointCount) {
    // Without a lag the model explains, the model command does not invert one.
    report.dataset.servo = estimate_servo(log.column("time_s"), commands, encoders).value;
  }
  return report;
}

CalibrationDataset calibrate_from_log(const CsvTable& log, double payload_kg,
                                      const IdentifyOptions& options) {
  return calibration_report_from_log(log, payload_kg, options).dataset;
}

}  // namespace settle
