// settle::robot_io drivers against the mock controllers on loopback: a whole motion for every
// vendor and firmware, and every fault of docs/robots.md ("What stops it") with the proof that
// the motion stopped (the mock's own count of the commands it received).

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <numbers>
#include <thread>

#include "settle/error.hpp"
#include "settle/robot_io.hpp"
#include "test_support.hpp"

namespace rio = settle::robot_io;

namespace {

constexpr double deg(double d) {
  return d * std::numbers::pi / 180.0;
}

enum class Kind { dobot_v3, dobot_v4, ur_e, ur_cb3 };

std::string name_of(Kind k) {
  switch (k) {
    case Kind::dobot_v3:
      return "DobotV3";
    case Kind::dobot_v4:
      return "DobotV4";
    case Kind::ur_e:
      return "UrE";
    case Kind::ur_cb3:
      return "UrCb3";
  }
  return "?";
}

bool is_ur(Kind k) {
  return k == Kind::ur_e || k == Kind::ur_cb3;
}

// A mock of either vendor and a driver connected to it.
struct Bench {
  std::unique_ptr<rio::DobotMock> dobot;
  std::unique_ptr<rio::UrMock> ur;
  std::unique_ptr<rio::RobotDriver> driver;
  rio::JointArray start{0.0, 0.0, deg(90), 0.0, deg(90), 0.0};

  Bench(Kind k, const rio::MockFaults& faults = {}, int robot_mode = -100, int safety_mode = 1,
        double speed_fraction = 1.0) {
    if (is_ur(k)) {
      rio::UrMock::Options o;
      o.start_q_rad = start;
      o.faults = faults;
      o.series = k == Kind::ur_e ? rio::UrSeries::e_series : rio::UrSeries::cb3;
      if (robot_mode != -100) o.robot_mode = robot_mode;
      o.safety_mode = safety_mode;
      o.speed_fraction = speed_fraction;
      ur = std::make_unique<rio::UrMock>(o);
      driver = rio::make_ur_driver(ur->client_config());
    } else {
      rio::DobotMock::Options o;
      o.start_q_rad = start;
      o.faults = faults;
      o.firmware = k == Kind::dobot_v3 ? rio::DobotFirmware::v3 : rio::DobotFirmware::v4;
      if (robot_mode != -100) o.robot_mode = robot_mode;
      o.error_id = robot_mode == 9 ? 22 : 0;
      dobot = std::make_unique<rio::DobotMock>(o);
      driver = rio::make_dobot_driver(dobot->client_config());
    }
  }
  rio::MockReport report() const { return ur ? ur->report() : dobot->report(); }

  // A rest-to-rest move of J2 by `delta_deg` from the start pose, at the driver's rate.
  rio::SetpointPlan plan(double delta_deg) const {
    std::vector<double> a(start.begin(), start.end()), b = a;
    b[1] += deg(delta_deg);
    const settle::JointTrajectory t = settle::resample(
        settle::plan_move(a, b, settle::test::six_joint_limits()), driver->command_rate_hz());
    return rio::plan_setpoints(t, driver->command_rate_hz(), "move");
  }
  static rio::RunOptions options() {
    rio::RunOptions o;
    o.limits = settle::test::six_joint_limits();
    o.settle_s = 0.1;
    o.realtime = false;
    return o;
  }
};

class RobotIoMock : public ::testing::TestWithParam<Kind> {};

INSTANTIATE_TEST_SUITE_P(Vendors, RobotIoMock,
                         ::testing::Values(Kind::dobot_v3, Kind::dobot_v4, Kind::ur_e,
                                           Kind::ur_cb3),
                         [](const ::testing::TestParamInfo<Kind>& p) { return name_of(p.param); });

}  // namespace

TEST_P(RobotIoMock, StreamsAWholeMoveThatTheControllerFollows) {
  Bench b(GetParam());
  b.driver->connect(2.0);
  const rio::SetpointPlan plan = b.plan(15.0);
  rio::FeedbackLog log;
  const rio::RunReport r = rio::run_motion(*b.driver, plan, Bench::options(), &log);
  ASSERT_TRUE(r.completed) << r.fault.message();
  EXPECT_EQ(r.setpoints_sent, plan.q_rad.size());
  EXPECT_EQ(r.stop_ramp_setpoints, 0u);
  const rio::MockReport m = b.report();
  EXPECT_GE(m.motion_commands, plan.q_rad.size());
  EXPECT_NEAR(m.final_target_rad[1], plan.q_rad.back()[1], 1e-6);
  // Nothing was commanded faster than the planned limit (120 deg/s for J2).
  EXPECT_LE(m.max_command_speed_rad_s, deg(120) * 1.02);
  EXPECT_GT(m.max_command_speed_rad_s, deg(60));
  // The feedback shows the move: the last logged target is the end pose.
  ASSERT_GT(log.samples().size(), 10u);
  EXPECT_NEAR(log.samples().back().target_q_rad[1], plan.q_rad.back()[1], 1e-6);
  EXPECT_GT(r.jitter.periods, plan.q_rad.size() / 2);
  if (is_ur(GetParam())) {
    EXPECT_EQ(m.programs, 1u);
  }
}

