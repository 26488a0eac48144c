// Streaming, checks before motion, clean stops, jitter (motion.hpp).

#include "settle/robot_io/motion.hpp"

#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <time.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <numbers>
#include <sstream>

#include "settle/error.hpp"
#include "settle/robot_io/socket.hpp"

namespace settle::robot_io {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

std::string deg(double rad) {
  return format_number(std::round(rad / kDeg * 1e6) / 1e6);
}

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const double index = p * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(index));
  const std::size_t hi = std::min(lo + 1, v.size() - 1);
  const double w = index - static_cast<double>(lo);
  return v[lo] * (1.0 - w) + v[hi] * w;
}

}  // namespace

double SetpointPlan::duration_s() const {
  return q_rad.empty() ? 0.0 : static_cast<double>(q_rad.size() - 1) * period_s;
}

SetpointPlan plan_setpoints(const JointTrajectory& trajectory, double rate_hz,
                            std::string_view source, bool* resampled) {
  if (!(rate_hz > 0.0) || !std::isfinite(rate_hz)) {
    throw InvalidArgument("command rate " + format_number(rate_hz) + " Hz must be finite and > 0");
  }
  trajectory.validate();
  if (trajectory.joints() != kJointCount) {
    throw InvalidData(std::string(source) + ": " + std::to_string(trajectory.joints()) +
                      " joints; the robot drivers command six");
  }
  const double period = 1.0 / rate_hz;
  bool on_grid = false;
  if (trajectory.samples() >= 2 && is_uniform(trajectory)) {
    const double spacing = (trajectory.end_time_s() - trajectory.start_time_s()) /
                           static_cast<double>(trajectory.samples() - 1);
    on_grid = std::abs(spacing - period) <= 1e-6 * period;
  }
  const JointTrajectory grid = on_grid ? trajectory : resample(trajectory, rate_hz);
  if (resampled) *resampled = !on_grid;
  SetpointPlan plan;
  plan.period_s = period;
  plan.joint_names = trajectory.joint_names;
  plan.q_rad.resize(grid.samples());
  for (std::size_t k = 0; k < grid.samples(); ++k)
    for (std::size_t j = 0; j < kJointCount; ++j) plan.q_rad[k][j] = grid.positions_rad[j][k];
  return plan;
}

void check_start_pose(const SetpointPlan& plan, const JointArray& actual, double tolerance_rad,
                      std::string_view source) {
  if (plan.q_rad.empty()) throw InvalidData(std::string(source) + ": no setpoints");
  for (std::size_t j = 0; j < kJointCount; ++j) {
    const double error = std::abs(plan.q_rad.front()[j] - actual[j]);
    if (!(error <= tolerance_rad)) {
      const std::string name =
          j < plan.joint_names.size() ? plan.joint_names[j] : "J" + std::to_string(j + 1);
      throw InvalidData(std::string(source) + " starts at " + name + " = " +
                        deg(plan.q_rad.front()[j]) + " deg, but the robot is at " + deg(actual[j]) +
                        " deg (" + deg(error) + " deg apart; the start tolerance is " +
                        deg(tolerance_rad) +
                        " deg): move the robot to the trajectory's start, or plan from the actual "
                        "pose (settle run --to-deg)");
    }
  }
}

