// settle evaluate: random rest-to-rest moves on the twin, unshaped and with ZV, ZVD, EI, EI2, EI3
// and a robust SI designed from a pose model, measured from the TCP accelerometer.

#include <unistd.h>

#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>
#include <numbers>
#include <optional>

#include "cli.hpp"
#include "evaluation_output.hpp"
#include "journal.hpp"
#include "settle/error.hpp"
#include "settle/io.hpp"
#include "settle/model_io.hpp"
#include "settle/version.hpp"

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
  std::string output;
  bool resume = false;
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

// The journal (journal.hpp) of a run written to a file: the settings line, then one line per
// finished case in run order, `{"case": k, …}` with every field of the EvaluationCase as
// compact JSON; numbers as the shortest text that reads back to the same double (and a
// non-finite one as its name, which JSON numbers cannot hold), so that a resumed run's report
// is the uninterrupted run's byte for byte.
constexpr std::string_view kRunComment = "# settle evaluate run: ";

// The journal's first line: every setting the cases depend on, so a resume with other settings
// is refused (the library also checks each finished case's move and predicted modes).
std::string run_line(const EvaluateArgs& a) {
  std::string shapers;
  for (const std::string& s : a.command_shapers) shapers += (shapers.empty() ? "" : ",") + s;
  return std::string(kRunComment) + "robot=" + a.robot + " model=" + a.model +
         " poses=" + std::to_string(a.poses) + " seed=" + std::to_string(a.seed) +
         " payload_kg=" + (a.payload_kg.empty() ? "robot" : a.payload_kg) +
         " modes=" + std::to_string(a.modes) +
         " command_rate_hz=" + format_number(a.command_rate_hz) +
         " record_s=" + format_number(a.record_s) + " block_s=" + format_number(a.block_s) +
         " accel_rate_hz=" + format_number(a.accel_rate_hz) + " servo_bandwidth_hz=" +
         (a.servo_bandwidth_hz ? format_number(*a.servo_bandwidth_hz) : "model") +
         " smoothing=" + format_number(a.smoothing) +
         " smoothing_boxes=" + std::to_string(a.smoothing_boxes) + " command_shapers=" + shapers +
         " payload_error=" + format_number(a.payload_error) +
         " stiffness_error=" + format_number(a.stiffness_error) +
         " settle=" + std::string(kVersion);
}

using Json = nlohmann::ordered_json;

Json number(double v) {
  return std::isfinite(v) ? Json(v) : Json(format_number(v));
}

double number_of(const Json& j) {
  if (j.is_number()) return j.get<double>();
  const std::string text = j.get<std::string>();
  double v = 0.0;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), v);
  if (ec != std::errc() || end != text.data() + text.size() || std::isfinite(v)) {
    throw InvalidData("'" + text + "' is not a number");
  }
  return v;
}

Json numbers(const std::vector<double>& v) {
  Json a = Json::array();
  for (double x : v) a.push_back(number(x));
  return a;
}

std::vector<double> numbers_of(const Json& j) {
  std::vector<double> v;
  for (const Json& x : j.get_ref<const Json::array_t&>()) v.push_back(number_of(x));
  return v;
}

Json prediction_record(const ModePrediction& p) {
  return {{"frequency_hz", number(p.frequency_hz)},
          {"damping_ratio", number(p.damping_ratio)},
          {"frequency_std_hz", number(p.frequency_std_hz)},
          {"damping_std", number(p.damping_std)},
          {"extrapolated", p.extrapolated},
          {"clamped", p.clamped}};
}

ModePrediction prediction_of(const Json& j) {
  ModePrediction p;
  p.frequency_hz = number_of(j.at("frequency_hz"));
  p.damping_ratio = number_of(j.at("damping_ratio"));
  p.frequency_std_hz = number_of(j.at("frequency_std_hz"));
  p.damping_std = number_of(j.at("damping_std"));
  p.extrapolated = j.at("extrapolated").get<bool>();
  p.clamped = j.at("clamped").get<bool>();
  return p;
}

Json case_record(std::size_t index, const EvaluationCase& c) {
  Json j;
  j["case"] = index + 1;
  j["from_rad"] = numbers(c.move.from_rad);
  j["to_rad"] = numbers(c.move.to_rad);
  j["payload_kg"] = number(c.move.payload_kg);
  j["prediction"] = prediction_record(c.prediction);
  j["truth"] = {{"frequency_hz", number(c.truth.frequency_hz)},
                {"damping_ratio", number(c.truth.damping_ratio)}};
  j["shaped_modes"] = Json::array();
  for (const ModePrediction& p : c.shaped_modes) j["shaped_modes"].push_back(prediction_record(p));
  j["runs"] = Json::array();
  for (const MoveMetrics& m : c.runs) {
    j["runs"].push_back({{"shaper", m.shaper},
                         {"peak_residual_mps2", number(m.peak_residual_mps2)},
                         {"settle_time_s", number(m.settle_time_s)},
                         {"settled", m.settled},
                         {"threshold_mps2", number(m.threshold_mps2)},
                         {"delay_s", number(m.delay_s)},
                         {"move_time_s", number(m.move_time_s)},
                         {"total_time_s", number(m.total_time_s)},
                         {"flange_error_m", number(m.flange_error_m)},
                         {"trace_time_s", numbers(m.trace_time_s)},
                         {"trace_mps2", numbers(m.trace_mps2)}});
  }
  return j;
}

