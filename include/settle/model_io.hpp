#pragma once
/// \file model_io.hpp
/// Pose-model files of every kind (docs/pose_model.md): the quadratic model and the physics
/// model, which records the robot description it was fitted from and is checked against it on
/// reading, hence here in settle::robot rather than in settle::io.

#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

#include "settle/pose_model.hpp"

namespace settle {

/// A model file's content: the model and, when it was cross-validated, the summary.
struct PoseModelFile {
  /// The model (never null after a successful read).
  std::unique_ptr<PoseModel> model;
  /// The cross-validation of the fit that produced the model, if one was run.
  std::optional<CrossValidationSummary> cross_validation;
};

/// The model file (JSON): {"kind", "version", "settle_version", "training": {"samples",
/// "failed_samples", "inputs": [{"name", "min", "max", "varied"}], "frequency_hz": {"min",
/// "max"}, "damping_ratio": {"min", "max"}}, "cross_validation": null | {"folds", "seed",
/// "samples", "extrapolated", "frequency": {"median_relative_error", "p95_relative_error",
/// "mean_relative_error", "max_relative_error", "within_2std"},
/// "damping": {…}}, "<kind>": {model-specific}}. Supported kinds: "quadratic", "physics" (its
/// "physics" object records the robot source, its nominal parameters and MJCF fingerprint, the
/// fitted parameters with stds, the covariance and the residual spreads). Throws
/// InvalidArgument for a model kind this build cannot write or an inconsistent model.
std::string pose_model_to_json(const PoseModel& model,
                               const std::optional<CrossValidationSummary>& cross_validation,
                               int indent = 2);

/// Parses pose_model_to_json()'s output. Throws InvalidData naming `source` for malformed
/// JSON, a missing or mistyped field, a kind this build does not know ("model kind 'x' is not
/// supported (known: quadratic, physics)"), a version other than the kind's current one, an
/// inconsistent model (QuadraticPoseModel::validate(), PhysicsPoseModel::validate()) or, for a
/// physics model, a robot description that cannot be read from the recorded source or differs
/// from the one the model was fitted from (nominal parameters or MJCF fingerprint).
PoseModelFile pose_model_from_json(std::string_view text, std::string_view source);

/// Writes a model file atomically; throws IoError on failure.
void write_pose_model(const std::filesystem::path& path, const PoseModel& model,
                      const std::optional<CrossValidationSummary>& cross_validation);

/// Reads a model file; throws IoError if it cannot be read, InvalidData as
/// pose_model_from_json().
PoseModelFile read_pose_model(const std::filesystem::path& path);

/// A model file without its coefficients, for `settle fit --format json`: {"kind",
/// "training", "cross_validation", "<kind>": {kind-specific summary; quadratic: "rank",
/// "unidentifiable_terms", "frequency_transform", "damping_transform", "weighted",
/// "frequency_residual_std", "damping_residual_std", "condition_number"; physics: "robot",
/// "robot_source", "parameters": [{"name", "nominal", "value", "relative_std",
/// "identifiable"}], "unidentifiable_parameters", "frequency_residual_std",
/// "damping_residual_std" (of ln f and ln ζ), "higher_mode_samples", "iterations",
/// "condition_number"}}.
std::string pose_model_summary_to_json(const PoseModel& model,
                                       const std::optional<CrossValidationSummary>& cv,
                                       int indent = 2);

}  // namespace settle
