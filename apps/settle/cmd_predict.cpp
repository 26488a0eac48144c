// settle predict: the first mode at a pose and payload, from a model file.

#include <array>
#include <charconv>
#include <cstdio>
#include <exception>
#include <memory>
#include <nlohmann/json.hpp>
#include <numbers>

#include "cli.hpp"
#include "settle/error.hpp"
#include "settle/io.hpp"
#include "settle/model_io.hpp"
#include "settle/pose_model.hpp"
#include "settle/robot.hpp"

namespace settle::cli {
namespace {

struct PredictArgs {
  std::string model;
  std::string robot = "cr16";
  std::string pose_deg;
  double payload_kg = 0.0;
  std::size_t modes = 0;
  Format format = Format::text;
};

std::string fixed(double value, int digits) {
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.*f", digits, value);
  return buffer;
}

std::string prediction_text(const ModePrediction& p, std::string_view kind,
                            const std::vector<ModePrediction>& modes) {
  std::string out = "model         " + std::string(kind) + "\n";
  out += "frequency     " + fixed(p.frequency_hz, 4) + " Hz +- " + fixed(p.frequency_std_hz, 4) +
         " Hz (1 std; " + fixed(2 * std::numbers::pi * p.frequency_hz, 3) + " rad/s)\n";
  out += "damping       " + fixed(p.damping_ratio, 5) + " +- " + fixed(p.damping_std, 5) + "\n";
  out += std::string("extrapolated  ") +
         (p.extrapolated ? "yes: outside the training range, uncertainty widened" : "no") + "\n";
  if (p.clamped) {
    out +=
        "clamped       yes: the model's output was not physical; the training extreme is "
        "given with the training spread as std\n";
  }
  if (!modes.empty()) {
    out += "\n  #     f [Hz]   std [Hz]      zeta    std\n";
    for (std::size_t k = 0; k < modes.size(); ++k) {
      char line[128];
      std::snprintf(line, sizeof line, "%3zu  %9.4f  %9.4f  %8.5f  %7.5f\n", k + 1,
                    modes[k].frequency_hz, modes[k].frequency_std_hz, modes[k].damping_ratio,
                    modes[k].damping_std);
      out += line;
    }
  }
  return out;
}

std::string prediction_json(const ModePrediction& p, const std::vector<ModePrediction>& modes) {
  if (modes.empty()) return mode_prediction_to_json(p) + "\n";
  nlohmann::ordered_json j = nlohmann::ordered_json::parse(mode_prediction_to_json(p));
  j["modes"] = nlohmann::ordered_json::array();
  for (const ModePrediction& m : modes) {
    j["modes"].push_back(nlohmann::ordered_json::parse(mode_prediction_to_json(m)));
  }
  return j.dump(2) + "\n";
}

}  // namespace

void register_predict(CLI::App& app) {
  auto args = std::make_shared<PredictArgs>();
  auto* cmd = app.add_subcommand(
      "predict", "Predict the first mode (frequency, damping, uncertainty) at a pose and payload");
  cmd->add_option("--model", args->model, "Model file (settle fit's output)")->required();
  add_pose_option(*cmd, args->pose_deg, "the six of the query")->required();
  add_payload_option(*cmd, args->payload_kg, "")->required();
  add_robot_option(*cmd, args->robot,
                   "a quadratic model's query is checked against its joint and payload limits "
                   "(a physics model checks its own robot's)")
      ->capture_default_str();
  cmd->add_option("--modes", args->modes,
                  "Also predict the lowest N modes (JSON: a \"modes\" array); a model that "
                  "describes one mode (quadratic) gives that one")
      ->check(CLI::Range(std::size_t{1}, std::size_t{6}));
  add_format_option(*cmd, args->format);
  cmd->callback([args, cmd] {
    // A physics model checks the pose and payload against its own robot's limits; a bad model
    // file is reported after the arguments, as before.
    PoseModelFile file;
    std::exception_ptr file_error;
    try {
      file = read_pose_model(args->model);
    } catch (const Error&) {
      file_error = std::current_exception();
    }
    const bool physics = file.model && file.model->kind() == "physics";
    if (physics && cmd->count("--robot") > 0) {
      throw InvalidArgument(
          "--robot applies to a quadratic model; a physics model checks the "
          "pose against the robot it was fitted to");
    }
    const JointPose pose = parse_pose_deg(args->pose_deg);
    if (!std::isfinite(args->payload_kg) || args->payload_kg < 0.0) {
      throw InvalidArgument("--payload-kg " + format_number(args->payload_kg) +
                            " must be finite and >= 0");
    }
    if (!physics) {
      const Robot robot = load_robot(args->robot, 0.0);
      robot.check_pose(std::vector<double>(pose.begin(), pose.end()), "--pose-deg");
      const double max_kg = robot.description().payload.max_kg;
      if (args->payload_kg > max_kg) {
        throw InvalidArgument("--payload-kg " + format_number(args->payload_kg) +
                              " must be in [0, " + format_number(max_kg) + "] kg (robot '" +
                              robot.description().name + "')");
      }
    }
    if (file_error) std::rethrow_exception(file_error);
    const ModePrediction p = file.model->predict(pose, args->payload_kg);
    std::vector<ModePrediction> modes;
    if (args->modes > 0) modes = file.model->predict_modes(pose, args->payload_kg, args->modes);
    write_output("", args->format == Format::json ? prediction_json(p, modes)
                                                  : prediction_text(p, file.model->kind(), modes));
  });
}

}  // namespace settle::cli