EvaluationCase case_of(const Json& j) {
  EvaluationCase c;
  c.move.from_rad = numbers_of(j.at("from_rad"));
  c.move.to_rad = numbers_of(j.at("to_rad"));
  c.move.payload_kg = number_of(j.at("payload_kg"));
  c.prediction = prediction_of(j.at("prediction"));
  c.truth.frequency_hz = number_of(j.at("truth").at("frequency_hz"));
  c.truth.damping_ratio = number_of(j.at("truth").at("damping_ratio"));
  for (const Json& p : j.at("shaped_modes").get_ref<const Json::array_t&>())
    c.shaped_modes.push_back(prediction_of(p));
  for (const Json& r : j.at("runs").get_ref<const Json::array_t&>()) {
    MoveMetrics m;
    m.shaper = r.at("shaper").get<std::string>();
    m.peak_residual_mps2 = number_of(r.at("peak_residual_mps2"));
    m.settle_time_s = number_of(r.at("settle_time_s"));
    m.settled = r.at("settled").get<bool>();
    m.threshold_mps2 = number_of(r.at("threshold_mps2"));
    m.delay_s = number_of(r.at("delay_s"));
    m.move_time_s = number_of(r.at("move_time_s"));
    m.total_time_s = number_of(r.at("total_time_s"));
    m.flange_error_m = number_of(r.at("flange_error_m"));
    m.trace_time_s = numbers_of(r.at("trace_time_s"));
    m.trace_mps2 = numbers_of(r.at("trace_mps2"));
    c.runs.push_back(std::move(m));
  }
  return c;
}

// The finished cases a journal holds and the length of the text that holds them (its settings
// line and every complete case line; a line cut by the interruption is dropped).
struct ResumedCases {
  std::vector<EvaluationCase> cases;
  std::size_t bytes = 0;
};

ResumedCases read_journal(const std::string& text, const std::string& source,
                          const std::string& expected_run_line) {
  ResumedCases r;
  std::size_t pos = 0, line_number = 0;
  while (pos < text.size()) {
    const std::size_t end = text.find('\n', pos);
    if (end == std::string::npos) break;  // a line cut by the interruption
    const std::string_view line(text.data() + pos, end - pos);
    ++line_number;
    pos = end + 1;
    if (line_number == 1) {
      if (!line.starts_with(kRunComment)) break;
      if (line != expected_run_line) throw settings_differ(source, line, expected_run_line);
      r.bytes = pos;
      continue;
    }
    const std::string where = source + " line " + std::to_string(line_number);
    std::size_t index = 0;
    std::string why;
    try {
      const Json j = Json::parse(line);
      index = j.at("case").get<std::size_t>();
      r.cases.push_back(case_of(j));
    } catch (const nlohmann::json::exception& e) {
      why = e.what();
      if (const std::size_t tag = why.find("] "); why.starts_with("[json.") && tag != why.npos)
        why.erase(0, tag + 2);
      if (why.size() > 120) why = why.substr(0, 117) + "...";
    } catch (const InvalidData& e) {
      why = e.what();
    }
    if (!why.empty()) {
      throw InvalidData(where + " is not a finished case (" + why +
                        "): the journal is corrupted; delete it to start over");
    }
    if (index != r.cases.size()) {
      throw InvalidData(where + " holds case " + std::to_string(index) + " where case " +
                        std::to_string(r.cases.size()) +
                        " belongs: the journal is corrupted; delete it to start over");
    }
    r.bytes = pos;
  }
  if (r.bytes == 0) {
    throw InvalidData(source + " is not a settle evaluate journal (no '" +
                      std::string(kRunComment.substr(2)) + "' line first)");
  }
  return r;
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
  cmd->add_option("-o,--output", args->output,
                  "Report file (default: stdout). The run journals its finished moves in "
                  "OUTPUT.partial as it goes, written atomically to OUTPUT at the end");
  cmd->add_flag("--resume", args->resume,
                "Continue the interrupted run journaled in OUTPUT.partial (same options): its "
                "finished moves are kept, the rest are run");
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
    // A run written to a file journals its cases (journal.hpp) until the output is out.
    std::optional<Journal> journal;
    std::size_t resumed = 0;
    if (const auto jpath = journal_path(args->output, args->resume)) {
      const std::string line = run_line(*args);
      std::size_t keep = 0;
      if (const auto text = interrupted_run(*jpath, args->resume, "settle evaluate", "move")) {
        ResumedCases r = read_journal(*text, jpath->string(), line);
        resumed = r.cases.size();
        if (resumed > 0) keep = r.bytes;
        std::cerr << "settle evaluate: resuming " << jpath->string() << ": " << resumed << " of "
                  << args->poses << " moves done\n";
        o.resume = std::move(r.cases);
      }
      journal.emplace(*jpath, keep, line + "\n");
      o.on_case = [&journal](std::size_t index, const EvaluationCase& c) {
        journal->append(case_record(index, c).dump() + "\n");
      };
    }
    o.progress = stderr_progress("evaluate", "moves", resumed);
    const EvaluationResult r = evaluate(args->robot, *file.model, o);
    write_output(args->output, args->format == Format::json ? evaluation_json(r).dump(2) + "\n"
                                                            : evaluation_text(r));
    if (journal) journal->remove();  // the output is complete: the journal has served
  });
}

}  // namespace settle::cli