TEST_P(RobotIoMock, DryRunSendsNoMotion) {
  Bench b(GetParam());
  b.driver->connect(2.0);
  rio::RunOptions o = Bench::options();
  o.dry_run = true;
  const rio::RunReport r = rio::run_motion(*b.driver, b.plan(15.0), o, nullptr);
  EXPECT_TRUE(r.dry_run);
  EXPECT_EQ(r.setpoints_sent, 0u);
  std::this_thread::sleep_for(std::chrono::milliseconds(30));
  EXPECT_EQ(b.report().motion_commands, 0u);
  EXPECT_EQ(b.report().programs, 0u);
}

TEST_P(RobotIoMock, RefusesATrajectoryThatDoesNotStartAtTheActualPose) {
  Bench b(GetParam());
  b.driver->connect(2.0);
  rio::SetpointPlan plan = b.plan(15.0);
  for (auto& q : plan.q_rad) q[0] += deg(2.0);
  EXPECT_THROW(rio::run_motion(*b.driver, plan, Bench::options(), nullptr), settle::InvalidData);
  EXPECT_EQ(b.report().motion_commands, 0u);
}

TEST_P(RobotIoMock, RefusesSetpointsOutsideTheLimits) {
  Bench b(GetParam());
  b.driver->connect(2.0);
  rio::SetpointPlan plan = b.plan(15.0);
  plan.period_s /= 3;  // three times the planned speed
  EXPECT_THROW(rio::run_motion(*b.driver, plan, Bench::options(), nullptr), settle::InvalidData);
  EXPECT_EQ(b.report().motion_commands, 0u);
}

TEST_P(RobotIoMock, ProtectiveStopMidMotionStopsTheStream) {
  rio::MockFaults f;
  f.protective_stop_at_s = 0.12;
  Bench b(GetParam(), f);
  b.driver->connect(2.0);
  const rio::SetpointPlan plan = b.plan(30.0);
  const rio::RunReport r = rio::run_motion(*b.driver, plan, Bench::options(), nullptr);
  EXPECT_FALSE(r.completed);
  EXPECT_EQ(r.fault.kind,
            is_ur(GetParam()) ? rio::FaultKind::protective_stop : rio::FaultKind::robot_error)
      << r.fault.message();
  EXPECT_LT(r.setpoints_sent, plan.q_rad.size());
  const rio::MockReport m = b.report();
  EXPECT_GE(m.fault_at_s, 0.0);
  // At most the setpoints already in flight (one feedback period) reach it after the stop.
  EXPECT_LE(m.motion_commands_after_fault, 3u);
  EXPECT_GE(m.stop_commands, 1u);
  EXPECT_GE(r.stop_commands, 1);
}

TEST_P(RobotIoMock, LostConnectionStopsTheStream) {
  rio::MockFaults f;
  f.drop_connection_at_s = 0.12;
  Bench b(GetParam(), f);
  b.driver->connect(2.0);
  const rio::SetpointPlan plan = b.plan(30.0);
  const rio::RunReport r = rio::run_motion(*b.driver, plan, Bench::options(), nullptr);
  EXPECT_FALSE(r.completed);
  EXPECT_TRUE(r.fault.kind == rio::FaultKind::connection_lost ||
              r.fault.kind == rio::FaultKind::feedback_timeout)
      << rio::to_string(r.fault.kind) << ": " << r.fault.message();
  EXPECT_LT(r.setpoints_sent, plan.q_rad.size());
  EXPECT_EQ(b.report().motion_commands_after_fault, 0u);
}

