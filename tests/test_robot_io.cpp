// settle::robot_io wire formats and streaming helpers, checked against the vendors' documented
// layouts (byte offsets written by hand here, not through the encoders under test).

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <numbers>
#include <random>

#include "settle/error.hpp"
#include "settle/robot_io.hpp"
#include "test_support.hpp"

namespace rio = settle::robot_io;
constexpr double deg(double d) {
  return d * std::numbers::pi / 180.0;
}

namespace {

template <typename T>
void poke(std::array<std::uint8_t, rio::kDobotPacketSize>& p, std::size_t at, T v) {
  std::memcpy(p.data() + at, &v, sizeof v);
}

}  // namespace

// Dobot TCP/IP protocol, real-time feedback: 1440 bytes, little-endian; message size at 0
// (uint16), robot mode at 24, timestamp at 32, TestValue at 48 (uint64), QTarget at 192,
// QActual at 432 (6 doubles, degrees), error status byte at 1029.
TEST(DobotFeedback, DecodesTheDocumentedOffsets) {
  std::array<std::uint8_t, rio::kDobotPacketSize> p{};
  poke<std::uint16_t>(p, 0, 1440);
  poke<std::uint64_t>(p, 24, 7);
  poke<std::uint64_t>(p, 32, 123456);
  poke<std::uint64_t>(p, 48, 0x0123456789ABCDEFull);
  poke<double>(p, 64, 100.0);
  for (int a = 0; a < 3; ++a) poke<double>(p, 120 + 8 * a, 0.5 + a);
  for (int j = 0; j < 6; ++j) {
    poke<double>(p, 192 + 8 * j, 10.0 * j);
    poke<double>(p, 432 + 8 * j, 10.0 * j + 0.25);
  }
  p[1026] = 1;
  p[1029] = 1;
  const rio::DobotFeedback f = rio::decode_dobot_feedback(p);
  EXPECT_EQ(f.message_size, 1440);
  EXPECT_EQ(f.robot_mode, 7u);
  EXPECT_EQ(f.time_stamp_ms, 123456u);
  EXPECT_EQ(f.test_value, rio::kDobotTestValue);
  EXPECT_EQ(f.speed_scaling, 100.0);
  EXPECT_EQ(f.tool_accelerometer[2], 2.5);
  EXPECT_EQ(f.q_target_deg[5], 50.0);
  EXPECT_EQ(f.q_actual_deg[3], 30.25);
  EXPECT_EQ(f.enable_status, 1);
  EXPECT_EQ(f.error_status, 1);
  rio::Fault fault;
  EXPECT_TRUE(rio::check_dobot_feedback(f, fault));
  // The encoder writes the same bytes back.
  std::array<std::uint8_t, rio::kDobotPacketSize> q{};
  rio::encode_dobot_feedback(f, q);
  EXPECT_EQ(std::memcmp(p.data(), q.data(), p.size()), 0);
}

TEST(DobotFeedback, RejectsAWrongSizeOrTestValue) {
  rio::DobotFeedback f;
  f.test_value = 0xEFCDAB8967452301ull;  // byte-swapped
  rio::Fault fault;
  EXPECT_FALSE(rio::check_dobot_feedback(f, fault));
  EXPECT_EQ(fault.kind, rio::FaultKind::test_value);
  EXPECT_NE(fault.message().find("0xEFCDAB8967452301"), std::string_view::npos);
  rio::DobotFeedback g;
  g.message_size = 720;
  rio::Fault second;
  EXPECT_FALSE(rio::check_dobot_feedback(g, second));
  EXPECT_EQ(second.kind, rio::FaultKind::malformed_packet);
  EXPECT_NE(second.message().find("720"), std::string_view::npos);
}

TEST(DobotReply, ParsesTheReplyForm) {
  const rio::DobotReply r = rio::parse_dobot_reply("0,{5},RobotMode();", "test");
  EXPECT_EQ(r.error_id, 0);
  EXPECT_EQ(r.values, "5");
  EXPECT_EQ(r.command, "RobotMode()");
  const rio::DobotReply e = rio::parse_dobot_reply(" -10000,{},Mov(1,2,3);\n", "test");
  EXPECT_EQ(e.error_id, -10000);
  EXPECT_EQ(e.values, "");
  const rio::DobotReply nested = rio::parse_dobot_reply("0,{[[22],[],[]]},GetErrorID();", "test");
  EXPECT_EQ(nested.values, "[[22],[],[]]");
  // "0\n,{…}" too: the streaming path reads the ErrorID and its comma without a blank between
  // (dobot_reply_error_id()), and the reply parser reads it the same way (fuzz_dobot found
  // them disagreeing).
  for (const char* bad : {"garbage", "x,{},A();", "0,A();", "0,{5", "0,{5},", "0\n,{},A();"}) {
    EXPECT_THROW(rio::parse_dobot_reply(bad, "test"), rio::RobotError) << bad;
  }
  try {
    rio::parse_dobot_reply("x,{},A();", "dashboard at h:1");
  } catch (const rio::RobotError& err) {
    EXPECT_EQ(err.kind(), rio::FaultKind::protocol);
    EXPECT_NE(std::string(err.what()).find("dashboard at h:1"), std::string::npos);
  }
}

