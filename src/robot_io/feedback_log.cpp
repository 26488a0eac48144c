// The feedback log and the external accelerometer's alignment (feedback_log.hpp).

#include "settle/robot_io/feedback_log.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "settle/error.hpp"
#include "text.hpp"

namespace settle::robot_io {

std::string RobotState::to_string() const {
  std::ostringstream s;
  s.precision(17);
  auto list = [&s](const auto& v) { detail::write_list(s, v); };
  s << "RobotState{" << controller_time_s << ", " << host_time_s << ", " << unix_time_s << ", ";
  list(target_q_rad);
  s << ", ";
  list(actual_q_rad);
  s << ", ";
  list(tool_acc);
  s << ", " << robot_mode << ", " << safety_mode << ", " << program_state << ", " << speed_scaling
    << ", " << echo << ", " << sequence << "}";
  return s.str();
}

FeedbackLog::FeedbackLog(std::size_t reserve) {
  samples_.reserve(reserve);
}

void FeedbackLog::on_feedback(const RobotState& state) noexcept {
  try {
    samples_.push_back(state);
  } catch (...) {
    ++dropped_;
  }
}

namespace {

// "q3_cmd", "q3": built by appending (GCC 12 warns falsely about "q" + to_string(j) + "_cmd").
std::string joint_column(int j, const char* suffix) {
  std::string s("q");
  s += std::to_string(j);
  s += suffix;
  return s;
}

}  // namespace

const std::vector<std::string>& feedback_log_columns() {
  static const std::vector<std::string> columns = [] {
    std::vector<std::string> c{"time_s", "unix_time_s"};
    for (int j = 1; j <= 6; ++j) c.push_back(joint_column(j, "_cmd"));
    for (int j = 1; j <= 6; ++j) c.push_back(joint_column(j, "_actual"));
    for (const char* a : {"acc_x", "acc_y", "acc_z", "robot_mode", "safety_mode", "program_state"})
      c.push_back(a);
    return c;
  }();
  return columns;
}

CsvTable feedback_log_table(std::span<const RobotState> samples) {
  if (samples.empty()) throw NoResult("the robot sent no feedback: nothing to log");
  CsvTable t;
  t.source = "feedback log";
  t.columns = feedback_log_columns();
  t.data.assign(t.columns.size(), {});
  for (auto& c : t.data) c.reserve(samples.size());
  const double t0 = samples.front().controller_time_s;
  for (const RobotState& s : samples) {
    std::size_t c = 0;
    t.data[c++].push_back(s.controller_time_s - t0);
    t.data[c++].push_back(s.unix_time_s);
    for (std::size_t j = 0; j < kJointCount; ++j) t.data[c++].push_back(s.target_q_rad[j]);
    for (std::size_t j = 0; j < kJointCount; ++j) t.data[c++].push_back(s.actual_q_rad[j]);
    for (std::size_t a = 0; a < 3; ++a) t.data[c++].push_back(s.tool_acc[a]);
    t.data[c++].push_back(s.robot_mode);
    t.data[c++].push_back(s.safety_mode);
    t.data[c++].push_back(s.program_state);
  }
  return t;
}

namespace {

// The bounds of align_accelerometer()'s input: times and the offset within ±1e12 s (31 700
// years), joints within ±100 rad (as calibration datasets), so that the clock fit and the
// interpolation stay finite (a log spanning ±1e308 s aligned to NaN).
constexpr double kMaxTime_s = 1e12;
constexpr double kMaxJoint_rad = 100.0;

void check_within(const std::vector<double>& v, double bound, const std::string& what,
                  const char* unit) {
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (!(std::abs(v[i]) <= bound)) {
      throw InvalidData(what + ": row " + std::to_string(i + 1) + " value " + format_number(v[i]) +
                        " is outside ±" + format_number(bound) + " " + unit);
    }
  }
}

void check_increasing(const std::vector<double>& t, const std::string& what) {
  for (std::size_t i = 1; i < t.size(); ++i) {
    if (!(t[i] > t[i - 1])) {
      throw InvalidData(what + ": row " + std::to_string(i + 1) + " time " + format_number(t[i]) +
                        " does not come after " + format_number(t[i - 1]) + ": time must increase");
    }
  }
}

// Linear interpolation of y(x) at xq, x increasing; `hint` walks forward with xq.
double interpolate(const std::vector<double>& x, const std::vector<double>& y, double xq,
                   std::size_t& hint) {
  while (hint + 1 < x.size() && x[hint + 1] < xq) ++hint;
  if (hint + 1 >= x.size()) return y.back();
  const double w = (xq - x[hint]) / (x[hint + 1] - x[hint]);
  return y[hint] + std::clamp(w, 0.0, 1.0) * (y[hint + 1] - y[hint]);
}

}  // namespace