void check_setpoints(const SetpointPlan& plan, const JointLimits& limits, const JointArray& start,
                     std::string_view source) {
  limits.validate(kJointCount);
  const std::vector<JointArray>& q = plan.q_rad;
  if (q.empty()) throw InvalidData(std::string(source) + ": no setpoints");
  const double T = plan.period_s;
  auto name = [&](std::size_t j) {
    return j < plan.joint_names.size() ? plan.joint_names[j] : "J" + std::to_string(j + 1);
  };
  auto at = [&](std::size_t k) {
    return "setpoint " + std::to_string(k) + " (t = " + format_number(static_cast<double>(k) * T) +
           " s)";
  };
  const double slack = 1.0 + 1e-9;
  for (std::size_t k = 0; k < q.size(); ++k) {
    for (std::size_t j = 0; j < kJointCount; ++j) {
      const double x = q[k][j];
      if (!std::isfinite(x))
        throw InvalidData(std::string(source) + ": " + at(k) + " " + name(j) + " is not finite");
      if (!limits.position_min_rad.empty() &&
          (x < limits.position_min_rad[j] - 1e-12 || x > limits.position_max_rad[j] + 1e-12)) {
        throw InvalidData(std::string(source) + ": " + at(k) + " has " + name(j) + " = " + deg(x) +
                          " deg, outside the joint limits [" + deg(limits.position_min_rad[j]) +
                          ", " + deg(limits.position_max_rad[j]) + "] deg");
      }
      const double previous = k == 0 ? start[j] : q[k - 1][j];
      const double v = (x - previous) / T;
      if (std::abs(v) > limits.velocity_rad_s[j] * slack) {
        throw InvalidData(std::string(source) + ": " + at(k) + " moves " + name(j) + " at " +
                          deg(std::abs(v)) + " deg/s" + (k == 0 ? " from the actual pose" : "") +
                          ", above its speed limit " + deg(limits.velocity_rad_s[j]) + " deg/s");
      }
      // Second difference with rest before the first and after the last setpoint.
      const double before = k == 0 ? x : q[k - 1][j];
      const double after = k + 1 < q.size() ? q[k + 1][j] : x;
      const double a = (after - 2.0 * x + before) / (T * T);
      if (std::abs(a) > limits.acceleration_rad_s2[j] * slack) {
        throw InvalidData(std::string(source) + ": " + at(k) + " accelerates " + name(j) + " at " +
                          deg(std::abs(a)) + " deg/s^2, above its acceleration limit " +
                          deg(limits.acceleration_rad_s2[j]) + " deg/s^2");
      }
    }
  }
}

std::string JitterStats::to_string() const {
  std::ostringstream s;
  s.precision(17);
  s << "JitterStats{" << period_s << ", " << periods << ", " << p50_s << ", " << p99_s << ", "
    << max_s << ", " << lateness_p99_s << ", " << lateness_max_s << ", " << missed << "}";
  return s.str();
}

JitterStats jitter_stats(std::span<const double> t, std::span<const double> scheduled,
                         double period_s) {
  JitterStats j;
  j.period_s = period_s;
  if (t.size() < 2 || scheduled.size() != t.size()) return j;
  std::vector<double> deviation, lateness;
  deviation.reserve(t.size());
  lateness.reserve(t.size());
  for (std::size_t k = 0; k < t.size(); ++k) {
    const double late = std::max(0.0, t[k] - scheduled[k]);
    lateness.push_back(late);
    if (late > period_s) ++j.missed;
    if (k > 0) deviation.push_back(std::abs(t[k] - t[k - 1] - period_s));
  }
  j.periods = deviation.size();
  j.p50_s = percentile(deviation, 0.5);
  j.p99_s = percentile(deviation, 0.99);
  j.max_s = *std::max_element(deviation.begin(), deviation.end());
  j.lateness_p99_s = percentile(lateness, 0.99);
  j.lateness_max_s = *std::max_element(lateness.begin(), lateness.end());
  return j;
}