TEST(DobotReply, NamesTheErrorIds) {
  EXPECT_EQ(rio::dobot_error_name(-2), "the robot is in alarm");
  EXPECT_EQ(rio::dobot_error_name(-10000), "unknown command");
  EXPECT_EQ(rio::dobot_error_name(-20000), "wrong number of parameters");
  EXPECT_EQ(rio::dobot_error_name(-30002), "parameter 2 has the wrong type");
  EXPECT_EQ(rio::dobot_error_name(-40001), "parameter 1 is out of range");
  EXPECT_EQ(rio::dobot_error_name(-60003), "optional parameter 3 is out of range");
  EXPECT_EQ(rio::dobot_error_name(-2147483647 - 1), "error -2147483648");  // −id overflowed an int
  int id = 1;
  EXPECT_TRUE(rio::dobot_reply_error_id(" -40001,{},ServoJ(0);", id));
  EXPECT_EQ(id, -40001);
  EXPECT_FALSE(rio::dobot_reply_error_id("-40001 ,{},ServoJ(0);", id));
  EXPECT_FALSE(rio::dobot_reply_error_id("-40001", id));
}

TEST(DobotServoJ, FormatsBothDialectsInDegrees) {
  std::array<char, 256> out{};
  const rio::JointArray q{0.0, std::numbers::pi / 2, -std::numbers::pi / 4, 0.1, 0.0, 1.0};
  ASSERT_GT(rio::format_dobot_servoj(rio::DobotFirmware::v3, q, 0.03, 50, 500, out), 0u);
  EXPECT_STREQ(out.data(),
               "ServoJ(0.000000,90.000000,-45.000000,5.729578,0.000000,57.295780,t=0.030000,"
               "lookahead_time=50.000000,gain=500.000000)");
  ASSERT_GT(rio::format_dobot_servoj(rio::DobotFirmware::v4, q, 0.008, 50, 500, out), 0u);
  EXPECT_NE(std::string(out.data()).find(",t=0.008000,aheadtime=50.000000,gain=500.000000)"),
            std::string::npos);
  std::array<char, 16> tiny{};
  EXPECT_EQ(rio::format_dobot_servoj(rio::DobotFirmware::v3, q, 0.03, 50, 500, tiny), 0u);
}

TEST(DobotConfig, ChecksTheRateAgainstTheFirmwaresTRange) {
  rio::DobotConfig c;
  EXPECT_EQ(c.rate_hz(), 31.25);  // t = 32 ms, four 8 ms controller cycles
  c.command_rate_hz = 125.0;      // t = 8 ms < 20 ms on V3
  EXPECT_THROW(c.validate(), settle::InvalidArgument);
  c.firmware = rio::DobotFirmware::v4;
  EXPECT_NO_THROW(c.validate());
  c.command_rate_hz = 300.0;  // t < 4 ms
  EXPECT_THROW(c.validate(), settle::InvalidArgument);
  c.command_rate_hz = 0.0;
  EXPECT_EQ(c.rate_hz(), 125.0);
  c.gain = 100.0;
  EXPECT_THROW(c.validate(), settle::InvalidArgument);
  EXPECT_THROW(rio::parse_dobot_firmware("v5"), settle::InvalidArgument);
}

