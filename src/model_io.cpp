// Pose-model files (JSON) of both kinds; the format is described in model_io.hpp and
// docs/pose_model.md.

// Included first: it configures nlohmann::json (see json_input.hpp).
#include "json_input.hpp"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>

#include "settle/error.hpp"
#include "settle/io.hpp"
#include "settle/model_io.hpp"
#include "settle/physics_model.hpp"
#include "settle/version.hpp"

namespace settle {

namespace {

using ojson = nlohmann::ordered_json;

ojson range_json(const InputRange& r) {
  return {{"min", r.min}, {"max", r.max}};
}

ojson stats_json(const ErrorStatistics& s) {
  return {{"median_relative_error", s.median},
          {"p95_relative_error", s.p95},
          {"mean_relative_error", s.mean},
          {"max_relative_error", s.max},
          {"within_2std", s.within_2std}};
}

ojson training_json(const TrainingRange& t) {
  ojson inputs = ojson::array();
  for (std::size_t j = 0; j < kPoseInputCount; ++j) {
    inputs.push_back({{"name", std::string(pose_input_names()[j])},
                      {"min", t.inputs[j].min},
                      {"max", t.inputs[j].max},
                      {"varied", t.inputs[j].varied}});
  }
  return {{"samples", t.samples},
          {"failed_samples", t.failed_samples},
          {"inputs", inputs},
          {"frequency_hz", range_json(t.frequency_hz)},
          {"damping_ratio", range_json(t.damping_ratio)}};
}

ojson cross_validation_json(const std::optional<CrossValidationSummary>& cv) {
  if (!cv) return nullptr;
  return {{"folds", cv->folds},
          {"seed", cv->seed},
          {"samples", cv->errors.samples},
          {"extrapolated", cv->errors.extrapolated},
          {"frequency", stats_json(cv->errors.frequency)},
          {"damping", stats_json(cv->errors.damping)}};
}

ojson output_json(const QuadraticOutputFit& fit, std::size_t rank) {
  ojson gram = ojson::array();
  for (std::size_t i = 0; i < rank; ++i) {
    ojson row = ojson::array();
    for (std::size_t k = 0; k < rank; ++k) row.push_back(fit.inverse_gram[i * rank + k]);
    gram.push_back(row);
  }
  return {{"transform", std::string(to_string(fit.transform))},
          {"weighted", fit.weighted},
          {"coefficients", fit.coefficients},
          {"residual_variance", fit.residual_variance},
          {"residual_dof", fit.residual_dof},
          {"condition_number", fit.condition_number},
          {"inverse_gram", gram}};
}

ojson quadratic_json(const QuadraticPoseModel& m) {
  return {{"terms", quadratic_term_names()},
          {"unidentifiable_terms", m.unidentifiable_terms()},
          {"rank", m.rank()},
          {"rank_tolerance", m.rank_tolerance},
          {"standardisation", {{"center", m.center}, {"scale", m.scale}}},
          {"frequency", output_json(m.frequency, m.rank())},
          {"damping", output_json(m.damping, m.rank())}};
}

// FNV-1a (64 bit) of a file's bytes, as 16 hex digits: the physics model file records the
// MJCF it was fitted with, so a changed link model is detected on reading.
std::string file_fingerprint(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError("cannot open '" + path.string() + "' to fingerprint it");
  std::uint64_t h = 0xcbf29ce484222325ULL;
  char buffer[4096];
  while (in) {
    in.read(buffer, sizeof buffer);
    for (std::streamsize i = 0; i < in.gcount(); ++i) {
      h ^= static_cast<unsigned char>(buffer[i]);
      h *= 0x100000001b3ULL;
    }
  }
  if (in.bad()) throw IoError("cannot read '" + path.string() + "' to fingerprint it");
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(h));
  return hex;
}

ojson stiffness_json(const ElasticJointSpec& j) {
  return {{"joint", j.joint},
          {"law", std::string(to_string(j.stiffness.law))},
          {"stiffness_nm_per_rad", j.stiffness.stiffness_nm_per_rad},
          {"thresholds_nm", j.stiffness.threshold_nm}};
}

// The parameter values a description holds, as the physics model file records them.
ojson description_parameters_json(const RobotDescription& d) {
  ojson joints = ojson::array();
  for (const ElasticJointSpec& j : d.joints) joints.push_back(stiffness_json(j));
  return {{"mass_scale", d.mass_scale},
          {"damping_beta_s", d.damping_beta_s},
          {"payload_max_kg", d.payload.max_kg},
          {"joints", joints}};
}

ojson physics_json(const PhysicsPoseModel& m) {
  if (m.robot_source.empty()) {
    throw InvalidArgument(
        "cannot write a physics pose model without its robot source (the robot name or "
        "description path it can be read from again)");
  }
  ojson parameters = ojson::array();
  for (const PhysicsParameter& p : m.parameters) {
    parameters.push_back({{"name", p.name},
                          {"kind", std::string(to_string(p.kind))},
                          {"nominal", p.nominal},
                          {"value", p.value},
                          {"log_std", p.log_std},
                          {"prior_log_std", p.prior_log_std},
                          {"identifiable", p.identifiable}});
  }
  const std::size_t n = m.parameters.size();
  ojson covariance = ojson::array();
  for (std::size_t i = 0; i < n; ++i) {
    ojson row = ojson::array();
    for (std::size_t k = 0; k < n; ++k) row.push_back(m.covariance[i * n + k]);
    covariance.push_back(row);
  }
  return {{"robot",
           {{"name", m.nominal.name},
            {"source", m.robot_source},
            {"mjcf", m.nominal.mjcf.filename().string()},
            {"mjcf_fnv1a64", file_fingerprint(m.nominal.mjcf)}}},
          {"nominal", description_parameters_json(m.nominal)},
          {"parameters", parameters},
          {"unidentifiable_parameters", m.unidentifiable_parameters()},
          {"covariance", covariance},
          {"frequency_log_std", m.frequency_log_std},
          {"damping_log_std", m.damping_log_std},
          {"residual_dof", m.residual_dof},
          {"higher_mode_samples", m.higher_mode_samples},
          {"outlier_samples", m.outlier_samples},
          {"iterations", m.iterations},
          {"condition_number", m.condition_number},
          {"servo", m.servo ? ojson(m.servo->to_fields()) : ojson(nullptr)},
          // For people: the description the model predicts with (not read back).
          {"fitted", description_parameters_json(m.fitted_description())}};
}

// ---- reading ----

using json = nlohmann::json;

std::size_t count_field(const json& j, const char* key) {
  const json& v = j.at(key);
  if (!v.is_number_unsigned()) {
    throw InvalidData(std::string("field '") + key + "' must be a non-negative integer, not " +
                      detail::json_excerpt(v));
  }
  return v.get<std::size_t>();
}

InputRange range_from(const json& j) {
  InputRange r{j.at("min").get<double>(), j.at("max").get<double>(), false};
  r.varied = r.max > r.min;  // as TrainingRange::of() sets it for the outputs
  return r;
}

TrainingRange training_from(const json& j) {
  TrainingRange t;
  t.samples = count_field(j, "samples");
  t.failed_samples = count_field(j, "failed_samples");
  const json& inputs = j.at("inputs");
  if (!inputs.is_array() || inputs.size() != kPoseInputCount) {
    throw InvalidData("training 'inputs' must be an array of " + std::to_string(kPoseInputCount) +
                      " ranges");
  }
  for (std::size_t k = 0; k < kPoseInputCount; ++k) {
    const json& in = inputs[k];
    const auto name = in.at("name").get<std::string>();
    if (name != pose_input_names()[k]) {
      throw InvalidData("training input " + std::to_string(k) + " is '" + name + "', expected '" +
                        std::string(pose_input_names()[k]) + "'");
    }
    t.inputs[k] = {in.at("min").get<double>(), in.at("max").get<double>(),
                   in.at("varied").get<bool>()};
  }
  t.frequency_hz = range_from(j.at("frequency_hz"));
  t.damping_ratio = range_from(j.at("damping_ratio"));
  return t;
}

ErrorStatistics stats_from(const json& j) {
  return {j.at("median_relative_error").get<double>(), j.at("p95_relative_error").get<double>(),
          j.at("mean_relative_error").get<double>(), j.at("max_relative_error").get<double>(),
          j.at("within_2std").get<double>()};
}

std::optional<CrossValidationSummary> cross_validation_from(const json& j) {
  if (j.is_null()) return std::nullopt;
  CrossValidationSummary cv;
  cv.folds = count_field(j, "folds");
  cv.seed = j.at("seed").get<std::uint64_t>();
  cv.errors.samples = count_field(j, "samples");
  cv.errors.extrapolated = count_field(j, "extrapolated");
  cv.errors.frequency = stats_from(j.at("frequency"));
  cv.errors.damping = stats_from(j.at("damping"));
  return cv;
}

template <std::size_t N>
std::array<double, N> fixed_array(const json& j, const char* what) {
  if (!j.is_array() || j.size() != N) {
    throw InvalidData(std::string(what) + " must be an array of " + std::to_string(N) + " numbers");
  }
  std::array<double, N> a{};
  for (std::size_t i = 0; i < N; ++i) a[i] = j[i].get<double>();
  return a;
}

QuadraticOutputFit output_from(const json& j, std::size_t rank, const char* which) {
  QuadraticOutputFit fit;
  try {
    fit.transform = parse_target_transform(j.at("transform").get<std::string>());
  } catch (const InvalidArgument& e) {
    throw InvalidData(std::string(which) + ": " + e.what());
  }
  fit.weighted = j.at("weighted").get<bool>();
  fit.coefficients = fixed_array<kQuadraticTermCount>(
      j.at("coefficients"), (std::string(which) + " coefficients").c_str());
  fit.residual_variance = j.at("residual_variance").get<double>();
  fit.residual_dof = count_field(j, "residual_dof");
  fit.condition_number = j.at("condition_number").get<double>();
  const json& gram = j.at("inverse_gram");
  if (!gram.is_array() || gram.size() != rank) {
    throw InvalidData(std::string(which) + " inverse_gram must have " + std::to_string(rank) +
                      " rows (the rank)");
  }
  for (const json& row : gram) {
    if (!row.is_array() || row.size() != rank) {
      throw InvalidData(std::string(which) + " inverse_gram rows must have " +
                        std::to_string(rank) + " entries (the rank)");
    }
    for (const json& v : row) fit.inverse_gram.push_back(v.get<double>());
  }
  return fit;
}

std::unique_ptr<QuadraticPoseModel> quadratic_from(const json& root) {
  auto m = std::make_unique<QuadraticPoseModel>();
  m->training = training_from(root.at("training"));
  const json& q = root.at("quadratic");
  const auto terms = q.at("terms").get<std::vector<std::string>>();
  const auto& expected = quadratic_term_names();
  if (terms.size() != kQuadraticTermCount ||
      !std::equal(terms.begin(), terms.end(), expected.begin())) {
    throw InvalidData("the quadratic terms are not the 36 terms of eq. 15 in settle's order");
  }
  m->identifiable.fill(true);
  for (const auto& name : q.at("unidentifiable_terms").get<std::vector<std::string>>()) {
    const auto it = std::find(expected.begin(), expected.end(), name);
    if (it == expected.end()) throw InvalidData("unknown unidentifiable term '" + name + "'");
    m->identifiable[static_cast<std::size_t>(it - expected.begin())] = false;
  }
  const std::size_t rank = m->rank();
  if (count_field(q, "rank") != rank) {
    throw InvalidData("rank " + detail::json_excerpt(q.at("rank")) + " does not match the " +
                      std::to_string(rank) + " identifiable terms");
  }
  m->rank_tolerance = q.at("rank_tolerance").get<double>();
  const json& st = q.at("standardisation");
  m->center = fixed_array<kPoseInputCount>(st.at("center"), "standardisation center");
  m->scale = fixed_array<kPoseInputCount>(st.at("scale"), "standardisation scale");
  m->frequency = output_from(q.at("frequency"), rank, "frequency");
  m->damping = output_from(q.at("damping"), rank, "damping");
  m->validate();
  return m;
}

// The first difference between the recorded nominal parameters and a description, or "".
std::string description_mismatch(const json& recorded, const RobotDescription& d) {
  auto differs = [](const char* what, double a, double b) {
    return std::string(what) + " is " + format_number(b) + " now, " + format_number(a) +
           " when the model was fitted";
  };
  if (recorded.at("mass_scale").get<double>() != d.mass_scale) {
    return differs("mass_scale", recorded.at("mass_scale").get<double>(), d.mass_scale);
  }
  if (recorded.at("damping_beta_s").get<double>() != d.damping_beta_s) {
    return differs("damping_beta_s", recorded.at("damping_beta_s").get<double>(), d.damping_beta_s);
  }
  if (recorded.at("payload_max_kg").get<double>() != d.payload.max_kg) {
    return differs("payload max_kg", recorded.at("payload_max_kg").get<double>(), d.payload.max_kg);
  }
  const json& joints = recorded.at("joints");
  if (!joints.is_array() || joints.size() != d.joints.size()) {
    return "it has " + std::to_string(d.joints.size()) + " elastic joints, the model's had " +
           (joints.is_array() ? std::to_string(joints.size()) : std::string("none"));
  }
  for (std::size_t i = 0; i < d.joints.size(); ++i) {
    const ElasticJointSpec& now = d.joints[i];
    const json& then = joints[i];
    const std::string name = then.at("joint").get<std::string>();
    if (name != now.joint) {
      return "elastic joint " + std::to_string(i) + " is '" + now.joint + "' now, '" + name +
             "' when the model was fitted";
    }
    if (then.at("law").get<std::string>() != to_string(now.stiffness.law)) {
      return "joint " + name + "'s law is " + std::string(to_string(now.stiffness.law)) + " now, " +
             then.at("law").get<std::string>() + " when the model was fitted";
    }
    const auto k = fixed_array<3>(then.at("stiffness_nm_per_rad"), "stiffness_nm_per_rad");
    const auto t = fixed_array<2>(then.at("thresholds_nm"), "thresholds_nm");
    for (std::size_t c = 0; c < 3; ++c) {
      if (k[c] != now.stiffness.stiffness_nm_per_rad[c]) {
        return differs(("joint " + name + " K" + std::to_string(c + 1) + " [Nm/rad]").c_str(), k[c],
                       now.stiffness.stiffness_nm_per_rad[c]);
      }
    }
    for (std::size_t c = 0; c < 2; ++c) {
      if (t[c] != now.stiffness.threshold_nm[c]) {
        return differs(("joint " + name + " T" + std::to_string(c + 1) + " [Nm]").c_str(), t[c],
                       now.stiffness.threshold_nm[c]);
      }
    }
  }
  return "";
}

std::unique_ptr<PhysicsPoseModel> physics_from(const json& root) {
  auto m = std::make_unique<PhysicsPoseModel>();
  m->training = training_from(root.at("training"));
  const json& ph = root.at("physics");
  const json& robot = ph.at("robot");
  m->robot_source = robot.at("source").get<std::string>();
  const std::string where = "the robot description '" + m->robot_source + "'";
  try {
    m->nominal = read_robot_description(m->robot_source);
  } catch (const Error& e) {
    throw InvalidData(where + " the physics model was fitted from cannot be read: " + e.what());
  }
  const std::string name = robot.at("name").get<std::string>();
  if (m->nominal.name != name) {
    throw InvalidData(where + " is robot '" + m->nominal.name + "', the model was fitted to '" +
                      name + "'");
  }
  if (const std::string why = description_mismatch(ph.at("nominal"), m->nominal); !why.empty()) {
    throw InvalidData(where + " does not match the one the model was fitted from: " + why);
  }
  std::string fingerprint;
  try {
    fingerprint = file_fingerprint(m->nominal.mjcf);
  } catch (const IoError& e) {
    throw InvalidData(where + ": " + e.what());
  }
  if (fingerprint != robot.at("mjcf_fnv1a64").get<std::string>()) {
    throw InvalidData(where + ": its MJCF '" + m->nominal.mjcf.string() +
                      "' has changed since the model was fitted (FNV-1a " + fingerprint +
                      ", recorded " + robot.at("mjcf_fnv1a64").get<std::string>() + ")");
  }
  for (const json& p : ph.at("parameters")) {
    PhysicsParameter par;
    par.name = p.at("name").get<std::string>();
    try {
      par.kind = parse_physics_parameter_kind(p.at("kind").get<std::string>());
    } catch (const InvalidArgument& e) {
      throw InvalidData("parameter " + par.name + ": " + e.what());
    }
    if (par.kind == PhysicsParameterKind::stiffness_scale) {
      const auto& joints = m->nominal.joints;
      const auto it = std::find_if(joints.begin(), joints.end(), [&](const ElasticJointSpec& j) {
        return par.name == "stiffness_scale." + j.joint;
      });
      if (it == joints.end()) {
        throw InvalidData("parameter '" + par.name + "' names no elastic joint of " + where);
      }
      par.joint = static_cast<std::size_t>(it - joints.begin());
    }
    par.nominal = p.at("nominal").get<double>();
    par.value = p.at("value").get<double>();
    par.log_std = p.at("log_std").get<double>();
    par.prior_log_std = p.at("prior_log_std").get<double>();
    par.identifiable = p.at("identifiable").get<bool>();
    m->parameters.push_back(par);
  }
  const std::size_t n = m->parameters.size();
  const json& cov = ph.at("covariance");
  if (!cov.is_array() || cov.size() != n) {
    throw InvalidData("physics covariance must have " + std::to_string(n) +
                      " rows (one per parameter)");
  }
  for (const json& row : cov) {
    if (!row.is_array() || row.size() != n) {
      throw InvalidData("physics covariance rows must have " + std::to_string(n) + " entries");
    }
    for (const json& v : row) m->covariance.push_back(v.get<double>());
  }
  m->frequency_log_std = ph.at("frequency_log_std").get<double>();
  m->damping_log_std = ph.at("damping_log_std").get<double>();
  m->residual_dof = count_field(ph, "residual_dof");
  m->higher_mode_samples = count_field(ph, "higher_mode_samples");
  m->outlier_samples = ph.contains("outlier_samples") ? count_field(ph, "outlier_samples") : 0;
  m->iterations = count_field(ph, "iterations");
  m->condition_number = ph.at("condition_number").get<double>();
  if (ph.contains("servo") && !ph.at("servo").is_null()) {
    if (!ph.at("servo").is_string()) throw InvalidData("physics 'servo' must be a string or null");
    m->servo = ServoEstimate::from_fields(ph.at("servo").get<std::string>(), "physics model");
  }
  m->validate();
  return m;
}

}  // namespace