CsvTable align_accelerometer(const CsvTable& log, const CsvTable& accel, const AccelAlignment& a) {
  if (!(std::abs(a.offset_s) <= kMaxTime_s)) {
    throw InvalidArgument("accelerometer time offset " + format_number(a.offset_s) +
                          " s is outside ±" + format_number(kMaxTime_s) + " s");
  }
  const std::vector<double>& log_t = log.column("time_s");
  const std::vector<double>& log_unix = log.column("unix_time_s");
  check_within(log_t, kMaxTime_s, log.source + " time_s", "s");
  check_within(log_unix, kMaxTime_s, log.source + " unix_time_s", "s");
  check_increasing(log_t, log.source + " time_s");
  if (log.rows() < 2) throw InvalidData(log.source + ": fewer than two rows to align to");
  const std::vector<double>& acc_t_raw = accel.column(a.time_column);
  check_within(acc_t_raw, kMaxTime_s, accel.source + " " + a.time_column, "s");
  check_increasing(acc_t_raw, accel.source + " " + a.time_column);
  std::array<const std::vector<double>*, 3> axes{};
  for (std::size_t i = 0; i < 3; ++i) axes[i] = &accel.column(a.axes[i]);

  // The accelerometer's times on the controller clock.
  // t = intercept + slope (acc_time + offset − u0), the sum formed before the product so that
  // Unix-epoch magnitudes cancel exactly.
  double slope = 1.0, intercept = 0.0, u0 = 0.0;
  if (!a.log_clock) {
    // Least-squares line time_s = intercept + slope (unix - u0) through the log's pairs.
    u0 = log_unix.front();
    double su = 0, st = 0, suu = 0, sut = 0;
    const auto n = static_cast<double>(log.rows());
    for (std::size_t i = 0; i < log.rows(); ++i) {
      const double u = log_unix[i] - u0;
      su += u;
      st += log_t[i];
      suu += u * u;
      sut += u * log_t[i];
    }
    const double den = n * suu - su * su;
    slope = den > 0 ? (n * sut - su * st) / den : 1.0;
    intercept = (st - slope * su) / n;
  }
  CsvTable out;
  out.source = accel.source + " aligned to " + log.source;
  out.columns = {"time_s", "unix_time_s"};
  for (int j = 1; j <= 6; ++j) out.columns.push_back(joint_column(j, "_cmd"));
  for (int j = 1; j <= 6; ++j) out.columns.push_back(joint_column(j, "_actual"));
  for (const char* axis : {"acc_x", "acc_y", "acc_z"}) out.columns.push_back(axis);
  out.data.assign(out.columns.size(), {});
  std::vector<const std::vector<double>*> joints;
  for (int j = 1; j <= 6; ++j) joints.push_back(&log.column(joint_column(j, "_cmd")));
  for (int j = 1; j <= 6; ++j) joints.push_back(&log.column(joint_column(j, "_actual")));
  for (std::size_t j = 0; j < joints.size(); ++j) {
    check_within(*joints[j], kMaxJoint_rad, log.source + " " + out.columns[2 + j], "rad");
  }
  std::vector<std::size_t> hints(joints.size(), 0);
  std::size_t unix_hint = 0;
  for (std::size_t r = 0; r < accel.rows(); ++r) {
    const double t = intercept + slope * (acc_t_raw[r] + a.offset_s - u0);
    if (t < log_t.front() || t > log_t.back()) continue;
    out.data[0].push_back(t);
    out.data[1].push_back(interpolate(log_t, log_unix, t, unix_hint));
    for (std::size_t j = 0; j < joints.size(); ++j)
      out.data[2 + j].push_back(interpolate(log_t, *joints[j], t, hints[j]));
    for (std::size_t i = 0; i < 3; ++i) out.data[14 + i].push_back((*axes[i])[r]);
  }
  if (out.data[0].size() < 2) {
    throw InvalidData(accel.source + ": its " + a.time_column + " span [" +
                      format_number(acc_t_raw.front()) + ", " + format_number(acc_t_raw.back()) +
                      "] does not overlap the feedback log " + log.source +
                      (a.log_clock ? " (time_s " : " (unix_time_s ") +
                      format_number(a.log_clock ? log_t.front() : log_unix.front()) + " to " +
                      format_number(a.log_clock ? log_t.back() : log_unix.back()) +
                      "); check the clocks or give --accel-offset-s");
  }
  return out;
}

}  // namespace settle::robot_io
