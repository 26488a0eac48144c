// settle evaluate: random rest-to-rest moves on the twin, unshaped and with ZV, ZVD, EI, EI2, EI3
// and a robust SI designed from a pose model, measured from the TCP accelerometer.

#include <unistd.h>

#include <cctype>
#include <cstdio>
#include <iostream>
#include <memory>
#include <numbers>
#include <optional>

#include "cli.hpp"
#include "evaluation_output.hpp"
#include "settle/error.hpp"
#include "settle/io.hpp"
#include "settle/model_io.hpp"

namespace settle::cli {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

struct EvaluateArgs {
  std::string robot = "cr16";
  std::string model;
  std::size_t poses = 30;
  std::uint64_t seed = 1;
  double command_rate_hz = 500.0;
  double record_s = 5.0;
  double block_s = 5e-3;
  double accel_rate_hz = 2000.0;
  std::size_t threads = 0;
  std::size_t modes = 2;
  std::optional<double> servo_bandwidth_hz;
  double smoothing = 0.01;
  std::size_t smoothing_boxes = 1;
  std::vector<std::string> command_shapers;
  double payload_error = 0.0;
  double stiffness_error = 0.0;
  std::string payload_kg;
  Format format = Format::text;
};

nlohmann::ordered_json metrics_json(const MoveMetrics& m, const MoveMetrics& unshaped) {
  return {{"peak_residual_mps2", m.peak_residual_mps2},
          {"reduction", reduction(unshaped, m)},
          {"delay_s", m.delay_s},
          {"settle_s", m.settle_time_s},
          {"settled", m.settled},
          {"total_s", m.total_time_s},
          {"flange_error_m", m.flange_error_m}};
}

nlohmann::ordered_json deg_array(const std::vector<double>& rad) {
  nlohmann::ordered_json a = nlohmann::ordered_json::array();
  for (double q : rad) a.push_back(q / kDeg);
  return a;
}

}  // namespace

std::string evaluation_text(const EvaluationResult& r) {
  const auto& names = r.names;
  std::string out =
      "  #   q1     q2     q3     q4     q5     q6  [deg]   m[kg]  f_pred  f_true [Hz]  "
      "peak0[m/s2]";
  char line[256];
  for (std::size_t s = 1; s < names.size(); ++s) {
    std::string upper = names[s];
    for (char& ch : upper) ch = static_cast<char>(std::toupper(static_cast<unsigned char>(ch)));
    std::snprintf(line, sizeof line, " %6s", (upper + "%").c_str());
    out += line;
  }
  out += "\n";
  for (std::size_t i = 0; i < r.cases.size(); ++i) {
    const EvaluationCase& c = r.cases[i];
    std::snprintf(line, sizeof line, "%3zu", i + 1);
    out += line;
    for (double q : c.move.to_rad) {
      std::snprintf(line, sizeof line, " %6.1f", q / kDeg);
      out += line;
    }
    std::snprintf(line, sizeof line, "  %6.2f  %6.3f  %6.3f       %8.3f  ", c.move.payload_kg,
                  c.prediction.frequency_hz, c.truth.frequency_hz,
                  c.runs.front().peak_residual_mps2);
    out += line;
    for (std::size_t s = 1; s < names.size(); ++s) {
      std::snprintf(line, sizeof line, " %6.1f", 100 * reduction(c.runs.front(), c.runs[s]));
      out += line;
    }
    out += "\n";
  }
  std::snprintf(line, sizeof line,
                "\nmedian frequency error of the model at the targets: %.2f %%\n\n",
                100 * r.median_frequency_error);
  out += line;
  out +=
      "method    median reduction  P10 reduction  median delay [s]  median settle [s]  unsettled"
      "  flange error at rest median / max [mm]\n";
  for (const ShaperSummary& s : r.summary) {
    std::snprintf(
        line, sizeof line, "%-8s  %14.1f %%  %11.1f %%  %16.3f  %17.3f  %9zu  %10.4f / %.4f\n",
        s.shaper.c_str(), 100 * s.median_reduction, 100 * s.p10_reduction, s.median_delay_s,
        s.median_settle_s, s.unsettled, 1e3 * s.median_flange_error_m, 1e3 * s.max_flange_error_m);
    out += line;
  }
  return out;
}

