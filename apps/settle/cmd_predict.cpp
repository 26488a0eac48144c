// settle predict: the first mode at a pose and payload, from a model file.

#include <array>
#include <charconv>
#include <cstdio>
#include <memory>
#include <numbers>

#include "cli.hpp"
#include "settle/error.hpp"
#include "settle/io.hpp"
#include "settle/pose_model.hpp"

namespace settle::cli {
namespace {

// CR16 joint limits [deg] (NOTES §5): ±360° except joint 3, ±160°; rated payload 16 kg.
// To be taken from settle::robot's description once it lands.
constexpr std::array<double, kPoseJointCount> kCr16JointLimitDeg{360, 360, 160, 360, 360, 360};
constexpr double kCr16MaxPayloadKg = 16.0;

struct PredictArgs {
  std::string model;
  std::string pose_deg;
  double payload_kg = 0.0;
  Format format = Format::text;
};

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
  for (std::size_t j = 0; j < kPoseJointCount; ++j) {
    const double limit = kCr16JointLimitDeg[j];
    if (angles[j] < -limit || angles[j] > limit) {
      throw InvalidArgument("--pose-deg: joint " + std::to_string(j + 1) + " angle " +
                            format_number(angles[j]) + " deg is outside its limits [" +
                            format_number(-limit) + ", " + format_number(limit) + "] deg (CR16)");
    }
    pose[j] = angles[j] * std::numbers::pi / 180.0;
  }
  return pose;
}

std::string fixed(double value, int digits) {
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.*f", digits, value);
  return buffer;
}

std::string prediction_text(const ModePrediction& p, std::string_view kind) {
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
  return out;
}

}  // namespace

void register_predict(CLI::App& app) {
  auto args = std::make_shared<PredictArgs>();
  auto* cmd = app.add_subcommand(
      "predict", "Predict the first mode (frequency, damping, uncertainty) at a pose and payload");
  cmd->add_option("--model", args->model, "Model file (settle fit's output)")->required();
  cmd->add_option("--pose-deg", args->pose_deg, "Joint angles a,b,c,d,e,f [deg]")->required();
  cmd->add_option("--payload-kg", args->payload_kg, "Payload on the flange [kg], 0 to 16")
      ->required();
  add_format_option(*cmd, args->format);
  cmd->callback([args] {
    const JointPose pose = parse_pose_deg(args->pose_deg);
    if (!std::isfinite(args->payload_kg) || args->payload_kg < 0.0 ||
        args->payload_kg > kCr16MaxPayloadKg) {
      throw InvalidArgument("--payload-kg " + format_number(args->payload_kg) + " must be in [0, " +
                            format_number(kCr16MaxPayloadKg) + "] kg (CR16)");
    }
    const PoseModelFile file = read_pose_model(args->model);
    const ModePrediction p = file.model->predict(pose, args->payload_kg);
    write_output("", args->format == Format::json ? mode_prediction_to_json(p) + "\n"
                                                  : prediction_text(p, file.model->kind()));
  });
}

}  // namespace settle::cli