// RTDE: uint16 size (header included), uint8 type, payload, big-endian.
TEST(Rtde, FramesPackagesBigEndian) {
  std::vector<std::uint8_t> out;
  const std::uint8_t version[] = {0x00, 0x02};
  rio::append_rtde_package(out, rio::RtdeType::request_protocol_version, version);
  EXPECT_EQ(out, (std::vector<std::uint8_t>{0x00, 0x05, 'V', 0x00, 0x02}));
  std::uint8_t d[8];
  rio::put_be_double(d, 500.0);  // 0x407F400000000000
  EXPECT_EQ(d[0], 0x40);
  EXPECT_EQ(d[1], 0x7F);
  EXPECT_EQ(d[2], 0x40);
  EXPECT_EQ(rio::get_be_double(d), 500.0);
  std::uint8_t i[4];
  rio::put_be32(i, 0x01020304u);
  EXPECT_EQ(i[0], 1);
  EXPECT_EQ(i[3], 4);
  EXPECT_EQ(rio::get_be32(i), 0x01020304u);
  std::array<std::uint8_t, 4> small{};
  EXPECT_EQ(rio::write_rtde_package(small, rio::RtdeType::start, version), 0u);
}

TEST(Rtde, ParsesSetupRepliesAndNamesBadFields) {
  rio::RtdeRecipe requested;
  requested.names = {"timestamp", "actual_q", "robot_mode"};
  requested.types = {rio::RtdeFieldType::double_, rio::RtdeFieldType::vector6d,
                     rio::RtdeFieldType::int32};
  std::string text = "DOUBLE,VECTOR6D,INT32";
  std::vector<std::uint8_t> payload{3};
  payload.insert(payload.end(), text.begin(), text.end());
  const rio::RtdeRecipe r = rio::parse_rtde_setup_reply(payload, requested, "test");
  EXPECT_EQ(r.id, 3);
  EXPECT_EQ(r.names, requested.names);
  EXPECT_EQ(r.types, requested.types);
  EXPECT_EQ(r.offsets(), (std::vector<std::size_t>{0, 8, 56}));
  EXPECT_EQ(r.data_size(), 60u);
  EXPECT_EQ(r.index_of("robot_mode"), 2);
  // Unknown or busy fields, a count or a type that differs: a package laid out by the reply's
  // types would be read past its end by the requested ones (fuzz_ur found a VECTOR3D, UINT8).
  for (const std::string bad :
       {"DOUBLE,NOT_FOUND,INT32", "DOUBLE,VECTOR6D,IN_USE", "DOUBLE,VECTOR6D", "DOUBLE,WHAT,INT32",
        "DOUBLE,VECTOR3D,INT32", "DOUBLE,VECTOR6D,UINT8"}) {
    std::vector<std::uint8_t> p{1};
    p.insert(p.end(), bad.begin(), bad.end());
    try {
      rio::parse_rtde_setup_reply(p, requested, "output setup");
      ADD_FAILURE() << bad;
    } catch (const rio::RobotError& e) {
      EXPECT_EQ(e.kind(), rio::FaultKind::protocol);
      EXPECT_NE(std::string(e.what()).find("output setup"), std::string::npos);
    }
  }
}

TEST(Rtde, DecodesTheOutputRecipesPackages) {
  // ur_output_recipe(): timestamp, target_q, actual_q, robot_mode, safety_mode, runtime_state,
  // target_speed_fraction, actual_tool_accelerometer, the echo register: 152 bytes.
  const rio::RtdeRecipe recipe = rio::ur_output_recipe(rio::UrRegisters{});
  ASSERT_EQ(recipe.data_size(), 152u);
  EXPECT_EQ(recipe.names.back(), "output_int_register_24");
  std::vector<std::uint8_t> payload(1 + 152, 0);
  payload[0] = 7;
  std::uint8_t* d = payload.data() + 1;
  rio::put_be_double(d, 12.5);
  for (std::size_t j = 0; j < 6; ++j) {
    rio::put_be_double(d + 8 + 8 * j, 0.1 * static_cast<double>(j));
    rio::put_be_double(d + 56 + 8 * j, -0.1 * static_cast<double>(j));
  }
  rio::put_be32(d + 104, 7);
  rio::put_be32(d + 108, 3);
  rio::put_be32(d + 112, 2);
  rio::put_be_double(d + 116, 0.5);
  for (std::size_t a = 0; a < 3; ++a)
    rio::put_be_double(d + 124 + 8 * a, 9.0 + static_cast<double>(a));
  rio::put_be32(d + 148, static_cast<std::uint32_t>(-1));
  rio::RobotState s;
  EXPECT_EQ(rio::decode_ur_output(7, payload, s), rio::RtdeData::decoded);
  EXPECT_EQ(s.controller_time_s, 12.5);
  EXPECT_EQ(s.target_q_rad[5], 0.5);
  EXPECT_EQ(s.actual_q_rad[5], -0.5);
  EXPECT_EQ(s.robot_mode, 7);
  EXPECT_EQ(s.safety_mode, 3);
  EXPECT_EQ(s.program_state, 2);
  EXPECT_EQ(s.speed_scaling, 0.5);
  EXPECT_EQ(s.tool_acc[2], 11.0);
  EXPECT_EQ(s.echo, -1);
  const rio::RobotState before = s;
  EXPECT_EQ(rio::decode_ur_output(8, payload, s), rio::RtdeData::other_recipe);
  payload.pop_back();
  EXPECT_EQ(rio::decode_ur_output(7, payload, s), rio::RtdeData::wrong_size);
  EXPECT_EQ(s, before);
}

