// Sender timing of settle run: the period jitter of run_motion()'s absolute-deadline,
// phase-locked loop streaming to the mock controllers on loopback at 125 Hz (Dobot V4, the
// feedback rate) and 500 Hz (UR e-Series), against a naive baseline measured in the same run:
// the same driver paced by a relative sleep of one period after each send (what a loop around
// time.sleep(t) does). docs/robots.md ("Sender timing") quotes the results.
//
// The machine's own floor is measured first: the same absolute-deadline sleep with no I/O.
//
// Usage: bench_jitter [--duration-s 60] [--no-realtime]

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <numbers>
#include <string>
#include <thread>
#include <vector>

#include "settle/robot.hpp"
#include "settle/robot_io.hpp"

namespace rio = settle::robot_io;

namespace {

// A slow sway of joint 1 (10 deg, a whole number of cycles of about 10 s, from rest to rest)
// for `duration_s` at `rate_hz`.
rio::SetpointPlan sway(const rio::JointArray& start, double rate_hz, double duration_s) {
  rio::SetpointPlan plan;
  plan.period_s = 1.0 / rate_hz;
  plan.joint_names = {"J1", "J2", "J3", "J4", "J5", "J6"};
  const double cycle_s = duration_s / std::max(1.0, std::round(duration_s / 10.0));
  const auto n = static_cast<std::size_t>(std::round(duration_s * rate_hz)) + 1;
  for (std::size_t k = 0; k < n; ++k) {
    rio::JointArray q = start;
    const double t = static_cast<double>(k) * plan.period_s;
    q[0] += 10.0 * std::numbers::pi / 180.0 * 0.5 *
            (1.0 - std::cos(2.0 * std::numbers::pi * t / cycle_s));
    plan.q_rad.push_back(q);
  }
  return plan;
}

void print(const char* what, double rate_hz, const rio::JitterStats& j, bool realtime) {
  std::printf(
      "%-34s %6.0f Hz %8zu periods  p50 %7.3f ms  p99 %7.3f ms  max %7.3f ms  missed %zu  (%s)\n",
      what, rate_hz, j.periods, 1e3 * j.p50_s, 1e3 * j.p99_s, 1e3 * j.max_s, j.missed,
      realtime ? "SCHED_FIFO" : "normal scheduling");
}

// The baseline: send, read, sleep one period (relative), repeat.
rio::JitterStats naive(rio::RobotDriver& driver, const rio::SetpointPlan& plan) {
  driver.check_ready();
  driver.prepare_motion(driver.state().actual_q_rad);
  std::vector<double> sends, scheduled;
  const double t0 = rio::monotonic_s();
  const auto period = std::chrono::duration<double>(plan.period_s);
  for (std::size_t k = 0; k < plan.q_rad.size(); ++k) {
    if (!driver.send_setpoint(plan.q_rad[k])) break;
    sends.push_back(rio::monotonic_s());
    scheduled.push_back(t0 + static_cast<double>(k) * plan.period_s);
    driver.poll(0.0, nullptr);
    std::this_thread::sleep_for(period);
  }
  driver.stop_motion(true);
  return rio::jitter_stats(sends, scheduled, plan.period_s);
}

// The machine's floor: the same absolute-deadline sleep with no I/O at all.
rio::JitterStats bare(double rate_hz, double duration_s, bool realtime, bool& got_realtime) {
  got_realtime = realtime && rio::request_realtime();
  const double period = 1.0 / rate_hz;
  const auto n = static_cast<std::size_t>(duration_s * rate_hz);
  std::vector<double> sends, scheduled;
  sends.reserve(n);
  scheduled.reserve(n);
  const rio::Pacer pacer(rio::monotonic_s() + period, period);
  for (std::size_t k = 0; k < n; ++k) {
    scheduled.push_back(pacer.wait(k));
    sends.push_back(rio::monotonic_s());
  }
  return rio::jitter_stats(sends, scheduled, period);
}

}  // namespace

int main(int argc, char** argv) {
  double duration_s = 60.0;
  bool realtime = true;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--duration-s") == 0 && i + 1 < argc)
      duration_s = std::stod(argv[++i]);
    else if (std::strcmp(argv[i], "--no-realtime") == 0)
      realtime = false;
    else {
      std::fprintf(stderr, "usage: bench_jitter [--duration-s S] [--no-realtime]\n");
      return 2;
    }
  }
  rio::RunOptions options;
  options.limits = settle::motion_limits(settle::load_robot("cr16", 0.0));
  options.settle_s = 0.0;
  options.realtime = realtime;
  options.feedback_timeout_s = 1.0;
  for (double rate : {125.0, 500.0}) {
    bool got = false;
    const rio::JitterStats j = bare(rate, duration_s, realtime, got);
    print("clock_nanosleep alone (no I/O)", rate, j, got);
    std::fflush(stdout);
  }
  for (int vendor = 0; vendor < 2; ++vendor) {
    for (int variant = 0; variant < 2; ++variant) {
      std::unique_ptr<rio::DobotMock> dobot;
      std::unique_ptr<rio::UrMock> ur;
      std::unique_ptr<rio::RobotDriver> driver;
      if (vendor == 0) {
        rio::DobotMock::Options o;
        o.firmware = rio::DobotFirmware::v4;
        dobot = std::make_unique<rio::DobotMock>(o);
        rio::DobotConfig c = dobot->client_config();
        c.max_unanswered = 1000;  // measure the timing; do not stop on a slow mock
        driver = rio::make_dobot_driver(c);
      } else {
        ur = std::make_unique<rio::UrMock>(rio::UrMock::Options{});
        rio::UrConfig c = ur->client_config();
        c.max_echo_lag_s = 1.0;
        c.watchdog_s = 1.0;
        driver = rio::make_ur_driver(c);
      }
      driver->connect(2.0);
      driver->poll(0.05, nullptr);
      const rio::SetpointPlan plan =
          sway(driver->state().actual_q_rad, driver->command_rate_hz(), duration_s);
      const std::string name =
          std::string(driver->name()) + (variant == 0 ? " settle run" : " relative sleep");
      if (variant == 0) {
        const rio::RunReport r = rio::run_motion(*driver, plan, options, nullptr);
        if (!r.completed) std::printf("  (stopped: %s)\n", std::string(r.fault.message()).c_str());
        print(name.c_str(), driver->command_rate_hz(), r.jitter, r.realtime);
      } else {
        print(name.c_str(), driver->command_rate_hz(), naive(*driver, plan), false);
      }
      std::fflush(stdout);
    }
  }
  return 0;
}
