// Included first: it configures nlohmann::json (see json_input.hpp).
#include "json_input.hpp"

#include "settle/robot.hpp"

#include <mujoco/mujoco.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <numbers>
#include <sstream>

#include "settle/error.hpp"

namespace settle {

std::string_view to_string(CommandInterpolation interpolation) {
  return interpolation == CommandInterpolation::linear ? "linear" : "hold";
}

// ---------------------------------------------------------------------------------------------
// Stiffness law

std::string_view to_string(StiffnessLaw law) {
  return law == StiffnessLaw::linear ? "linear" : "piecewise";
}

namespace {

// Deflections at the two torque thresholds of a piecewise law.
std::array<double, 2> breakpoints(const JointStiffness& s) {
  const auto& k = s.stiffness_nm_per_rad;
  const auto& t = s.threshold_nm;
  const double phi1 = t[0] / k[0];
  return {phi1, phi1 + (t[1] - t[0]) / k[1]};
}

}  // namespace

void JointStiffness::evaluate(double phi, double& torque, double& tangent) const noexcept {
  const auto& k = stiffness_nm_per_rad;
  if (law == StiffnessLaw::linear) {
    torque = k[0] * phi;
    tangent = k[0];
    return;
  }
  const double a = std::abs(phi);
  const auto [p1, p2] = breakpoints(*this);
  double tau = 0.0;
  if (a < p1) {
    tau = k[0] * a;
    tangent = k[0];
  } else if (a < p2) {
    tau = threshold_nm[0] + k[1] * (a - p1);
    tangent = k[1];
  } else {
    tau = threshold_nm[1] + k[2] * (a - p2);
    tangent = k[2];
  }
  torque = std::copysign(tau, phi);
}

double JointStiffness::torque_nm(double phi) const noexcept {
  double torque = 0.0, tangent = 0.0;
  evaluate(phi, torque, tangent);
  return torque;
}

double JointStiffness::tangent_nm_per_rad(double phi) const noexcept {
  double torque = 0.0, tangent = 0.0;
  evaluate(phi, torque, tangent);
  return tangent;
}

double JointStiffness::energy_j(double phi) const noexcept {
  const auto& k = stiffness_nm_per_rad;
  if (law == StiffnessLaw::linear) return 0.5 * k[0] * phi * phi;
  const double a = std::abs(phi);
  const auto [p1, p2] = breakpoints(*this);
  const double e1 = 0.5 * k[0] * p1 * p1;
  if (a < p1) return 0.5 * k[0] * a * a;
  if (a < p2) return e1 + threshold_nm[0] * (a - p1) + 0.5 * k[1] * (a - p1) * (a - p1);
  const double e2 = e1 + threshold_nm[0] * (p2 - p1) + 0.5 * k[1] * (p2 - p1) * (p2 - p1);
  return e2 + threshold_nm[1] * (a - p2) + 0.5 * k[2] * (a - p2) * (a - p2);
}

double JointStiffness::deflection_rad(double tau) const noexcept {
  const auto& k = stiffness_nm_per_rad;
  if (law == StiffnessLaw::linear) return tau / k[0];
  const double a = std::abs(tau);
  const auto [p1, p2] = breakpoints(*this);
  double phi = 0.0;
  if (a < threshold_nm[0]) {
    phi = a / k[0];
  } else if (a < threshold_nm[1]) {
    phi = p1 + (a - threshold_nm[0]) / k[1];
  } else {
    phi = p2 + (a - threshold_nm[1]) / k[2];
  }
  return std::copysign(phi, tau);
}

bool DriveEffects::any() const {
  return coulomb_nm > 0 || viscous_nm_s_per_rad > 0 || hysteresis_nm > 0 ||
         motor_peak_torque_nm > 0 || motor_max_speed_rad_s > 0;
}

void DriveEffects::validate(std::string_view what) const {
  auto check = [&](double v, const char* field, bool positive = false) {
    if (!std::isfinite(v) || v < 0 || (positive && v == 0)) {
      throw InvalidData(std::string(what) + ": drive " + field + " " + format_number(v) +
                        (positive ? " must be finite and > 0" : " must be finite and >= 0"));
    }
  };
  check(coulomb_nm, "coulomb_nm");
  check(friction_speed_rad_s, "friction_speed_rad_s", true);
  check(viscous_nm_s_per_rad, "viscous_nm_s_per_rad");
  check(hysteresis_nm, "hysteresis_nm");
  check(hysteresis_stiffness_nm_per_rad, "hysteresis_stiffness_nm_per_rad", hysteresis_nm > 0);
  check(motor_peak_torque_nm, "motor_peak_torque_nm");
  check(rotor_inertia_kgm2, "rotor_inertia_kgm2", motor_peak_torque_nm > 0);
  check(motor_max_speed_rad_s, "motor_max_speed");
}

std::string DriveEffects::to_string() const {
  return "settle::DriveEffects{" + format_number(coulomb_nm) + ", " +
         format_number(friction_speed_rad_s) + ", " + format_number(viscous_nm_s_per_rad) + ", " +
         format_number(hysteresis_nm) + ", " + format_number(hysteresis_stiffness_nm_per_rad) +
         ", " + format_number(motor_peak_torque_nm) + ", " + format_number(rotor_inertia_kgm2) +
         ", " + format_number(motor_max_speed_rad_s) + "}";
}

double JointStiffness::max_stiffness_nm_per_rad() const noexcept {
  const auto& k = stiffness_nm_per_rad;
  return law == StiffnessLaw::linear ? k[0] : std::max({k[0], k[1], k[2]});
}

void JointStiffness::validate(std::string_view what) const {
  const std::size_t used = law == StiffnessLaw::linear ? 1 : 3;
  for (std::size_t i = 0; i < used; ++i) {
    const double k = stiffness_nm_per_rad[i];
    if (!std::isfinite(k) || k <= 0 || k > 1e12) {
      throw InvalidData(std::string(what) + ": stiffness K" + std::to_string(i + 1) + " = " +
                        format_number(k) + " Nm/rad must be in (0, 1e12]");
    }
  }
  if (law == StiffnessLaw::piecewise) {
    const auto& t = threshold_nm;
    if (!std::isfinite(t[0]) || !std::isfinite(t[1]) || t[0] <= 0 || t[1] <= t[0]) {
      throw InvalidData(std::string(what) + ": torque thresholds T1 = " + format_number(t[0]) +
                        " Nm, T2 = " + format_number(t[1]) + " Nm must satisfy 0 < T1 < T2");
    }
  }
}

std::string JointStiffness::to_string() const {
  const auto& k = stiffness_nm_per_rad;
  return "JointStiffness{StiffnessLaw::" + std::string(settle::to_string(law)) + ", {" +
         format_number(k[0]) + ", " + format_number(k[1]) + ", " + format_number(k[2]) + "}, {" +
         format_number(threshold_nm[0]) + ", " + format_number(threshold_nm[1]) + "}}";
}

// ---------------------------------------------------------------------------------------------
// Descriptions

std::vector<std::string> robot_names() {
  std::vector<std::string> names;
  std::error_code ec;
  const auto dir = data_dir() / "robots";
  for (const auto& entry : std::filesystem::directory_iterator(dir, ec)) {
    if (entry.path().extension() == ".json") names.push_back(entry.path().stem().string());
  }
  std::sort(names.begin(), names.end());
  return names;
}

namespace {

using Json = nlohmann::json;

// Typed access to a JSON document with messages naming the file and the key.
struct Reader {
  std::string source;