TEST(UrServoProgram, ReadsTheRegistersAndServos) {
  rio::UrServoParams p;
  p.period_s = 0.008;
  p.registers = {0, 0};
  const std::string s = rio::ur_servo_program(p);
  EXPECT_EQ(s.rfind("def settle_servo():\n", 0), 0u);
  EXPECT_NE(s.find("settle_t = 0.008000"), std::string::npos);
  EXPECT_NE(s.find("read_input_float_register(settle_q_reg + 5)"), std::string::npos);
  EXPECT_NE(s.find("servoj(q, 0, 0, settle_t, settle_lookahead, settle_gain)"), std::string::npos);
  EXPECT_NE(s.find("stopj(settle_decel)"), std::string::npos);
  EXPECT_NE(s.find("\nend\nsettle_servo()\n"), std::string::npos);
  // Every "if"/"while"/"def" is closed by an "end".
  int open = 0;
  std::size_t at = 0;
  while (at < s.size()) {
    const std::size_t nl = s.find('\n', at);
    std::string line = s.substr(at, nl - at);
    line.erase(0, line.find_first_not_of(' '));
    if (line.rfind("if ", 0) == 0 || line.rfind("while ", 0) == 0 || line.rfind("def ", 0) == 0)
      ++open;
    if (line == "end") --open;
    at = nl + 1;
  }
  EXPECT_EQ(open, 0);
}

TEST(UrConfig, PicksRatesAndRegisters) {
  rio::UrConfig c;
  EXPECT_EQ(c.rate_hz(), 500.0);
  EXPECT_EQ(c.registers().double_base, 24);
  c.series = rio::UrSeries::cb3;
  EXPECT_EQ(c.rate_hz(), 125.0);
  EXPECT_EQ(c.registers().double_base, 0);
  c.register_base = 20;  // 20..25 leaves CB3's 0..23
  EXPECT_THROW(c.validate(), settle::InvalidArgument);
  c.register_base = 18;
  EXPECT_NO_THROW(c.validate());
  EXPECT_EQ(rio::ur_input_recipe(c.registers()).names.back(), "input_int_register_19");
  EXPECT_THROW(rio::parse_ur_series("cb2"), settle::InvalidArgument);
  EXPECT_EQ(rio::ur_safety_mode_name(3), "SAFETY_MODE_PROTECTIVE_STOP (3)");
  EXPECT_EQ(rio::ur_robot_mode_name(7), "ROBOT_MODE_RUNNING (7)");
}

namespace {

settle::JointTrajectory move(double to_deg, double rate = 125.0) {
  const std::vector<double> a{0, 0, deg(90), 0, deg(90), 0};
  std::vector<double> b = a;
  b[1] += deg(to_deg);
  return settle::resample(settle::plan_move(a, b, settle::test::six_joint_limits()), rate);
}

}  // namespace

TEST(Setpoints, UsesOnGridSamplesAndResamplesOthers) {
  bool resampled = true;
  const settle::JointTrajectory t = move(10.0, 125.0);
  const rio::SetpointPlan p = rio::plan_setpoints(t, 125.0, "t", &resampled);
  EXPECT_FALSE(resampled);
  EXPECT_EQ(p.q_rad.size(), t.samples());
  EXPECT_EQ(p.q_rad.back()[1], t.positions_rad[1].back());
  const rio::SetpointPlan q = rio::plan_setpoints(t, 500.0, "t", &resampled);
  EXPECT_TRUE(resampled);
  EXPECT_NEAR(q.duration_s(), p.duration_s(), 0.002 + 1e-9);
  EXPECT_DOUBLE_EQ(q.q_rad.back()[1], t.positions_rad[1].back());
  const settle::JointTrajectory two = settle::make_trajectory({"a", "b"}, {0, 1}, {{0, 1}, {0, 1}});
  EXPECT_THROW(rio::plan_setpoints(two, 125.0, "two", nullptr), settle::InvalidData);
}