nlohmann::ordered_json evaluation_json(const EvaluationResult& r) {
  nlohmann::ordered_json j;
  j["median_frequency_error"] = r.median_frequency_error;
  j["shapers"] = nlohmann::ordered_json::object();
  for (const ShaperSummary& s : r.summary) {
    j["shapers"][s.shaper] = {{"median_reduction", s.median_reduction},
                              {"p10_reduction", s.p10_reduction},
                              {"median_delay_s", s.median_delay_s},
                              {"median_settle_s", s.median_settle_s},
                              {"unsettled", s.unsettled},
                              {"median_flange_error_m", s.median_flange_error_m},
                              {"max_flange_error_m", s.max_flange_error_m}};
  }
  j["cases"] = nlohmann::ordered_json::array();
  for (const EvaluationCase& c : r.cases) {
    nlohmann::ordered_json cj;
    cj["from_deg"] = deg_array(c.move.from_rad);
    cj["to_deg"] = deg_array(c.move.to_rad);
    cj["payload_kg"] = c.move.payload_kg;
    cj["predicted"] = {{"frequency_hz", c.prediction.frequency_hz},
                       {"damping_ratio", c.prediction.damping_ratio},
                       {"frequency_std_hz", c.prediction.frequency_std_hz},
                       {"damping_std", c.prediction.damping_std},
                       {"extrapolated", c.prediction.extrapolated}};
    cj["truth"] = {{"frequency_hz", c.truth.frequency_hz},
                   {"damping_ratio", c.truth.damping_ratio}};
    cj["shaped_modes"] = nlohmann::ordered_json::array();
    for (const ModePrediction& p : c.shaped_modes)
      cj["shaped_modes"].push_back(
          {{"frequency_hz", p.frequency_hz}, {"damping_ratio", p.damping_ratio}});
    cj["runs"] = nlohmann::ordered_json::object();
    for (const MoveMetrics& m : c.runs) cj["runs"][m.shaper] = metrics_json(m, c.runs.front());
    j["cases"].push_back(cj);
  }
  return j;
}

