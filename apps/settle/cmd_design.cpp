// settle design and settle sensitivity.

#include <cstdio>
#include <iostream>
#include <memory>

#include "cli.hpp"
#include "settle/error.hpp"
#include "settle/io.hpp"
#include "settle/robustness.hpp"

namespace settle::cli {
namespace {

std::string fixed(double value, int digits) {
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.*f", digits, value);
  return buffer;
}

// The mode the robustness figures refer to: the design mode, or the band centre for si.
Mode reference_mode(const DesignRequest& request) {
  return request.modes.front();
}

std::string design_text(const Shaper& shaper, const DesignRequest& request) {
  const Mode ref = reference_mode(request);
  std::string out = "shaper   " + shaper.name + "\n";
  for (std::size_t i = 0; i < shaper.modes.size(); ++i) {
    out += "mode " + std::to_string(i) + "   f = " + fixed(shaper.modes[i].frequency_hz, 4) +
           " Hz (" + fixed(shaper.modes[i].omega_rad_s(), 3) +
           " rad/s), zeta = " + fixed(shaper.modes[i].damping_ratio, 4) + "\n";
  }
  if (request.kind == ShaperKind::si && request.band_hz) {
    out += "band     " + fixed(request.band_hz->low, 4) + " .. " + fixed(request.band_hz->high, 4) +
           " Hz, V <= " + fixed(100 * request.vtol, 2) + " %\n";
  }
  out += "rate     " +
         (shaper.sample_rate_hz > 0 ? fixed(shaper.sample_rate_hz, 3) + " Hz"
                                    : std::string("continuous")) +
         "\n\n";
  out += "  #     time [s]    amplitude\n";
  for (std::size_t i = 0; i < shaper.impulses.size(); ++i) {
    char line[96];
    std::snprintf(line, sizeof line, "%3zu  %11.6f  %11.6f\n", i, shaper.impulses[i].time_s,
                  shaper.impulses[i].amplitude);
    out += line;
  }
  out += "\nduration " + fixed(shaper.duration_s(), 6) + " s (" +
         fixed(shaper.duration_s() * ref.frequency_hz, 3) + " periods of " +
         fixed(ref.frequency_hz, 4) + " Hz)\n";
  out += "residual V at the mode and at frequency errors (zeta = " + fixed(ref.damping_ratio, 4) +
         "):\n";
  for (double e : {-0.2, -0.1, 0.0, 0.1, 0.2}) {
    const double v =
        residual_vibration(shaper, Mode{ref.frequency_hz * (1 + e), ref.damping_ratio});
    char line[96];
    std::snprintf(line, sizeof line, "  %+4.0f %%  %10.4f %%\n", 100 * e, 100 * v);
    out += line;
  }
  const double vtol = request.vtol;
  const InsensitivityBand band = insensitivity_band(shaper, ref, vtol);
  out += "insensitivity width at V <= " + fixed(100 * vtol, 2) + " %: " + fixed(band.width, 4) +
         " (" + fixed(band.low_hz, 4) + " .. " + fixed(band.high_hz, 4) + " Hz)\n";
  return out;
}

struct DesignArgs {
  ShaperOptions shaper;
  Format format = Format::text;
};

struct SensitivityArgs {
  ShaperOptions shaper;
  double from_hz = 0.0;
  double to_hz = 0.0;
  int points = 201;
  std::string output;
};

}  // namespace

void register_design(CLI::App& app) {
  auto args = std::make_shared<DesignArgs>();
  auto* cmd = app.add_subcommand("design", "Design an input shaper for one or several modes");
  add_shaper_options(*cmd, args->shaper);
  add_format_option(*cmd, args->format);
  cmd->callback([args] {
    const DesignRequest request = to_design_request(args->shaper);
    const Shaper shaper = design(request);
    write_output("", args->format == Format::json ? shaper_to_json(shaper) + "\n"
                                                  : design_text(shaper, request));
  });
}

void register_sensitivity(CLI::App& app) {
  auto args = std::make_shared<SensitivityArgs>();
  auto* cmd = app.add_subcommand(
      "sensitivity", "Residual vibration V(f) of a shaper over a frequency range, as CSV");
  add_shaper_options(*cmd, args->shaper);
  cmd->add_option("--from-hz", args->from_hz, "Lowest evaluated frequency [Hz]")->required();
  cmd->add_option("--to-hz", args->to_hz, "Highest evaluated frequency [Hz]")->required();
  cmd->add_option("--points", args->points, "Number of evaluated frequencies, 2 to 1000000")
      ->capture_default_str();
  cmd->add_option("-o,--output", args->output, "Output CSV file (default: stdout)");
  cmd->callback([args] {
    const DesignRequest request = to_design_request(args->shaper);
    const Shaper shaper = design(request);
    const auto curve = sensitivity_curve(shaper, reference_mode(request).damping_ratio,
                                         args->from_hz, args->to_hz, args->points);
    std::vector<std::vector<double>> columns(2);
    for (const auto& p : curve) {
      columns[0].push_back(p.frequency_hz);
      columns[1].push_back(p.residual);
    }
    write_output(args->output, format_csv({"frequency_hz", "residual"}, columns));
  });
}

}  // namespace settle::cli