TEST(Setpoints, ChecksLimitsBeforeAnythingIsSent) {
  const rio::SetpointPlan p = rio::plan_setpoints(move(20.0), 125.0, "move.csv");
  const rio::JointArray start = p.q_rad.front();
  EXPECT_NO_THROW(rio::check_setpoints(p, settle::test::six_joint_limits(), start, "move.csv"));
  // Position: a joint beyond its range.
  rio::SetpointPlan out = p;
  for (auto& q : out.q_rad) q[2] = deg(200);  // J3 is limited to +-160 deg
  try {
    rio::check_setpoints(out, settle::test::six_joint_limits(), out.q_rad.front(), "move.csv");
    ADD_FAILURE();
  } catch (const settle::InvalidData& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("move.csv"), std::string::npos);
    EXPECT_NE(m.find("J3"), std::string::npos);
    EXPECT_NE(m.find("setpoint 0"), std::string::npos);
    EXPECT_NE(m.find("160"), std::string::npos);
  }
  // Speed: the same move twice as fast.
  rio::SetpointPlan fast = p;
  fast.period_s /= 2;
  EXPECT_THROW(rio::check_setpoints(fast, settle::test::six_joint_limits(), start, "fast"),
               settle::InvalidData);
  // Acceleration: a 1 mrad step in the middle.
  rio::SetpointPlan step = p;
  step.q_rad[step.q_rad.size() / 2][0] += 1e-3;
  try {
    rio::check_setpoints(step, settle::test::six_joint_limits(), start, "step");
    ADD_FAILURE();
  } catch (const settle::InvalidData& e) {
    EXPECT_NE(std::string(e.what()).find("acceleration limit"), std::string::npos);
  }
  // Start pose.
  rio::JointArray away = start;
  away[1] += deg(0.5);
  EXPECT_THROW(rio::check_start_pose(p, away, deg(0.1), "move.csv"), settle::InvalidData);
  EXPECT_NO_THROW(rio::check_start_pose(p, away, deg(0.6), "move.csv"));
}

TEST(Jitter, StatisticsOfKnownSendTimes) {
  std::vector<double> t, scheduled;
  const double T = 0.002;
  for (int k = 0; k < 100; ++k) {
    scheduled.push_back(1.0 + k * T);
    t.push_back(scheduled.back() + (k == 50 ? 0.0007 : 0.0));
  }
  const rio::JitterStats j = rio::jitter_stats(t, scheduled, T);
  EXPECT_EQ(j.periods, 99u);
  EXPECT_NEAR(j.max_s, 0.0007, 1e-12);
  EXPECT_NEAR(j.p50_s, 0.0, 1e-12);
  EXPECT_NEAR(j.lateness_max_s, 0.0007, 1e-12);
  EXPECT_EQ(j.missed, 0u);
  t[60] += 0.005;  // later than a whole period
  EXPECT_EQ(rio::jitter_stats(t, scheduled, T).missed, 1u);
}

// Deadlines settle mid-way between the controller's feedback packets, whatever the start
// phase, and only for periods that are whole cycles.
TEST(PhaseLock, PullsTheDeadlinesToMidCycle) {
  const double cycle = 0.008, period = 0.032;
  const rio::PhaseLock lock(period, cycle);
  EXPECT_TRUE(lock.active());
  EXPECT_FALSE(rio::PhaseLock(0.030, cycle).active());
  const double arrival0 = 10.0003;
  EXPECT_NEAR(std::fmod(lock.first_deadline(10.05, arrival0) - arrival0, cycle), 0.004, 1e-9);
  rio::Pacer pacer(10.0 + 0.0001, period);  // starts 0.2 ms after an arrival: far off
  for (std::size_t k = 1; k < 400; ++k) {
    const double arrival = arrival0 + cycle * std::floor((pacer.deadline(k) - arrival0) / cycle);
    const double step = lock.correction(pacer.deadline(k), arrival);
    EXPECT_LE(std::abs(step), 50e-6 + 1e-15);
    pacer.shift(step);
  }
  const double phase = std::fmod(pacer.deadline(400) - arrival0, cycle);
  EXPECT_NEAR(phase, 0.004, 1e-5);
}