TEST_P(RobotIoMock, FeedbackTimeoutDeceleratesAndStops) {
  rio::MockFaults f;
  f.stall_feedback_at_s = 0.15;
  Bench b(GetParam(), f);
  b.driver->connect(2.0);
  const rio::SetpointPlan plan = b.plan(30.0);
  const rio::RunReport r = rio::run_motion(*b.driver, plan, Bench::options(), nullptr);
  EXPECT_FALSE(r.completed);
  EXPECT_EQ(r.fault.kind, rio::FaultKind::feedback_timeout) << r.fault.message();
  EXPECT_GT(r.stop_ramp_setpoints, 0u);
  const rio::MockReport m = b.report();
  EXPECT_GE(m.stop_commands, 1u);
  // The ramp stays within the speed the move had: no jump when it stops.
  EXPECT_LE(m.max_command_speed_rad_s, deg(120) * 1.02);
}

TEST_P(RobotIoMock, ControllerThatStopsReadingIsNotKeepingUp) {
  rio::MockFaults f;
  f.slow_reader_at_s = 0.1;
  Bench b(GetParam(), f);
  b.driver->connect(2.0);
  const rio::SetpointPlan plan = b.plan(40.0);
  const rio::RunReport r = rio::run_motion(*b.driver, plan, Bench::options(), nullptr);
  EXPECT_FALSE(r.completed);
  EXPECT_EQ(r.fault.kind, rio::FaultKind::not_keeping_up) << r.fault.message();
  EXPECT_LT(r.setpoints_sent, plan.q_rad.size());
  EXPECT_GE(r.stop_commands, 1);
}

TEST_P(RobotIoMock, ShortFeedbackPacketStopsTheStream) {
  rio::MockFaults f;
  f.short_packet_at_s = 0.1;
  Bench b(GetParam(), f);
  b.driver->connect(2.0);
  const rio::RunReport r = rio::run_motion(*b.driver, b.plan(30.0), Bench::options(), nullptr);
  EXPECT_FALSE(r.completed);
  EXPECT_TRUE(r.fault.kind == rio::FaultKind::malformed_packet ||
              r.fault.kind == rio::FaultKind::test_value)
      << rio::to_string(r.fault.kind) << ": " << r.fault.message();
  EXPECT_GE(b.report().stop_commands, 1u);
}

TEST_P(RobotIoMock, InterruptDeceleratesWithinTheLimitsAndStops) {
  Bench b(GetParam());
  b.driver->connect(2.0);
  std::atomic<bool> interrupt{false};
  rio::RunOptions o = Bench::options();
  o.interrupt = &interrupt;
  std::thread ctrl_c([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(250));
    interrupt = true;
  });
  const rio::SetpointPlan plan = b.plan(40.0);
  const rio::RunReport r = rio::run_motion(*b.driver, plan, o, nullptr);
  ctrl_c.join();
  EXPECT_FALSE(r.completed);
  EXPECT_EQ(r.fault.kind, rio::FaultKind::interrupted);
  EXPECT_GT(r.stop_ramp_setpoints, 0u);
  const rio::MockReport m = b.report();
  EXPECT_GE(m.stop_commands, 1u);
  EXPECT_LE(m.max_command_speed_rad_s, deg(120) * 1.02);
  EXPECT_LT(m.final_target_rad[1], plan.q_rad.back()[1] - deg(1.0));  // stopped short of the goal
}

TEST_P(RobotIoMock, RobotInErrorIsRefusedBeforeMotion) {
  Bench b(GetParam(), {}, is_ur(GetParam()) ? -100 : 9, is_ur(GetParam()) ? 3 : 1);
  b.driver->connect(2.0);
  try {
    rio::run_motion(*b.driver, b.plan(15.0), Bench::options(), nullptr);
    ADD_FAILURE();
  } catch (const rio::RobotError& e) {
    EXPECT_EQ(e.kind(),
              is_ur(GetParam()) ? rio::FaultKind::protective_stop : rio::FaultKind::robot_error);
    EXPECT_FALSE(e.motion_sent());
    if (!is_ur(GetParam())) {
      EXPECT_NE(std::string(e.what()).find("22"), std::string::npos) << e.what();
    }
  }
  EXPECT_EQ(b.report().motion_commands, 0u);
}

TEST_P(RobotIoMock, RobotNotEnabledIsRefusedBeforeMotion) {
  Bench b(GetParam(), {}, is_ur(GetParam()) ? 3 : 4);
  b.driver->connect(2.0);
  try {
    rio::run_motion(*b.driver, b.plan(15.0), Bench::options(), nullptr);
    ADD_FAILURE();
  } catch (const rio::RobotError& e) {
    EXPECT_EQ(e.kind(), rio::FaultKind::not_ready);
    EXPECT_NE(std::string(e.what()).find(is_ur(GetParam()) ? "POWER_OFF" : "DISABLED"),
              std::string::npos);
  }
  EXPECT_EQ(b.report().motion_commands, 0u);
}