std::string pose_model_to_json(const PoseModel& model,
                               const std::optional<CrossValidationSummary>& cross_validation,
                               int indent) {
  ojson j;
  j["kind"] = std::string(model.kind());
  // A new model kind adds its branch here and in pose_model_from_json().
  if (const auto* q = dynamic_cast<const QuadraticPoseModel*>(&model)) {
    q->validate();
    j["version"] = QuadraticPoseModel::kFormatVersion;
    j["settle_version"] = kVersion;
    j["training"] = training_json(q->training);
    j["cross_validation"] = cross_validation_json(cross_validation);
    j["quadratic"] = quadratic_json(*q);
  } else if (const auto* ph = dynamic_cast<const PhysicsPoseModel*>(&model)) {
    ph->validate();
    j["version"] = PhysicsPoseModel::kFormatVersion;
    j["settle_version"] = kVersion;
    j["training"] = training_json(ph->training);
    j["cross_validation"] = cross_validation_json(cross_validation);
    j["physics"] = physics_json(*ph);
  } else {
    throw InvalidArgument("cannot write a pose model of kind '" + std::string(model.kind()) +
                          "' (known: quadratic, physics)");
  }
  return j.dump(indent);
}

PoseModelFile pose_model_from_json(std::string_view text, std::string_view source) {
  const std::string src(source);
  try {
    const json root = detail::parse_json_input(text, src);
    if (!root.is_object()) throw InvalidData("not a JSON object");
    const auto kind = root.at("kind").get<std::string>();
    const json& version = root.at("version");
    PoseModelFile file;
    if (kind == "quadratic") {
      if (!version.is_number_integer() ||
          version.get<long long>() != QuadraticPoseModel::kFormatVersion) {
        throw InvalidData("quadratic model version " + detail::json_excerpt(version) +
                          " is not supported (this settle reads version " +
                          std::to_string(QuadraticPoseModel::kFormatVersion) + ")");
      }
      file.model = quadratic_from(root);
    } else if (kind == "physics") {
      if (!version.is_number_integer() ||
          version.get<long long>() != PhysicsPoseModel::kFormatVersion) {
        throw InvalidData("physics model version " + detail::json_excerpt(version) +
                          " is not supported (this settle reads version " +
                          std::to_string(PhysicsPoseModel::kFormatVersion) + ")");
      }
      file.model = physics_from(root);
    } else {
      throw InvalidData("model kind '" + kind + "' is not supported (known: quadratic, physics)");
    }
    file.cross_validation = cross_validation_from(root.at("cross_validation"));
    return file;
  } catch (const nlohmann::json::exception& e) {
    throw InvalidData(src + ": not a settle pose model file: " + detail::json_error_text(e));
  } catch (const InvalidData& e) {
    // parse_json_input() names the source itself.
    const std::string what = e.what();
    if (what.rfind(src + ": ", 0) == 0) throw;
    throw InvalidData(src + ": " + what);
  } catch (const InvalidArgument& e) {
    throw InvalidData(src + ": " + e.what());
  }
}

