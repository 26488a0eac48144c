// settle fit: fit a pose model to a calibration dataset, cross-validate it, write the model file.

#include <cmath>
#include <cstdio>
#include <memory>

#include "cli.hpp"
#include "settle/error.hpp"
#include "settle/io.hpp"
#include "settle/model_io.hpp"
#include "settle/physics_model.hpp"
#include "settle/pose_model.hpp"

namespace settle::cli {
namespace {

struct FitArgs {
  std::string dataset;
  std::string model = "quadratic";
  std::string output;
  std::size_t folds = 5;
  std::uint64_t seed = 1;
  std::string frequency_transform;
  std::string damping_transform;
  bool weighted = false;
  bool paper = false;
  std::string robot;
  unsigned threads = 0;
  Format format = Format::text;
};

std::string fixed(double value, int digits) {
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.*f", digits, value);
  return buffer;
}

std::string percent(double fraction) {
  return fixed(100 * fraction, 3) + " %";
}

QuadraticFitOptions quadratic_options(const FitArgs& a) {
  QuadraticFitOptions o = a.paper ? QuadraticFitOptions::paper() : QuadraticFitOptions{};
  if (!a.frequency_transform.empty()) {
    o.frequency_transform = parse_target_transform(a.frequency_transform);
  }
  if (!a.damping_transform.empty())
    o.damping_transform = parse_target_transform(a.damping_transform);
  o.weighted = a.weighted;
  return o;
}

std::string dataset_line(const std::string& source, const CalibrationDataset& data) {
  return "dataset   " + source + ": " + std::to_string(data.samples.size()) + " stops, " +
         std::to_string(data.identified_count()) + " identified, " +
         std::to_string(data.failed_count()) + " failed (not used)\n";
}

std::string quadratic_text(const QuadraticPoseModel& m) {
  std::string out = "model     quadratic (eq. 14-15), frequency fitted as " +
                    std::string(to_string(m.frequency.transform)) + ", damping as " +
                    std::string(to_string(m.damping.transform)) +
                    (m.frequency.weighted ? ", weighted by 1/std^2" : ", unweighted") + "\n";
  out += "terms     " + std::to_string(m.rank()) + " of 36 identifiable (rank tolerance " +
         format_number(m.rank_tolerance) + ", condition number " +
         fixed(m.frequency.condition_number, 1) + ")\n";
  const auto unidentifiable = m.unidentifiable_terms();
  if (!unidentifiable.empty()) {
    std::string names;
    for (const auto& n : unidentifiable) names += (names.empty() ? "" : ", ") + n;
    out +=
        "unidentifiable (input held fixed or aliased; predicted as no effect):\n  " + names + "\n";
  }
  return out;
}

std::string physics_text(const PhysicsPoseModel& m) {
  std::string out = "model     physics: modal analysis of robot '" + m.nominal.name + "' (" +
                    m.robot_source + ") with " + std::to_string(m.parameters.size()) +
                    " fitted parameters, " + std::to_string(m.iterations) +
                    " Levenberg-Marquardt iterations\n";
  out += "fit       residual spread " + percent(m.frequency_log_std) + " in frequency, " +
         percent(m.damping_log_std) + " in damping (1 std, relative); " +
         std::to_string(m.higher_mode_samples) +
         " stops matched to a higher mode than the first; " + std::to_string(m.outlier_samples) +
         " left out as outliers; condition number " + fixed(m.condition_number, 0) + "\n";
  out += "parameters (relative std; 'prior' = not determined by the data, held near nominal):\n";
  for (const PhysicsParameter& p : m.parameters) {
    char line[200];
    std::snprintf(line, sizeof line, "  %-26s %12.6g -> %-12.6g +- %9s   %s\n", p.name.c_str(),
                  p.nominal, p.value, percent(p.log_std).c_str(), p.identifiable ? "" : "prior");
    out += line;
  }
  const auto unidentifiable = m.unidentifiable_parameters();
  if (!unidentifiable.empty()) {
    std::string names;
    for (const auto& n : unidentifiable) names += (names.empty() ? "" : ", ") + n;
    out += "unidentifiable (posterior std above half the prior's):\n  " + names + "\n";
  }
  return out;
}

std::string fit_text(const std::string& source, const CalibrationDataset& data,
                     const PoseModel& model, const std::optional<CrossValidationSummary>& cv,
                     const std::string& output) {
  std::string out = dataset_line(source, data);
  if (const auto* q = dynamic_cast<const QuadraticPoseModel*>(&model)) out += quadratic_text(*q);
  if (const auto* p = dynamic_cast<const PhysicsPoseModel*>(&model)) out += physics_text(*p);
  const TrainingRange& training = model.training_range();
  out += "training range:\n";
  for (std::size_t j = 0; j < kPoseInputCount; ++j) {
    const InputRange& r = training.inputs[j];
    const bool joint = j < kPoseJointCount;
    const double k = joint ? 180.0 / 3.14159265358979323846 : 1.0;
    const std::string unit = joint ? " deg" : " kg";
    char line[128];
    std::snprintf(line, sizeof line, "  %-11s %s\n", std::string(pose_input_names()[j]).c_str(),
                  r.varied ? (fixed(r.min * k, 2) + " .. " + fixed(r.max * k, 2) + unit).c_str()
                           : ("fixed at " + fixed(r.min * k, 2) + unit).c_str());
    out += line;
  }
  out += "  frequency   " + fixed(training.frequency_hz.min, 3) + " .. " +
         fixed(training.frequency_hz.max, 3) + " Hz\n";
  out += "  damping     " + fixed(training.damping_ratio.min, 5) + " .. " +
         fixed(training.damping_ratio.max, 5) + "\n";
  if (cv) {
    const auto& e = cv->errors;
    out += "\ncross-validation: " + std::to_string(cv->folds) + " folds, seed " +
           std::to_string(cv->seed) + ", " + std::to_string(e.samples) +
           " samples; relative error |predicted - measured| / measured\n";
    out += "              median        P95       mean        max   within 2 std\n";
    for (const auto& [name, s] :
         {std::pair{"frequency", e.frequency}, std::pair{"damping", e.damping}}) {
      char line[160];
      std::snprintf(line, sizeof line, "  %-9s %10s %10s %10s %10s   %6.1f %%\n", name,
                    percent(s.median).c_str(), percent(s.p95).c_str(), percent(s.mean).c_str(),
                    percent(s.max).c_str(), 100 * s.within_2std);
      out += line;
    }
  }
  out +=
      output.empty() ? "\nno model file written (no -o)\n" : "\nmodel written to " + output + "\n";
  return out;
}

}  // namespace

void register_fit(CLI::App& app) {
  auto args = std::make_shared<FitArgs>();
  auto* cmd = app.add_subcommand(
      "fit",
      "Fit a pose model (pose + payload -> first mode) to a calibration dataset, print its "
      "k-fold cross-validation and write the model file");
  cmd->add_option("dataset", args->dataset, "Calibration dataset CSV (settle calibrate's output)")
      ->required();
  cmd->add_option("--model", args->model,
                  "Model kind: quadratic (the paper's polynomial) or physics (the robot's modal "
                  "analysis with fitted joint stiffnesses, mass scale and damping; needs --robot)")
      ->capture_default_str();
  add_robot_option(*cmd, args->robot, "physics: the nominal description the fit starts from");
  cmd->add_option("--threads", args->threads,
                  "physics: worker threads for the modal analyses (0: one per core)")
      ->check(non_negative_count())
      ->capture_default_str();
  cmd->add_option("-o,--output", args->output, "Model file to write (JSON)");
  cmd->add_option("--folds", args->folds, "Cross-validation folds K >= 2; 0 skips it")
      ->check(non_negative_count())
      ->capture_default_str();
  cmd->add_option("--seed", args->seed, "Seed of the cross-validation shuffle")
      ->check(non_negative_count())
      ->capture_default_str();
  cmd->add_option("--frequency-transform", args->frequency_transform,
                  "quadratic: space the frequency is fitted in: log (default), identity (the "
                  "paper), inverse-square");
  cmd->add_option("--damping-transform", args->damping_transform,
                  "quadratic: space the damping is fitted in: log (default), identity (the paper), "
                  "inverse-square");
  cmd->add_flag("--weighted", args->weighted,
                "quadratic: weight each stop by 1/std^2 of its identified mode");
  cmd->add_flag("--paper", args->paper,
                "quadratic: the paper's form (f and zeta fitted directly); the transform options "
                "override it");
  add_format_option(*cmd, args->format);
  cmd->callback([args, cmd] {
    const bool physics = args->model == "physics";
    if (args->model != "quadratic" && !physics) {
      throw InvalidArgument("--model '" + args->model +
                            "' is not known (known: quadratic, physics)");
    }
    if (physics && args->robot.empty()) {
      throw InvalidArgument(
          "--model physics needs --robot NAME|PATH.json: the nominal description to start from");
    }
    if (physics && (args->weighted || args->paper || !args->frequency_transform.empty() ||
                    !args->damping_transform.empty())) {
      throw InvalidArgument(
          "--weighted, --paper, --frequency-transform and --damping-transform apply to --model "
          "quadratic only");
    }
    if (!physics && !args->robot.empty()) {
      throw InvalidArgument("--robot applies to --model physics only");
    }
    if (!physics && cmd->count("--threads") > 0) {
      throw InvalidArgument("--threads applies to --model physics only");
    }
    if (args->folds == 0 && cmd->count("--seed") > 0) {
      throw InvalidArgument("--seed shuffles the cross-validation, which --folds 0 skips");
    }
    if (args->folds == 1) {
      throw InvalidArgument("--folds 1: cross-validation needs at least 2 folds (0 skips it)");
    }
    PoseModelFitter fitter;
    if (physics) {
      PhysicsFitOptions options;
      options.threads = args->threads;
      fitter = physics_fitter(read_robot_description(args->robot), args->robot, options);
    } else {
      fitter = quadratic_fitter(quadratic_options(*args));
    }
    const CalibrationDataset data = read_calibration_dataset(args->dataset);
    const std::unique_ptr<PoseModel> model = fitter(data);
    std::optional<CrossValidationSummary> cv;
    if (args->folds > 0) cv = cross_validate(data, fitter, {args->folds, args->seed}).summary;
    if (!args->output.empty()) write_pose_model(args->output, *model, cv);
    write_output("", args->format == Format::json
                         ? pose_model_summary_to_json(*model, cv) + "\n"
                         : fit_text(args->dataset, data, *model, cv, args->output));
  });
}

}  // namespace settle::cli