void sleep_until(double deadline_s) noexcept {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(std::floor(deadline_s));
  ts.tv_nsec = static_cast<long>((deadline_s - std::floor(deadline_s)) * 1e9);
  if (ts.tv_nsec >= 1000000000L) {
    ++ts.tv_sec;
    ts.tv_nsec -= 1000000000L;
  }
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

double Pacer::wait(std::size_t k) const noexcept {
  const double deadline_s = deadline(k);
  sleep_until(deadline_s);
  return deadline_s;
}

PhaseLock::PhaseLock(double period_s, double cycle_s, double gain, double max_step_s) noexcept
    : cycle_s_(cycle_s), gain_(gain), max_step_s_(max_step_s) {
  const double ratio = period_s / cycle_s;
  active_ = cycle_s > 0.0 && ratio > 0.5 && std::abs(ratio - std::round(ratio)) < 1e-6 * ratio;
}

double PhaseLock::correction(double deadline_s, double arrival_s) const noexcept {
  if (!active_) return 0.0;
  double e = deadline_s - arrival_s - 0.5 * cycle_s_;
  e -= cycle_s_ * std::round(e / cycle_s_);
  return std::clamp(-gain_ * e, -max_step_s_, max_step_s_);
}

double PhaseLock::first_deadline(double earliest_s, double arrival_s) const noexcept {
  if (!active_) return earliest_s;
  const double base = arrival_s + 0.5 * cycle_s_;
  return base + cycle_s_ * std::ceil((earliest_s - base) / cycle_s_);
}

bool request_realtime(int priority) noexcept {
  sched_param param{};
  param.sched_priority = priority;
  if (pthread_setschedparam(pthread_self(), SCHED_FIFO, &param) != 0) return false;
  mlockall(MCL_CURRENT | MCL_FUTURE);
  return true;
}

namespace {

// Restores the thread's scheduling policy on exit from run_motion().
struct SchedulingGuard {
  int policy = SCHED_OTHER;
  sched_param param{};
  bool changed = false;
  SchedulingGuard() { pthread_getschedparam(pthread_self(), &policy, &param); }
  ~SchedulingGuard() {
    if (changed) {
      pthread_setschedparam(pthread_self(), policy, &param);
      munlockall();
    }
  }
};

}  // namespace

RunReport run_motion(RobotDriver& driver, const SetpointPlan& plan, const RunOptions& options,
                     FeedbackSink* sink) {
  RunReport report;
  report.setpoints_planned = plan.q_rad.size();
  if (plan.q_rad.empty()) throw InvalidData(options.source + ": no setpoints");
  if (!(options.settle_s >= 0.0)) throw InvalidArgument("settle time must be >= 0 s");
  driver.poll(0.0, sink);
  if (driver.fault().is_set())
    throw RobotError(driver.fault().kind, std::string(driver.fault().message()));
  driver.check_ready();
  const RobotState start = driver.state();
  report.start_actual_rad = start.actual_q_rad;
  for (std::size_t j = 0; j < kJointCount; ++j)
    report.start_error_rad =
        std::max(report.start_error_rad, std::abs(plan.q_rad.front()[j] - start.actual_q_rad[j]));
  check_start_pose(plan, start.actual_q_rad, options.start_tolerance_rad, options.source);
  check_setpoints(plan, options.limits, start.actual_q_rad, options.source);
  if (options.dry_run) {
    report.dry_run = true;
    report.completed = true;
    return report;
  }
  driver.prepare_motion(start.actual_q_rad);

  const double T = plan.period_s;
  const double timeout = options.feedback_timeout_s > 0.0
                             ? options.feedback_timeout_s
                             : std::max(0.05, 12.0 * driver.feedback_period_s());
  const std::size_t hold = static_cast<std::size_t>(std::ceil(options.settle_s / T));
  std::vector<double> sends;
  sends.reserve(plan.q_rad.size() + hold + 4096);
  SchedulingGuard guard;
  if (options.realtime) {
    report.realtime = request_realtime();
    guard.changed = report.realtime;
  }
  Fault fault;
  // Deadlines mid-way through the controller's cycle (its feedback packets mark it).
  const PhaseLock lock(T, driver.feedback_period_s());
  {
    const std::uint64_t seen = driver.state().sequence;
    const double end = monotonic_s() + 4.0 * driver.feedback_period_s() + 0.05;
    while (driver.state().sequence == seen && monotonic_s() < end)
      driver.poll(end - monotonic_s(), sink);
  }
  Pacer pacer(lock.first_deadline(monotonic_s() + 2.0 * T, driver.state().host_time_s), T);
  std::vector<double> scheduled;
  scheduled.reserve(sends.capacity());
  std::uint64_t locked_to = driver.state().sequence;
  JointArray last = start.actual_q_rad, previous = start.actual_q_rad;
  std::size_t k = 0;
  auto track = [&] {
    const RobotState& s = driver.state();
    for (std::size_t j = 0; j < kJointCount; ++j)
      report.max_tracking_error_rad =
          std::max(report.max_tracking_error_rad, std::abs(s.target_q_rad[j] - s.actual_q_rad[j]));
  };
  // Until shortly before deadline k: read feedback as it arrives (accurate receive times for
  // the log and the phase lock), then sleep to the deadline itself.
  auto wait = [&] {
    constexpr double kMargin = 300e-6;
    while (true) {
      const double left = pacer.deadline(k) - monotonic_s();
      if (left <= kMargin) break;
      driver.poll(left - kMargin, sink);
      if (driver.state().sequence != locked_to) {
        locked_to = driver.state().sequence;
        pacer.shift(lock.correction(pacer.deadline(k), driver.state().host_time_s));
      }
    }
    scheduled.push_back(pacer.wait(k));
  };
  // One period: wait, look for a reason to stop, send, read. False: stop streaming.
  auto step = [&](const JointArray& q) {
    wait();
    if (options.interrupt && options.interrupt->load(std::memory_order_relaxed)) {
      fault.set(FaultKind::interrupted,
                "interrupted by the operator (SIGINT) after %zu of %zu setpoints",
                report.setpoints_sent, report.setpoints_planned);
    } else if (monotonic_s() - driver.state().host_time_s > timeout) {
      fault.set(FaultKind::feedback_timeout,
                "no feedback for %.0f ms (timeout %.0f ms) after %zu setpoints",
                1e3 * (monotonic_s() - driver.state().host_time_s), 1e3 * timeout,
                report.setpoints_sent);
    }
    if (fault.is_set() || driver.fault().is_set() || driver.check_state_fault()) {
      scheduled.pop_back();
      return false;
    }
    const bool sent = driver.send_setpoint(q);
    sends.push_back(monotonic_s());
    ++k;
    if (!sent) return false;
    previous = last;
    last = q;
    driver.poll(0.0, sink);
    track();
    return true;
  };
  bool ok = true;
  for (std::size_t i = 0; i < plan.q_rad.size() && ok; ++i) {
    ok = step(plan.q_rad[i]);
    if (ok) ++report.setpoints_sent;
  }
  // The free decay: hold the final setpoint (keeps the servo mode alive and the faults
  // watched) while the feedback is logged.
  for (std::size_t i = 0; i < hold && ok; ++i) ok = step(plan.q_rad.back());
  if (!ok && !fault.is_set()) fault = driver.fault();
  if (!ok && (fault.kind == FaultKind::interrupted || fault.kind == FaultKind::feedback_timeout) &&
      !driver.fault().is_set()) {
    // Bring every joint to rest within its acceleration limit: the speed falls linearly to 0.
    JointArray v{};
    double stop_time = 0.0;
    for (std::size_t j = 0; j < kJointCount; ++j) {
      v[j] = (last[j] - previous[j]) / T;
      stop_time = std::max(stop_time, std::abs(v[j]) / options.limits.acceleration_rad_s2[j]);
    }
    const auto n = static_cast<std::size_t>(std::ceil(stop_time / T));
    JointArray q = last;
    for (std::size_t i = 1; i <= n; ++i) {
      const double scale = 1.0 - static_cast<double>(i) / static_cast<double>(n);
      for (std::size_t j = 0; j < kJointCount; ++j) {
        q[j] += v[j] * scale * T;
        if (!options.limits.position_min_rad.empty())
          q[j] = std::clamp(q[j], options.limits.position_min_rad[j],
                            options.limits.position_max_rad[j]);
      }
      wait();
      ++k;
      if (!driver.send_setpoint(q)) {
        scheduled.pop_back();
        break;
      }
      sends.push_back(monotonic_s());
      ++report.stop_ramp_setpoints;
      driver.poll(0.0, sink);
    }
  }
  driver.stop_motion(ok);
  // Log what the robot does after the stop.
  const double after_end =
      monotonic_s() + (ok ? 0.1 : std::min(0.5, std::max(0.1, options.settle_s)));
  while (monotonic_s() < after_end) {
    if (driver.poll(0.01, sink) < 0) break;
  }
  report.completed = ok;
  report.fault = ok ? Fault{} : fault;
  report.stop_commands = driver.stop_commands_sent();
  report.jitter = jitter_stats(sends, scheduled, T);
  return report;
}

Fault record_feedback(RobotDriver& driver, double duration_s, const std::atomic<bool>* interrupt,
                      double feedback_timeout_s, FeedbackSink* sink) {
  Fault fault;
  const double timeout = feedback_timeout_s > 0.0
                             ? feedback_timeout_s
                             : std::max(0.05, 12.0 * driver.feedback_period_s());
  const double start = monotonic_s();
  while (true) {
    if (interrupt && interrupt->load(std::memory_order_relaxed)) break;
    if (duration_s > 0.0 && monotonic_s() - start >= duration_s) break;
    driver.poll(0.02, sink);
    if (driver.fault().is_set()) return driver.fault();
    if (monotonic_s() - driver.state().host_time_s > timeout) {
      fault.set(FaultKind::feedback_timeout, "no feedback for %.0f ms (timeout %.0f ms)",
                1e3 * (monotonic_s() - driver.state().host_time_s), 1e3 * timeout);
      return fault;
    }
  }
  return fault;
}

}  // namespace settle::robot_io