void write_pose_model(const std::filesystem::path& path, const PoseModel& model,
                      const std::optional<CrossValidationSummary>& cross_validation) {
  write_file_atomic(path, pose_model_to_json(model, cross_validation) + "\n");
}

PoseModelFile read_pose_model(const std::filesystem::path& path) {
  return pose_model_from_json(read_text_file(path), path.string());
}

std::string pose_model_summary_to_json(const PoseModel& model,
                                       const std::optional<CrossValidationSummary>& cv,
                                       int indent) {
  ojson j;
  j["kind"] = std::string(model.kind());
  j["training"] = training_json(model.training_range());
  j["cross_validation"] = cross_validation_json(cv);
  if (const auto* q = dynamic_cast<const QuadraticPoseModel*>(&model)) {
    j["quadratic"] = {{"rank", q->rank()},
                      {"unidentifiable_terms", q->unidentifiable_terms()},
                      {"frequency_transform", std::string(to_string(q->frequency.transform))},
                      {"damping_transform", std::string(to_string(q->damping.transform))},
                      {"weighted", q->frequency.weighted},
                      {"frequency_residual_std", std::sqrt(q->frequency.residual_variance)},
                      {"damping_residual_std", std::sqrt(q->damping.residual_variance)},
                      {"condition_number", q->frequency.condition_number}};
  } else if (const auto* ph = dynamic_cast<const PhysicsPoseModel*>(&model)) {
    ojson parameters = ojson::array();
    for (const PhysicsParameter& p : ph->parameters) {
      parameters.push_back({{"name", p.name},
                            {"nominal", p.nominal},
                            {"value", p.value},
                            {"relative_std", p.log_std},
                            {"identifiable", p.identifiable}});
    }
    j["physics"] = {{"robot", ph->nominal.name},
                    {"robot_source", ph->robot_source},
                    {"parameters", parameters},
                    {"unidentifiable_parameters", ph->unidentifiable_parameters()},
                    {"frequency_residual_std", ph->frequency_log_std},
                    {"damping_residual_std", ph->damping_log_std},
                    {"higher_mode_samples", ph->higher_mode_samples},
                    {"iterations", ph->iterations},
                    {"condition_number", ph->condition_number}};
  }
  return j.dump(indent);
}

}  // namespace settle