TEST_P(RobotIoMock, ControllerThatNeverAnswers) {
  rio::MockFaults f;
  f.silent = true;
  Bench b(GetParam(), f);
  try {
    b.driver->connect(0.3);
    ADD_FAILURE();
  } catch (const rio::RobotError& e) {
    EXPECT_EQ(e.kind(), rio::FaultKind::no_answer) << e.what();
  }
}

TEST(RobotIoMockFaults, WrongPortIsAConnectFailure) {
  int port = 0;
  {
    rio::Listener probe("127.0.0.1", 0);
    port = probe.port();
  }  // closed: nothing listens there now
  rio::DobotConfig c;
  c.host = "127.0.0.1";
  c.feedback_port = port;
  auto driver = rio::make_dobot_driver(c);
  try {
    driver->connect(0.5);
    ADD_FAILURE();
  } catch (const rio::RobotError& e) {
    EXPECT_EQ(e.kind(), rio::FaultKind::connect_failed);
    EXPECT_NE(std::string(e.what()).find(std::to_string(port)), std::string::npos) << e.what();
  }
  rio::UrConfig u;
  u.host = "no-such-host.invalid";
  EXPECT_THROW(rio::make_ur_driver(u)->connect(0.5), rio::RobotError);
}

TEST(RobotIoMockFaults, DobotTestValueMismatchIsRefused) {
  rio::MockFaults f;
  f.bad_test_value = true;
  Bench b(Kind::dobot_v3, f);
  try {
    b.driver->connect(1.0);
    ADD_FAILURE();
  } catch (const rio::RobotError& e) {
    EXPECT_EQ(e.kind(), rio::FaultKind::test_value);
    EXPECT_NE(std::string(e.what()).find("0x0123456789ABCDEF"), std::string::npos);
  }
  EXPECT_EQ(b.report().motion_commands, 0u);
}

TEST(RobotIoMockFaults, RtdeProtocolVersionMismatchIsRefused) {
  rio::MockFaults f;
  f.refuse_protocol_version = true;
  Bench b(Kind::ur_e, f);
  try {
    b.driver->connect(1.0);
    ADD_FAILURE();
  } catch (const rio::RobotError& e) {
    EXPECT_EQ(e.kind(), rio::FaultKind::protocol);
    EXPECT_NE(std::string(e.what()).find("version 2"), std::string::npos);
  }
}

TEST(RobotIoMockFaults, UrSeriesMismatchIsRefused) {
  rio::UrMock::Options o;
  o.series = rio::UrSeries::cb3;
  rio::UrMock mock(o);
  rio::UrConfig c = mock.client_config();
  c.series = rio::UrSeries::e_series;
  try {
    rio::make_ur_driver(c)->connect(1.0);
    ADD_FAILURE();
  } catch (const rio::RobotError& e) {
    EXPECT_NE(std::string(e.what()).find("cb3"), std::string::npos) << e.what();
  }
}

TEST(RobotIoMockFaults, UrSpeedSliderBelowFullIsRefused) {
  Bench b(Kind::ur_e, {}, -100, 1, 0.5);
  b.driver->connect(1.0);
  try {
    rio::run_motion(*b.driver, b.plan(10.0), Bench::options(), nullptr);
    ADD_FAILURE();
  } catch (const rio::RobotError& e) {
    EXPECT_EQ(e.kind(), rio::FaultKind::not_ready);
    EXPECT_NE(std::string(e.what()).find("50 %"), std::string::npos) << e.what();
  }
  EXPECT_EQ(b.report().programs, 0u);
}

TEST(RobotIoMockFaults, DobotRejectedServoJStopsTheStream) {
  rio::MockFaults f;
  f.reject_motion_at_s = 0.1;
  Bench b(Kind::dobot_v4, f);
  b.driver->connect(1.0);
  const rio::RunReport r = rio::run_motion(*b.driver, b.plan(30.0), Bench::options(), nullptr);
  EXPECT_FALSE(r.completed);
  EXPECT_EQ(r.fault.kind, rio::FaultKind::command_rejected);
  EXPECT_NE(r.fault.message().find("-40001"), std::string_view::npos) << r.fault.message();
  EXPECT_GE(b.report().stop_commands, 1u);
  EXPECT_LE(b.report().motion_commands_after_fault, 3u);
}