  const Json& at(const Json& j, const char* key) const {
    if (!j.is_object() || !j.contains(key)) {
      throw InvalidData(source + ": missing key '" + key + "'");
    }
    return j.at(key);
  }
  double number(const Json& j, const char* key) const {
    const Json& v = at(j, key);
    if (!v.is_number() || !std::isfinite(v.get<double>())) {
      throw InvalidData(source + ": '" + key + "' must be a finite number, got " +
                        detail::json_excerpt(v));
    }
    return v.get<double>();
  }
  std::string text(const Json& j, const char* key) const {
    const Json& v = at(j, key);
    if (!v.is_string()) {
      throw InvalidData(source + ": '" + key + "' must be a string, got " +
                        detail::json_excerpt(v));
    }
    return v.get<std::string>();
  }
  // An optional string: "" when absent.
  std::string optional_text(const Json& j, const char* key) const {
    return j.is_object() && j.contains(key) ? text(j, key) : std::string();
  }
  // A finite number in [lo, hi], named with its unit in the message.
  double number_in(const Json& j, const char* key, double lo, double hi, const char* unit) const {
    const double v = number(j, key);
    if (!(v >= lo && v <= hi)) {
      throw InvalidData(source + ": '" + key + "' " + format_number(v) + unit + " must be in [" +
                        format_number(lo) + ", " + format_number(hi) + "]" + unit);
    }
    return v;
  }
  std::vector<double> numbers(const Json& j, const char* key) const {
    const Json& v = at(j, key);
    if (!v.is_array()) {
      throw InvalidData(source + ": '" + key + "' must be an array of numbers, got " +
                        detail::json_excerpt(v));
    }
    std::vector<double> out;
    for (const Json& x : v) {
      if (!x.is_number() || !std::isfinite(x.get<double>())) {
        throw InvalidData(source + ": '" + key + "' must hold finite numbers, got " +
                          detail::json_excerpt(v));
      }
      out.push_back(x.get<double>());
    }
    return out;
  }
  template <std::size_t N>
  std::array<double, N> fixed(const Json& j, const char* key) const {
    const auto v = numbers(j, key);
    if (v.size() != N) {
      throw InvalidData(source + ": '" + key + "' must have " + std::to_string(N) +
                        " numbers, got " + std::to_string(v.size()));
    }
    std::array<double, N> out{};
    std::copy(v.begin(), v.end(), out.begin());
    return out;
  }
};

constexpr double kDeg = std::numbers::pi / 180.0;

// `path` locates the MJCF; `source` names the file in messages as the user gave it.
RobotDescription parse_description(std::string_view text, const std::filesystem::path& path,
                                   const std::string& source) {
  const Reader r{source};
  const Json j = detail::parse_json_input(text, r.source);
  if (!j.is_object()) throw InvalidData(r.source + ": a robot description is a JSON object");
  RobotDescription d;
  d.name = r.text(j, "name");
  d.title = r.optional_text(j, "title");
  d.mjcf = path.parent_path() / r.text(j, "mjcf");
  d.tcp_site = r.text(j, "tcp_site");
  d.accelerometer = r.text(j, "accelerometer");
  // The ranges are generous bounds of what a robot arm can have; beyond them the modal
  // analysis and the twin's step would work with meaningless (or infinite) numbers.
  d.mass_scale = r.number_in(j, "mass_scale", 1e-3, 1e3, "");
  // ζ = β ω / 2: β = 1 s already means critical damping at 0.32 Hz.
  d.damping_beta_s = r.number_in(j, "damping_beta_s", 0.0, 1.0, " s");
  const Json& p = r.at(j, "payload");
  d.payload.body = r.text(p, "body");
  d.payload.max_kg = r.number_in(p, "max_kg", 0.0, 1e4, " kg");
  d.payload.com_m = r.fixed<3>(p, "com_m");
  for (double x : d.payload.com_m) {
    if (std::abs(x) > 10.0) {
      throw InvalidData(r.source + ": payload com_m " + format_number(x) +
                        " m must be within 10 m of the flange");
    }
  }
  d.payload.radius_of_gyration_m = r.number_in(p, "radius_of_gyration_m", 0.0, 10.0, " m");
  for (double deg : r.numbers(j, "home_deg")) d.home_rad.push_back(deg * kDeg);

  const Json& motors = r.at(j, "motors");
  if (!motors.is_array() || motors.empty()) {
    throw InvalidData(r.source + ": 'motors' must be a non-empty array");
  }
  for (const Json& m : motors) {
    MotorSpec spec{r.text(m, "name"), r.text(m, "joint"),
                   r.number_in(m, "max_speed_deg_s", 1e-3, 1e5, " deg/s") * kDeg};
    d.motors.push_back(std::move(spec));
  }
  if (d.home_rad.size() != d.motors.size()) {
    throw InvalidData(r.source + ": home_deg has " + std::to_string(d.home_rad.size()) +
                      " angles for " + std::to_string(d.motors.size()) + " motors");
  }

  const Json& joints = r.at(j, "elastic_joints");
  if (!joints.is_array()) throw InvalidData(r.source + ": 'elastic_joints' must be an array");
  for (const Json& e : joints) {
    ElasticJointSpec spec;
    spec.joint = r.text(e, "joint");
    const std::string what = r.source + ": elastic joint " + spec.joint;
    const std::string law = r.text(e, "law");
    if (law == "linear") {
      spec.stiffness.law = StiffnessLaw::linear;
      const double k = r.number(e, "stiffness_nm_per_rad");
      spec.stiffness.stiffness_nm_per_rad = {k, k, k};
    } else if (law == "piecewise") {
      spec.stiffness.law = StiffnessLaw::piecewise;
      spec.stiffness.stiffness_nm_per_rad = r.fixed<3>(e, "stiffness_nm_per_rad");
      spec.stiffness.threshold_nm = r.fixed<2>(e, "thresholds_nm");
    } else {
      throw InvalidData(what + ": law '" + law + "' must be linear or piecewise");
    }
    spec.stiffness.validate(what);
    if (e.contains("drive")) {
      const Json& dv = r.at(e, "drive");
      if (!dv.is_object()) throw InvalidData(what + ": 'drive' must be an object");
      auto opt = [&](const char* key, double fallback) {
        return dv.contains(key) ? r.number(dv, key) : fallback;
      };
      DriveEffects& de = spec.drive;
      de.coulomb_nm = opt("coulomb_nm", 0.0);
      de.friction_speed_rad_s = opt("friction_speed_rad_s", de.friction_speed_rad_s);
      de.viscous_nm_s_per_rad = opt("viscous_nm_s_per_rad", 0.0);
      de.hysteresis_nm = opt("hysteresis_nm", 0.0);
      de.hysteresis_stiffness_nm_per_rad = opt("hysteresis_stiffness_nm_per_rad", 0.0);
      de.motor_peak_torque_nm = opt("motor_peak_torque_nm", 0.0);
      de.rotor_inertia_kgm2 = opt("rotor_inertia_kgm2", 0.0);
      de.motor_max_speed_rad_s = opt("motor_max_speed_deg_s", 0.0) * kDeg;
      de.validate(what);
    }
    // The motor on the other side of the spring is the one that names this hinge.
    for (std::size_t m = 0; m < d.motors.size(); ++m) {
      if (d.motors[m].joint == spec.joint) spec.motor = static_cast<int>(m);
    }
    d.joints.push_back(std::move(spec));
  }
  d.notes = r.optional_text(j, "notes");
  return d;
}

}  // namespace

RobotDescription without_drive_effects(RobotDescription description) {
  for (ElasticJointSpec& j : description.joints) j.drive = DriveEffects{};
  return description;
}

RobotDescription read_robot_description(std::string_view name_or_path) {
  const std::string arg(name_or_path);
  const bool is_path = arg.find('/') != std::string::npos ||
                       (arg.size() > 5 && arg.substr(arg.size() - 5) == ".json");
  std::filesystem::path path;
  if (is_path) {
    path = arg;
  } else {
    const auto names = robot_names();
    if (std::find(names.begin(), names.end(), arg) == names.end()) {
      std::string known;
      for (const auto& n : names) known += (known.empty() ? "" : ", ") + n;
      throw InvalidArgument("unknown robot '" + arg + "': known robots are " +
                            (known.empty() ? std::string("none") : known) + " (in " +
                            (data_dir() / "robots").string() + "; set SETTLE_DATA_DIR)");
    }
    path = data_dir() / "robots" / (arg + ".json");
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError("cannot open robot description '" + path.string() + "'");
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw IoError("cannot read robot description '" + path.string() + "'");
  return parse_description(text.str(), std::filesystem::absolute(path), path.string());
}

RobotDescription parse_robot_description(std::string_view json_text,
                                         const std::filesystem::path& path) {
  return parse_description(json_text, path, path.string());
}

Payload default_payload(const RobotDescription& d, double mass_kg) {
  const double r = d.payload.radius_of_gyration_m;
  const double i = mass_kg * r * r;
  return Payload{mass_kg, d.payload.com_m, {i, i, i}};
}

std::string Payload::to_string() const {
  return "Payload{" + format_number(mass_kg) + ", {" + format_number(com_m[0]) + ", " +
         format_number(com_m[1]) + ", " + format_number(com_m[2]) + "}, {" +
         format_number(inertia_kgm2[0]) + ", " + format_number(inertia_kgm2[1]) + ", " +
         format_number(inertia_kgm2[2]) + "}}";
}

std::string Pose::to_string() const {
  std::string s = "Pose{{";
  for (std::size_t i = 0; i < 3; ++i) s += (i ? ", " : "") + format_number(position_m[i]);
  s += "}, {";
  for (std::size_t i = 0; i < 9; ++i) s += (i ? ", " : "") + format_number(rotation[i]);
  return s + "}}";
}

double ElasticMode::omega_rad_s() const {
  return 2.0 * std::numbers::pi * frequency_hz;
}

std::string ElasticMode::to_string() const {
  std::string s = "ElasticMode{" + format_number(frequency_hz) + ", " +
                  format_number(damping_ratio) + ", {" + format_number(tcp_direction[0]) + ", " +
                  format_number(tcp_direction[1]) + ", " + format_number(tcp_direction[2]) + "}, {";
  for (std::size_t i = 0; i < joint_shape.size(); ++i) {
    s += (i ? ", " : "") + format_number(joint_shape[i]);
  }
  return s + "}}";
}

std::string JointLimit::to_string() const {
  return "JointLimit{" + format_number(lower_rad) + ", " + format_number(upper_rad) + ", " +
         format_number(max_speed_rad_s) + "}";
}

Mode ElasticMode::to_mode() const {
  Mode m{frequency_hz, damping_ratio};
  m.validate("elastic mode");
  return m;
}

// ---------------------------------------------------------------------------------------------
// Robot

namespace {

struct DataDeleter {
  void operator()(mjData* d) const { mj_deleteData(d); }
};
using DataPtr = std::unique_ptr<mjData, DataDeleter>;

DataPtr make_data(const mjModel* m) {
  DataPtr d(mj_makeData(m));
  if (!d) throw Error("MuJoCo could not allocate its workspace");
  return d;
}

}  // namespace

// The MuJoCo workspaces of one robot's queries, kept for reuse: mj_makeData allocates the whole
// arena (stack included) and the first touches of fresh pages cost more than most queries, so a
// query leases a workspace and gives it back. A leased workspace is reset to the state
// mj_makeData gives (mj_resetData), so results do not depend on the earlier queries. One
// workspace per concurrent query, shared by copies of the robot (they share the model).
class RobotWorkspaces {
 public:
  std::vector<DataPtr> free;
  std::mutex mutex;
};

namespace {

// A workspace of `pool` for one query, returned on destruction.
class DataLease {
 public:
  DataLease(RobotWorkspaces& pool, const mjModel* m) : pool_(pool) {
    {
      const std::lock_guard<std::mutex> lock(pool_.mutex);
      if (!pool_.free.empty()) {
        data_ = std::move(pool_.free.back());
        pool_.free.pop_back();
      }
    }
    if (data_) {
      mj_resetData(m, data_.get());
    } else {
      data_ = make_data(m);
    }
  }
  ~DataLease() {
    try {
      const std::lock_guard<std::mutex> lock(pool_.mutex);
      pool_.free.push_back(std::move(data_));
    } catch (...) {
      // Out of memory growing the list: the workspace is freed instead of kept.
    }
  }
  DataLease(const DataLease&) = delete;
  DataLease& operator=(const DataLease&) = delete;
  [[nodiscard]] mjData* get() const { return data_.get(); }
  mjData* operator->() const { return data_.get(); }

 private:
  RobotWorkspaces& pool_;
  DataPtr data_;
};

// mj_loadXML keeps global parser state: one load at a time.
std::mutex& load_mutex() {
  static std::mutex m;
  return m;
}

// A fresh copy of the compiled MJCF at `path`. Parsing and compiling takes ~1 ms, copying a
// compiled model ~20 µs, and the physics pose model builds a robot per parameter set and
// payload (docs/pose_model.md), so each file is compiled once per process and copied; the
// file's size and modification time are part of the key, so an edited file is recompiled.
// Returns null with `error` filled when MuJoCo cannot load the file.
mjModel* load_model_copy(const std::filesystem::path& path, char* error, int error_size) {
  struct Entry {
    std::uintmax_t size = 0;
    std::filesystem::file_time_type time{};
    std::shared_ptr<const mjModel> model;
  };
  static std::map<std::string, Entry> cache;
  std::error_code ec;
  const std::uintmax_t size = std::filesystem::file_size(path, ec);
  const auto time =
      ec ? std::filesystem::file_time_type{} : std::filesystem::last_write_time(path, ec);
  std::shared_ptr<const mjModel> compiled;
  {
    std::lock_guard lock(load_mutex());
    auto it = cache.find(path.string());
    if (ec || it == cache.end() || it->second.size != size || it->second.time != time) {
      mjModel* raw = mj_loadXML(path.string().c_str(), nullptr, error, error_size);
      if (raw == nullptr) return nullptr;
      if (ec) return raw;  // size or time unknown: nothing to key a cache entry on
      Entry entry{size, time, std::shared_ptr<const mjModel>(raw, [](const mjModel* p) {
                    mj_deleteModel(const_cast<mjModel*>(p));
                  })};
      it = cache.insert_or_assign(path.string(), std::move(entry)).first;
    }
    compiled = it->second.model;
  }
  // Copying only reads the compiled model: no lock needed.
  return mj_copyModel(nullptr, compiled.get());
}

// Adds a payload (mass, centre of mass and principal inertias in the body frame) to a body's
// inertial properties, as MuJoCo's compiler would have: combined centre of mass, parallel-axis
// theorem, principal axes of the sum.
void merge_payload(mjModel* m, int body, const Payload& p) {
  if (p.mass_kg <= 0) return;
  const double mb = m->body_mass[body];
  const Eigen::Vector3d cb(m->body_ipos + 3 * body);
  double rb[9];
  mju_quat2Mat(rb, m->body_iquat + 4 * body);
  const Eigen::Matrix3d Rb = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(rb);
  const Eigen::Vector3d ib(m->body_inertia + 3 * body);
  const Eigen::Vector3d cp(p.com_m.data());
  const double mt = mb + p.mass_kg;
  const Eigen::Vector3d c = (mb * cb + p.mass_kg * cp) / mt;
  auto shift = [](double mass, const Eigen::Vector3d& r) {
    return Eigen::Matrix3d(mass *
                           (r.squaredNorm() * Eigen::Matrix3d::Identity() - r * r.transpose()));
  };
  const Eigen::Matrix3d I = Rb * ib.asDiagonal() * Rb.transpose() + shift(mb, cb - c) +
                            Eigen::Vector3d(p.inertia_kgm2.data()).asDiagonal().toDenseMatrix() +
                            shift(p.mass_kg, cp - c);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(I);
  Eigen::Matrix3d R = eig.eigenvectors();
  if (R.determinant() < 0) R.col(2) = -R.col(2);
  const Eigen::Matrix<double, 3, 3, Eigen::RowMajor> Rr = R;
  double quat[4];
  mju_mat2Quat(quat, Rr.data());
  mju_normalize4(quat);
  m->body_mass[body] = mt;
  for (int i = 0; i < 3; ++i) {
    m->body_ipos[3 * body + i] = c[i];
    // Round-off can make a zero principal moment slightly negative.
    m->body_inertia[3 * body + i] = std::max(eig.eigenvalues()[i], 0.0);
  }
  for (int i = 0; i < 4; ++i) m->body_iquat[4 * body + i] = quat[i];
}

void set_configuration(const mjModel* m, mjData* d, std::span<const double> q) {
  for (int i = 0; i < m->nq; ++i) d->qpos[i] = q[static_cast<std::size_t>(i)];
}

}  // namespace

Robot::Robot(RobotDescription description, const Payload& payload)
    : description_(std::move(description)),
      payload_(payload),
      workspaces_(std::make_shared<RobotWorkspaces>()) {
  const RobotDescription& d = description_;
  const std::string where = "robot '" + d.name + "'";
  // Payload first: it is the caller's argument, the rest is the description's data.
  const bool payload_ok =
      std::isfinite(payload.mass_kg) && payload.mass_kg >= 0 && payload.mass_kg <= d.payload.max_kg;
  if (!payload_ok) {
    throw InvalidArgument("payload " + format_number(payload.mass_kg) + " kg of " + where +
                          " must be in [0, " + format_number(d.payload.max_kg) + "] kg");
  }
  for (std::size_t i = 0; i < 3; ++i) {
    if (!std::isfinite(payload.com_m[i]) || !std::isfinite(payload.inertia_kgm2[i]) ||
        payload.inertia_kgm2[i] < 0) {
      throw InvalidArgument("payload of " + where + ": " + payload.to_string() +
                            " needs a finite centre of mass and finite inertias >= 0");
    }
  }

  char error[1024] = "";
  mjModel* raw = load_model_copy(d.mjcf, error, sizeof error);
  if (raw == nullptr) {
    throw InvalidData(where + ": MuJoCo cannot load '" + d.mjcf.string() + "': " + error);
  }
  std::shared_ptr<mjModel> model(raw, [](mjModel* p) { mj_deleteModel(p); });
  mjModel* m = model.get();
  const std::string mjcf = where + ", " + d.mjcf.filename().string();

  // Every degree of freedom is a hinge with a spring.
  spring_of_dof_.resize(static_cast<std::size_t>(m->nv));
  std::vector<bool> have(static_cast<std::size_t>(m->nv), false);
  for (int j = 0; j < m->njnt; ++j) {
    const char* name = mj_id2name(m, mjOBJ_JOINT, j);
    if (m->jnt_type[j] != mjJNT_HINGE || m->jnt_qposadr[j] != m->jnt_dofadr[j]) {
      throw InvalidData(mjcf + ": joint '" + std::string(name ? name : "?") +
                        "' is not a hinge; the elastic model needs hinges only");
    }
  }
  for (const ElasticJointSpec& s : d.joints) {
    const int j = mj_name2id(m, mjOBJ_JOINT, s.joint.c_str());
    if (j < 0) throw InvalidData(mjcf + ": elastic joint '" + s.joint + "' is not in the model");
    const auto dof = static_cast<std::size_t>(m->jnt_dofadr[j]);
    if (have[dof]) throw InvalidData(mjcf + ": elastic joint '" + s.joint + "' listed twice");
    have[dof] = true;
    spring_of_dof_[dof] = s;
  }
  for (int j = 0; j < m->njnt; ++j) {
    if (!have[static_cast<std::size_t>(m->jnt_dofadr[j])]) {
      throw InvalidData(mjcf + ": hinge '" + std::string(mj_id2name(m, mjOBJ_JOINT, j)) +
                        "' has no entry in elastic_joints");
    }
  }
  for (const MotorSpec& motor : d.motors) {
    const int j = mj_name2id(m, mjOBJ_JOINT, motor.joint.c_str());
    if (j < 0) {
      throw InvalidData(mjcf + ": motor " + motor.name + " drives '" + motor.joint +
                        "', which is not in the model");
    }
    if (!m->jnt_limited[j]) {
      throw InvalidData(mjcf + ": hinge '" + motor.joint + "' of motor " + motor.name +
                        " needs a range (the motor limits)");
    }
    motor_dof_.push_back(m->jnt_dofadr[j]);
    limits_.push_back({m->jnt_range[2 * j], m->jnt_range[2 * j + 1], motor.max_speed_rad_s});
  }
  tcp_site_ = mj_name2id(m, mjOBJ_SITE, d.tcp_site.c_str());
  if (tcp_site_ < 0) throw InvalidData(mjcf + ": no site '" + d.tcp_site + "' (tcp_site)");
  accelerometer_ = mj_name2id(m, mjOBJ_SENSOR, d.accelerometer.c_str());
  if (accelerometer_ < 0 || m->sensor_type[accelerometer_] != mjSENS_ACCELEROMETER) {
    throw InvalidData(mjcf + ": no accelerometer sensor '" + d.accelerometer + "'");
  }
  const int payload_body = mj_name2id(m, mjOBJ_BODY, d.payload.body.c_str());
  if (payload_body < 0) {
    throw InvalidData(mjcf + ": no body '" + d.payload.body + "' for the payload");
  }

  // The unmodelled mass (motors, gears, cables) scales every link uniformly: centres of mass
  // stay, masses and inertias grow.
  for (int b = 1; b < m->nbody; ++b) {
    m->body_mass[b] *= d.mass_scale;
    for (int i = 0; i < 3; ++i) m->body_inertia[3 * b + i] *= d.mass_scale;
  }
  merge_payload(m, payload_body, payload);
  // The springs and dampers are settle's (the law may be piecewise); the motors, not the links,
  // are limited; there is nothing to collide with.
  m->opt.disableflags |= mjDSBL_CONSTRAINT | mjDSBL_LIMIT | mjDSBL_CONTACT | mjDSBL_PASSIVE |
                         mjDSBL_ACTUATION | mjDSBL_FRICTIONLOSS | mjDSBL_EQUALITY;
  m->opt.gravity[0] = 0.0;
  m->opt.gravity[1] = 0.0;
  m->opt.gravity[2] = -kStandardGravity;
  {
    DataPtr data = make_data(m);
    mj_setConst(m, data.get());
  }
  model_ = std::move(model);
  check_pose(d.home_rad, where + " home pose");
}

void Robot::check_pose(std::span<const double> pose, std::string_view what) const {
  if (pose.size() != motor_count()) {
    throw InvalidArgument(std::string(what) + " has " + std::to_string(pose.size()) +
                          " angles, robot '" + description_.name + "' has " +
                          std::to_string(motor_count()) + " motors");
  }
  for (std::size_t i = 0; i < pose.size(); ++i) {
    const JointLimit& l = limits_[i];
    if (!std::isfinite(pose[i]) || pose[i] < l.lower_rad || pose[i] > l.upper_rad) {
      throw InvalidArgument(std::string(what) + ": " + description_.motors[i].name + " = " +
                            format_number(pose[i] / kDeg) + " deg is outside its limits [" +
                            format_number(l.lower_rad / kDeg) + ", " +
                            format_number(l.upper_rad / kDeg) + "] deg");
    }
  }
}

std::vector<double> Robot::rigid_configuration(std::span<const double> pose) const {
  check_pose(pose);
  std::vector<double> q(dof(), 0.0);
  for (std::size_t i = 0; i < motor_count(); ++i) {
    q[static_cast<std::size_t>(motor_dof_[i])] = pose[i];
  }
  return q;
}

namespace {

void check_configuration(const Robot& r, std::span<const double> q) {
  if (q.size() != r.dof()) {
    throw InvalidArgument("link configuration has " + std::to_string(q.size()) +
                          " angles, robot '" + r.description().name + "' has " +
                          std::to_string(r.dof()) + " hinges");
  }
  for (double x : q) {
    if (!std::isfinite(x)) throw InvalidArgument("link configuration holds a non-finite angle");
  }
}

// Positions and composite inertias at q (what the mass matrix, Jacobians and RNE need).
void position_stage(const mjModel* m, mjData* d, std::span<const double> q) {
  set_configuration(m, d, q);
  mj_kinematics(m, d);
  mj_comPos(m, d);
}

Eigen::VectorXd gravity_of(const mjModel* m, mjData* d, std::span<const double> q) {
  position_stage(m, d, q);
  mju_zero(d->qvel, m->nv);
  mj_comVel(m, d);
  Eigen::VectorXd g(m->nv);
  mj_rne(m, d, 0, g.data());
  return g;
}

}  // namespace

Pose Robot::tcp_pose(std::span<const double> q) const {
  check_configuration(*this, q);
  const mjModel* m = model();
  DataLease d(*workspaces_, m);
  set_configuration(m, d.get(), q);
  mj_kinematics(m, d.get());
  Pose p;
  for (int i = 0; i < 3; ++i) p.position_m[i] = d->site_xpos[3 * tcp_site_ + i];
  for (int i = 0; i < 9; ++i) p.rotation[i] = d->site_xmat[9 * tcp_site_ + i];
  return p;
}

Pose Robot::flange_pose(std::span<const double> pose) const {
  return tcp_pose(rigid_configuration(pose));
}

Eigen::MatrixXd Robot::tcp_jacobian(std::span<const double> q) const {
  check_configuration(*this, q);
  const mjModel* m = model();
  DataLease d(*workspaces_, m);
  position_stage(m, d.get(), q);
  Eigen::Matrix<double, 3, Eigen::Dynamic, Eigen::RowMajor> jac(3, m->nv);
  mj_jacSite(m, d.get(), jac.data(), nullptr, tcp_site_);
  return jac;
}

Eigen::MatrixXd Robot::mass_matrix(std::span<const double> q) const {
  check_configuration(*this, q);
  const mjModel* m = model();
  DataLease d(*workspaces_, m);
  position_stage(m, d.get(), q);
  mj_crb(m, d.get());
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> full(m->nv, m->nv);
  mj_fullM(m, full.data(), d->qM);
  return full;
}

Eigen::VectorXd Robot::gravity_torque(std::span<const double> q) const {
  check_configuration(*this, q);
  DataLease d(*workspaces_, model());
  return gravity_of(model(), d.get(), q);
}

Eigen::MatrixXd Robot::inverse_dynamics(const Eigen::MatrixXd& q, const Eigen::MatrixXd& qd,
                                        const Eigen::MatrixXd& qdd) const {
  const auto n = static_cast<Eigen::Index>(dof());
  if (q.rows() != n || qd.rows() != n || qdd.rows() != n || qd.cols() != q.cols() ||
      qdd.cols() != q.cols()) {
    throw InvalidArgument("inverse dynamics of robot '" + description_.name + "': configuration " +
                          std::to_string(q.rows()) + "x" + std::to_string(q.cols()) + ", speeds " +
                          std::to_string(qd.rows()) + "x" + std::to_string(qd.cols()) +
                          " and accelerations " + std::to_string(qdd.rows()) + "x" +
                          std::to_string(qdd.cols()) + " must all be " + std::to_string(n) +
                          " x samples");
  }
  if (!q.allFinite() || !qd.allFinite() || !qdd.allFinite()) {
    throw InvalidArgument("inverse dynamics of robot '" + description_.name +
                          "': non-finite configuration, speed or acceleration");
  }
  const mjModel* m = model();
  DataLease d(*workspaces_, m);
  Eigen::MatrixXd tau(n, q.cols());
  for (Eigen::Index k = 0; k < q.cols(); ++k) {
    for (Eigen::Index i = 0; i < n; ++i) {
      d->qpos[i] = q(i, k);
      d->qvel[i] = qd(i, k);
      d->qacc[i] = qdd(i, k);
    }
    mj_kinematics(m, d.get());
    mj_comPos(m, d.get());
    mj_comVel(m, d.get());
    mj_rne(m, d.get(), 1, tau.col(k).data());
  }
  return tau;
}

Eigen::MatrixXd Robot::gravity_stiffness(std::span<const double> q) const {
  check_configuration(*this, q);
  const mjModel* m = model();
  DataLease d(*workspaces_, m);
  const auto n = static_cast<Eigen::Index>(dof());
  // Central differences: the truncation error (h²/6 g''') is ~1e-13 of g, round-off ~1e-10.
  constexpr double h = 1e-6;
  std::vector<double> qq(q.begin(), q.end());
  Eigen::MatrixXd G(n, n);
  for (Eigen::Index j = 0; j < n; ++j) {
    const auto jj = static_cast<std::size_t>(j);
    qq[jj] = q[jj] + h;
    const Eigen::VectorXd plus = gravity_of(m, d.get(), qq);
    qq[jj] = q[jj] - h;
    const Eigen::VectorXd minus = gravity_of(m, d.get(), qq);
    qq[jj] = q[jj];
    G.col(j) = (plus - minus) / (2 * h);
  }
  // The Hessian of the potential is symmetric; symmetrising removes the difference noise.
  return 0.5 * (G + G.transpose());
}

double Robot::gravity_energy_j(std::span<const double> q) const {
  check_configuration(*this, q);
  const mjModel* m = model();
  DataLease d(*workspaces_, m);
  position_stage(m, d.get(), q);
  double u = 0.0;
  for (int b = 1; b < m->nbody; ++b)
    u -= m->body_mass[b] * mju_dot3(m->opt.gravity, d->xipos + 3 * b);
  return u;
}

StaticState Robot::equilibrium(std::span<const double> pose) const {
  return try_equilibrium(pose).take();
}

Outcome<StaticState> Robot::try_equilibrium(std::span<const double> pose) const {
  check_pose(pose);
  const mjModel* m = model();
  DataLease d(*workspaces_, m);
  const std::size_t n = dof();
  std::vector<double> ref = rigid_configuration(pose);  // spring rest angles
  std::vector<double> q = ref;
  // Fixed point q = ref − φ(g(q)): the springs are 100–1000× stiffer than the gravity
  // stiffness, so each iteration gains 2–3 digits.
  bool converged = false;
  Eigen::VectorXd g;
  for (int it = 0; it < 200 && !converged; ++it) {
    g = gravity_of(m, d.get(), q);
    double change = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
      const double next =
          ref[i] - spring_of_dof_[i].stiffness.deflection_rad(g[static_cast<Eigen::Index>(i)]);
      change = std::max(change, std::abs(next - q[i]));
      q[i] = next;
    }
    converged = change < 1e-14;
  }
  if (!converged) {
    return {std::nullopt, "robot '" + description_.name +
                              "': no static equilibrium found at this pose (gravity outweighs "
                              "the joint springs)"};
  }
  StaticState s;
  s.pose_rad.assign(pose.begin(), pose.end());
  s.link_rad = q;
  g = gravity_of(m, d.get(), q);
  for (std::size_t i = 0; i < n; ++i) {
    const double phi = ref[i] - q[i];
    s.deflection_rad.push_back(phi);
    s.torque_nm.push_back(spring_of_dof_[i].stiffness.torque_nm(phi));
    s.tangent_nm_per_rad.push_back(spring_of_dof_[i].stiffness.tangent_nm_per_rad(phi));
  }
  return {std::move(s), {}};
}

Eigen::MatrixXd Robot::effective_stiffness(const StaticState& rest) const {
  const Eigen::Map<const Eigen::VectorXd> kt(
      rest.tangent_nm_per_rad.data(), static_cast<Eigen::Index>(rest.tangent_nm_per_rad.size()));
  if (static_cast<std::size_t>(kt.size()) != dof()) {
    throw InvalidArgument("static state has " + std::to_string(kt.size()) + " hinges, robot '" +
                          description_.name + "' has " + std::to_string(dof()));
  }
  // A drive with hysteresis adds the Dahl law's small-amplitude slope σ: a vibration much
  // smaller than T_h / σ about a rest state sees σ (1 ∓ z / T_h) on its two half-cycles, σ on
  // average, in parallel with the spring's tangent (DriveEffects).
  Eigen::VectorXd k = kt;
  for (std::size_t i = 0; i < dof(); ++i) {
    const DriveEffects& e = spring_of_dof_[i].drive;
    if (e.hysteresis_nm > 0) k[static_cast<Eigen::Index>(i)] += e.hysteresis_stiffness_nm_per_rad;
  }
  return Eigen::MatrixXd(k.asDiagonal()) + gravity_stiffness(rest.link_rad);
}

Eigen::MatrixXd Robot::damping_matrix(const StaticState& rest) const {
  if (rest.tangent_nm_per_rad.size() != dof()) {
    throw InvalidArgument("static state has " + std::to_string(rest.tangent_nm_per_rad.size()) +
                          " hinges, robot '" + description_.name + "' has " +
                          std::to_string(dof()));
  }
  Eigen::VectorXd c(static_cast<Eigen::Index>(dof()));
  for (std::size_t i = 0; i < dof(); ++i) {
    c[static_cast<Eigen::Index>(i)] = description_.damping_beta_s * rest.tangent_nm_per_rad[i];
  }
  return c.asDiagonal();
}

ModalAnalysis Robot::modes(std::span<const double> pose) const {
  return try_modes(pose).take();
}

Outcome<ModalAnalysis> Robot::try_modes(std::span<const double> pose) const {
  Outcome<StaticState> rest = try_equilibrium(pose);
  if (!rest.ok()) return {std::nullopt, std::move(rest.message)};
  ModalAnalysis result;
  result.rest = std::move(*rest.value);
  const auto& q = result.rest.link_rad;
  const Eigen::MatrixXd M = mass_matrix(q);
  const Eigen::MatrixXd K = effective_stiffness(result.rest);
  const Eigen::MatrixXd D = damping_matrix(result.rest);
  const Eigen::MatrixXd J = tcp_jacobian(q);
  // K φ = ω² M φ with φᵀ M φ = 1 (Eigen's normalisation for this problem type).
  Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> eig(K, M);
  if (eig.info() != Eigen::Success) {
    return {std::nullopt,
            "robot '" + description_.name + "': the modal eigenproblem did not converge"};
  }
  for (Eigen::Index k = 0; k < eig.eigenvalues().size(); ++k) {
    const double w2 = eig.eigenvalues()[k];
    if (!(w2 > 0)) {
      return {std::nullopt,
              "robot '" + description_.name +
                  "': the rest pose is unstable (a mode has omega^2 = " + format_number(w2) + ")"};
    }
    const double w = std::sqrt(w2);
    const Eigen::VectorXd phi = eig.eigenvectors().col(k);
    ElasticMode mode;
    mode.frequency_hz = w / (2 * std::numbers::pi);
    mode.damping_ratio = phi.dot(D * phi) / (2 * w);
    Eigen::Index big = 0;
    phi.cwiseAbs().maxCoeff(&big);
    const Eigen::VectorXd shape = phi / phi[big];
    mode.joint_shape.assign(shape.data(), shape.data() + shape.size());
    Eigen::Vector3d t = J * phi;
    if (t.norm() > 1e-9 * J.norm() * phi.norm()) {
      t.normalize();
      Eigen::Index tb = 0;
      t.cwiseAbs().maxCoeff(&tb);
      if (t[tb] < 0) t = -t;
      mode.tcp_direction = {t[0], t[1], t[2]};
    }
    result.modes.push_back(std::move(mode));
  }
  return {std::move(result), {}};
}

Robot load_robot(std::string_view name_or_path, double payload_kg) {
  RobotDescription d = read_robot_description(name_or_path);
  const Payload p = default_payload(d, payload_kg);
  return Robot(std::move(d), p);
}

JointLimits motion_limits(const Robot& robot, double speed_fraction) {
  if (!(std::isfinite(speed_fraction) && speed_fraction > 0.0 && speed_fraction <= 1.0)) {
    throw InvalidArgument("speed fraction " + format_number(speed_fraction) + " must be in (0, 1]");
  }
  JointLimits l;
  for (const JointLimit& j : robot.limits()) {
    const double v = speed_fraction * j.max_speed_rad_s;
    l.velocity_rad_s.push_back(v);
    l.acceleration_rad_s2.push_back(v / 0.25);
    l.jerk_rad_s3.push_back(v / 0.25 / 0.05);
    l.position_min_rad.push_back(j.lower_rad);
    l.position_max_rad.push_back(j.upper_rad);
  }
  return l;
}

}  // namespace settle