TEST(FeedbackLog, TableHasTheColumnsCalibrateReads) {
  rio::FeedbackLog log;
  for (int i = 0; i < 3; ++i) {
    rio::RobotState s;
    s.controller_time_s = 10.0 + 0.008 * i;
    s.unix_time_s = 1.7e9 + 0.008 * i;
    s.target_q_rad[0] = 0.1 * i;
    s.tool_acc = {1, 2, 3};
    log.on_feedback(s);
  }
  const settle::CsvTable t = rio::feedback_log_table(log.samples());
  for (const char* c : {"time_s", "q1_cmd", "q6_cmd", "q1_actual", "acc_x", "acc_z"})
    EXPECT_TRUE(t.has(c)) << c;
  EXPECT_DOUBLE_EQ(t.column("time_s")[2], 0.016);
  EXPECT_DOUBLE_EQ(t.column("q1_cmd")[1], 0.1);
  const settle::CsvTable back = settle::parse_csv(settle::format_csv(t.columns, t.data), "log");
  EXPECT_EQ(back.column("unix_time_s"), t.column("unix_time_s"));
  EXPECT_THROW(rio::feedback_log_table({}), settle::NoResult);
}

// The external accelerometer's clock is offset and jittered against the log's receive times;
// the alignment recovers the controller time of each sample.
TEST(FeedbackLog, AlignsAnExternalAccelerometerByTime) {
  const std::uint64_t seed = settle::test::seed();
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> jitter(0.0, 0.002);
  settle::CsvTable log;
  log.source = "log";
  log.columns = {"time_s", "unix_time_s"};
  for (int j = 1; j <= 6; ++j) log.columns.push_back("q" + std::to_string(j) + "_cmd");
  for (int j = 1; j <= 6; ++j) log.columns.push_back("q" + std::to_string(j) + "_actual");
  log.data.assign(log.columns.size(), {});
  const double u0 = 1.7e9 + 123.456;
  for (int i = 0; i < 500; ++i) {
    const double t = 0.008 * i;
    log.data[0].push_back(t);
    log.data[1].push_back(u0 + t + jitter(rng));  // received a little after it was sent
    for (std::size_t c = 2; c < log.columns.size(); ++c)
      log.data[c].push_back(c == 2 ? 0.5 * t : 0.0);
  }
  settle::CsvTable acc;
  acc.source = "acc";
  acc.columns = {"stamp", "ax", "ay", "az"};
  acc.data.assign(4, {});
  for (int i = 0; i < 4000; ++i) {
    const double t = 0.001 * i;            // controller time of the sample
    acc.data[0].push_back(u0 + t - 0.25);  // its clock runs 0.25 s behind
    acc.data[1].push_back(t);
    acc.data[2].push_back(0);
    acc.data[3].push_back(9.8);
  }
  rio::AccelAlignment a;
  a.time_column = "stamp";
  a.axes = {"ax", "ay", "az"};
  a.offset_s = 0.25;
  const settle::CsvTable out = rio::align_accelerometer(log, acc, a);
  ASSERT_GT(out.rows(), 3000u);
  double worst = 0;
  for (std::size_t r = 0; r < out.rows(); ++r) {
    worst = std::max(worst, std::abs(out.column("time_s")[r] - out.column("acc_x")[r]));
    EXPECT_NEAR(out.column("q1_cmd")[r], 0.5 * out.column("time_s")[r], 1e-9);
  }
  EXPECT_LT(worst, 0.0015) << "seed " << seed;  // the mean receive delay (1 ms) plus its scatter
  a.offset_s = 100.0;
  EXPECT_THROW(rio::align_accelerometer(log, acc, a), settle::InvalidData);
  // Values the clock fit and the interpolation could not keep finite are refused: an offset
  // that is not a number (--accel-offset-s nan aligned to NaN; fuzz_feedback_log), times beyond
  // ±1e12 s, joints beyond ±100 rad.
  for (double bad : {std::nan(""), 1e13}) {
    a.offset_s = bad;
    EXPECT_THROW(rio::align_accelerometer(log, acc, a), settle::InvalidArgument) << bad;
  }
  a.offset_s = 0.25;
  settle::CsvTable far = log;
  far.data[0].back() = 1e308;
  EXPECT_THROW(rio::align_accelerometer(far, acc, a), settle::InvalidData);
  far = log;
  far.data[7].back() = -1e3;
  try {
    rio::align_accelerometer(far, acc, a);
    ADD_FAILURE() << "a joint at -1000 rad was aligned";
  } catch (const settle::InvalidData& e) {
    EXPECT_NE(std::string(e.what()).find("q6_cmd: row 500 value -1000"), std::string::npos)
        << e.what();
  }
  a.time_column = "nope";
  EXPECT_THROW(rio::align_accelerometer(log, acc, a), settle::InvalidData);
}
