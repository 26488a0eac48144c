// settle identify: the modes of the free decay in an accelerometer record.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>

#include "cli.hpp"
#include "identify_options.hpp"
#include "settle/error.hpp"
#include "settle/identify.hpp"
#include "settle/io.hpp"

namespace settle::cli {
namespace {

struct IdentifyArgs {
  std::string file;
  std::string signal;
  std::string time;
  std::optional<double> sample_rate_hz;
  IdentifyCliOptions identify;
  std::size_t modes = 0;
  std::vector<std::string> joints;
  std::size_t stop = 0;
  Format format = Format::text;
};

std::string fixed(double value, int digits) {
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.*f", digits, value);
  return buffer;
}

std::string general(double value) {
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.4g", value);
  return buffer;
}

std::string identify_text(const IdentifyResult& r) {
  std::string out = "method    " + std::string(to_string(r.method)) + "\n";
  out += "segment   " + fixed(r.segment.start_s, 4) + " .. " + fixed(r.segment.end_s, 4) + " s (" +
         std::to_string(r.segment.end - r.segment.begin) + " samples at " +
         general(r.sample_rate_hz) + " Hz" + (r.resampled ? ", resampled" : "") + "; fitted " +
         std::to_string(r.fit_samples) + " at " + general(r.fit_sample_rate_hz) + " Hz" +
         (r.decimation > 1 ? ", decimated by " + std::to_string(r.decimation) : "") + ")\n";
  out += "offset    " + general(r.offset) + " (removed)";
  if (r.clipped_samples > 0)
    out += "; " + std::to_string(r.clipped_samples) + " clipped samples excluded";
  if (r.quantum > 0.0) out += "; quantised in steps of " + general(r.quantum);
  out += "\n";
  if (!r.direction.empty()) {
    out += "direction";
    for (double d : r.direction) out += " " + fixed(d, 4);
    out += " (axes projected on the direction of largest motion)\n";
  }
  out += "fit       noise " + general(r.noise_std) + " per sample, R² " + fixed(r.r_squared, 5) +
         ", residual/noise floor " + fixed(r.misfit, 2) + ", " + std::to_string(r.model_order) +
         " model order\n\n";
  out +=
      "  #   frequency [Hz]            damping ratio           acceleration  displacement  "
      "SNR [dB]\n";
  for (std::size_t i = 0; i < r.modes.size(); ++i) {
    const IdentifiedMode& m = r.modes[i];
    char line[220];
    std::snprintf(line, sizeof line,
                  "%3zu  %10.5f ± %-10.2g  %9.6f ± %-10.2g  %10.4g  %12.4g  %8.1f%s\n", i,
                  m.frequency_hz, m.frequency_std_hz, m.damping_ratio, m.damping_std, m.amplitude,
                  m.displacement_amplitude, m.snr_db, m.dominant ? "  dominant" : "");
    out += line;
  }
  out +=
      "(amplitudes at the segment start: acceleration in the signal's units, displacement "
      "= acceleration / omega_n^2 in those units times s^2)\n";
  for (const IdentifiedMode& m : r.persistent)
    out += "     (persistent, not decaying: " + fixed(m.frequency_hz, 4) + " Hz, amplitude " +
           general(m.amplitude) + ")\n";
  if (!r.message.empty()) out += "\nnote: " + r.message + "\n";
  return out;
}

}  // namespace

void register_identify(CLI::App& app) {
  auto args = std::make_shared<IdentifyArgs>();
  auto* cmd = app.add_subcommand(
      "identify",
      "Identify the modes of the free decay in an accelerometer record (CSV): frequency, "
      "damping, acceleration and displacement amplitude, standard deviations that include the "
      "modes' drift over the window. Modes are listed by frequency; the one with the largest "
      "displacement is flagged dominant. The decay's start is found after the motion (or "
      "after each stop of --joint commands). JSON: {\"method\", \"segment\": {\"start_s\", "
      "\"end_s\"}, \"modes\": [{\"frequency_hz\", \"damping_ratio\", \"amplitude\", "
      "\"frequency_std_hz\", \"damping_std\", \"displacement_amplitude\", \"dominant\", "
      "...}], \"status\", \"message\", ...}, also when nothing is found (exit 4)");
  cmd->add_option("file", args->file, "CSV file with a header row")->required();
  cmd->add_option("--signal", args->signal,
                  "Acceleration column (default: the first column that is not the time); "
                  "A,B,C for several axes, projected on the direction of largest motion");
  cmd->add_option("--time", args->time,
                  "Time column [s], strictly increasing, uniform or not (default: time_s)");
  cmd->add_option("--sample-rate-hz", args->sample_rate_hz,
                  "Sample rate [Hz] of a uniformly sampled file without a time column (a usage "
                  "error with a file that has one)");
  add_identify_options(*cmd, args->identify);
  cmd->add_option("--modes", args->modes,
                  "Number of modes wanted, the most important by displacement amplitude "
                  "(0: every significant one); reported by frequency, the largest displacement "
                  "flagged dominant")
      ->check(non_negative_count())
      ->capture_default_str();
  cmd->add_option("--joint", args->joints,
                  "Joint command column [rad], repeated: identify the decay after each stop");
  cmd->add_option("--stop", args->stop, "With --joint: which stop to report, from 0")
      ->capture_default_str()
      ->check(non_negative_count());
  add_format_option(*cmd, args->format);
  cmd->callback([args, cmd] {
    // Options that would otherwise be ignored.
    if (cmd->count("--stop") > 0 && args->joints.empty())
      throw InvalidArgument("--stop picks a stop of the --joint commands; give --joint");
    IdentifyOptions options = to_identify_options(args->identify);
    options.modes = args->modes;
    options.validate();
    check_record_options(args->time, args->sample_rate_hz, "--sample-rate-hz");
    const CsvTable table = read_csv(args->file);
    const RecordColumns record =
        record_columns(table, args->time, args->sample_rate_hz, args->signal, "--sample-rate-hz");
    const std::vector<double>& time = record.time_s;
    const std::vector<std::string>& signals = record.signals;
    IdentifyResult result;
    if (!args->joints.empty()) {
      if (signals.size() != 1)
        throw InvalidArgument("--joint takes a single --signal column, not " +
                              std::to_string(signals.size()));
      std::vector<std::vector<double>> joints;
      for (const std::string& j : args->joints) joints.push_back(table.column(j));
      const auto stops = find_stops(time, joints);
      if (stops.empty()) {
        const std::string why =
            table.source + ": the joint commands never come to a stop after a move";
        if (args->format == Format::json) {
          IdentifyResult none;
          none.method = options.method;
          none.status = IdentifyStatus::no_decaying_mode;
          none.message = why;
          none.segment = {time.front(), time.back(), 0, time.size()};
          write_output("", identify_result_to_json(none) + "\n");
        }
        throw NoResult(why);
      }
      if (args->stop >= stops.size())
        throw InvalidArgument("--stop " + std::to_string(args->stop) + ": the log has " +
                              std::to_string(stops.size()) + " stops (0 .. " +
                              std::to_string(stops.size() - 1) + ")");
      const auto results = identify_stops(time, table.column(signals.front()), joints, options);
      result = results.at(args->stop);
    } else if (signals.size() == 1) {
      result = identify(time, table.column(signals.front()), options);
    } else {
      std::vector<std::vector<double>> axes;
      for (const std::string& s : signals) axes.push_back(table.column(s));
      result = identify_principal(time, axes, options);
    }
    // JSON carries the outcome either way (status and message); the exit code says it too.
    if (args->format == Format::json) write_output("", identify_result_to_json(result) + "\n");
    if (!result.ok()) throw NoResult(table.source + ": " + result.message);
    if (args->format != Format::json) write_output("", identify_text(result));
  });
}

}  // namespace settle::cli