void register_evaluate(CLI::App& app) {
  auto args = std::make_shared<EvaluateArgs>();
  auto* cmd = app.add_subcommand(
      "evaluate",
      "Random moves on the twin, unshaped and with ZV, ZVD, EI, EI2, EI3 and robust SI designed "
      "from "
      "a pose model: reduction of the peak residual acceleration, delay, settle time");
  add_robot_option(*cmd, args->robot, "the twin the moves run on (six axes)")
      ->capture_default_str();
  cmd->add_option("--model", args->model, "Pose model file (settle fit -o MODEL.json)")->required();
  cmd->add_option("--poses", args->poses, "Number of random moves, in [1, 100000]")
      ->check(non_negative_count())
      ->capture_default_str();
  cmd->add_option("--seed", args->seed, "Seed of poses, payloads and noise")
      ->check(non_negative_count())
      ->capture_default_str();
  cmd->add_option("--command-rate-hz", args->command_rate_hz,
                  "Controller setpoint rate [Hz]; the shapers are designed on its grid")
      ->capture_default_str();
  cmd->add_option("--record-s", args->record_s,
                  "Seconds recorded after the unshaped command ends, in (0, 60]")
      ->capture_default_str();
  cmd->add_option("--block-s", args->block_s,
                  "Accelerometer block average before the measurement [s], in [0, 0.1]")
      ->capture_default_str();
  cmd->add_option("--accel-rate-hz", args->accel_rate_hz,
                  "Accelerometer sample rate of the twin [Hz], in [200, 1e6]")
      ->capture_default_str();
  cmd->add_option("--threads", args->threads, "Worker threads (0: all cores)")
      ->check(non_negative_count())
      ->capture_default_str();
  cmd->add_option("--modes", args->modes,
                  "Modes the shapers cancel, in [1, 4] (a quadratic model predicts one)")
      ->check(non_negative_count())
      ->capture_default_str();
  cmd->add_option("--servo-bandwidth-hz", args->servo_bandwidth_hz,
                  "Model commands: the controller's servo bandwidth to invert [Hz] (0: none; "
                  "default: the physics model's fitted one)");
  cmd->add_option("--smoothing", args->smoothing,
                  "Model commands: smoothing box width [s], or first-mode periods when negative")
      ->capture_default_str();
  cmd->add_option("--smoothing-boxes", args->smoothing_boxes,
                  "Model commands: number of smoothing boxes, in [0, 4]")
      ->check(non_negative_count())
      ->capture_default_str();
  cmd->add_option("--command-shaper", args->command_shapers,
                  "Model commands: also run the inversion on a plan shaped by this shaper "
                  "(zv, zvd, ei, ...; repeatable): columns model+NAME");
  cmd->add_option("--payload-error", args->payload_error,
                  "Robustness: the models are told payload x (1 + this), in (-1, 1]")
      ->capture_default_str();
  cmd->add_option("--stiffness-error", args->stiffness_error,
                  "Robustness: a physics model's joint stiffnesses x (1 + this), in (-0.5, 0.5]")
      ->capture_default_str();
  add_payload_option(*cmd, args->payload_kg,
                     "of every move, or A:B for payloads uniform in [A, B] (default: 0 to the "
                     "robot's maximum)");
  add_format_option(*cmd, args->format);
  cmd->callback([args, cmd] {
    const PoseModelFile file = read_pose_model(args->model);
    // The model commands run for a physics model only: their options would be ignored.
    if (file.model->kind() != "physics") {
      for (const char* o : {"--servo-bandwidth-hz", "--smoothing", "--smoothing-boxes",
                            "--command-shaper", "--stiffness-error"}) {
        if (cmd->count(o) > 0) {
          throw InvalidArgument(std::string(o) +
                                " applies to the model commands and joint "
                                "stiffnesses of a physics model; " +
                                args->model + " is a " + std::string(file.model->kind()) +
                                " model");
        }
      }
    }
    EvaluationOptions o;
    o.poses = args->poses;
    o.seed = args->seed;
    o.threads = args->threads;
    o.modes = args->modes;
    o.move.command_rate_hz = args->command_rate_hz;
    o.move.record_s = args->record_s;
    o.move.block_s = args->block_s;
    o.move.accel_rate_hz = args->accel_rate_hz;
    o.move.keep_trace = false;
    o.payload_error = args->payload_error;
    o.stiffness_error = args->stiffness_error;
    o.servo_bandwidth_hz = args->servo_bandwidth_hz;
    if (!args->payload_kg.empty()) {
      const std::string& p = args->payload_kg;
      const Range r =
          parse_band(p.find(':') == std::string::npos ? p + ":" + p : p, "--payload-kg");
      o.payload_min_kg = r.low;
      o.payload_max_kg = r.high;
    }
    for (CommandMethod& m : o.commands) {
      m.options.smoothing_s = args->smoothing;
      m.options.smoothing_boxes = args->smoothing_boxes;
    }
    const CommandMethod base = o.commands.front();
    for (const std::string& name : args->command_shapers) {
      CommandMethod m = base;
      m.name = "model+" + name;
      m.shaper = parse_shaper_kind(name);
      o.commands.push_back(m);
    }
    o.progress = stderr_progress("evaluate", "moves");
    const EvaluationResult r = evaluate(args->robot, *file.model, o);
    write_output(
        "", args->format == Format::json ? evaluation_json(r).dump(2) + "\n" : evaluation_text(r));
  });
}

}  // namespace settle::cli
