#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>

#include "settle/error.hpp"
#include "settle/trajectory.hpp"
#include "settle/trajectory_io.hpp"
#include "test_support.hpp"

using namespace settle;

namespace {

std::string error_of(const std::string& text) {
  try {
    parse_trajectory_csv(text, "in.csv");
  } catch (const InvalidData& e) {
    return e.what();
  }
  return "no error";
}

JointTrajectory six_joint_move(double rate) {
  const std::vector<double> from(6, 0.0), to{0.5, -0.2, 0.3, 0.0, 0.1, 1.0};
  return resample(plan_move(from, to, test::six_joint_limits()), rate);
}

}  // namespace

TEST(TrajectoryCsv, RoundTripsExactly) {
  JointTrajectory t = six_joint_move(200.0);
  t.joint_names = {"base", "shoulder", "elbow", "w1", "w2", "w3"};
  const JointTrajectory back = parse_trajectory_csv(trajectory_to_csv(t), "mem");
  EXPECT_EQ(back.joint_names, t.joint_names);
  EXPECT_EQ(back.time_s, t.time_s);
  EXPECT_EQ(back.positions_rad, t.positions_rad);  // shortest round-trip numbers
  // Non-uniform times, comments and blank lines are fine.
  const JointTrajectory nu =
      parse_trajectory_csv("# header next\ntime_s,a\n\n0,0\n0.1,0.5\n0.35,1\n", "mem");
  EXPECT_EQ(nu.samples(), 3u);
  EXPECT_FALSE(is_uniform(nu));
}

TEST(TrajectoryCsv, RejectsBadFilesNamingTheLine) {
  EXPECT_EQ(error_of("time_s,a\n0,0\n# note\n0.5,1\n0.5,2\n"),
            "in.csv line 5: time_s 0.5 does not come after 0.5 on the row before: time must "
            "increase strictly");
  EXPECT_EQ(error_of("time_s,a\n0,0\n-1,2\n"),
            "in.csv line 3: time_s -1 does not come after 0 on the row before: time must "
            "increase strictly");
  EXPECT_EQ(error_of("# c\nt,a\n0,0\n"),
            "in.csv line 2: the first column is 't'; a trajectory CSV starts with time_s, then "
            "one column per joint");
  EXPECT_EQ(error_of("time_s\n0\n"),
            "in.csv: only a time_s column; a trajectory CSV needs at least one joint column");
  EXPECT_EQ(error_of("time_s,a,a\n0,0,0\n"), "in.csv: joint column 'a' appears twice");
  EXPECT_EQ(error_of("time_s,a\n0,nan\n"),
            "in.csv line 2, column 'a': 'nan' is not a finite number");
  EXPECT_EQ(error_of("time_s,a\n0,x1\n"), "in.csv line 2, column 'a': 'x1' is not a number");
  EXPECT_EQ(error_of("time_s,a\n0\n"), "in.csv line 2: 1 fields, the header has 2");
  EXPECT_THROW(read_trajectory_csv("/nonexistent/t.csv"), IoError);
}

TEST(TrajectoryRos, JsonHasTheMessageFields) {
  JointTrajectory t = six_joint_move(250.0);
  for (double& x : t.time_s) x += 10.0;  // times are relative to the first sample
  const auto j = nlohmann::json::parse(trajectory_to_ros_json(t));
  EXPECT_EQ(j["joint_names"].get<std::vector<std::string>>(), t.joint_names);
  ASSERT_EQ(j["points"].size(), t.samples());
  const auto& p = j["points"][3];
  EXPECT_EQ(p["time_from_start"]["sec"], 0);
  EXPECT_EQ(p["time_from_start"]["nanosec"], 12000000);
  EXPECT_EQ(p["positions"][1].get<double>(), t.positions_rad[1][3]);
  EXPECT_EQ(p["velocities"][2].get<double>(), t.velocities_rad_s[2][3]);
  EXPECT_EQ(p["accelerations"][0].get<double>(), t.accelerations_rad_s2[0][3]);
  EXPECT_TRUE(p["effort"].empty());
  const auto& last = j["points"].back()["time_from_start"];
  const double d = t.end_time_s() - t.start_time_s();
  EXPECT_EQ(last["sec"], static_cast<long long>(d));
  EXPECT_NEAR(last["nanosec"].get<double>(), (d - std::floor(d)) * 1e9, 2.0);
  // Compact form: the same document.
  EXPECT_EQ(nlohmann::json::parse(trajectory_to_ros_json(t, -1)), j);
  // A time a hair below a whole second rounds into the next second, not to 1e9 ns.
  const JointTrajectory carry = make_trajectory({"a"}, {0.0, 0.9999999999}, {{0.0, 1.0}});
  const auto c = nlohmann::json::parse(trajectory_to_ros_json(carry));
  EXPECT_EQ(c["points"][1]["time_from_start"], (nlohmann::json{{"sec", 1}, {"nanosec", 0}}));
}

TEST(TrajectoryRos, YamlNumbersAreFloats) {
  const JointTrajectory t = make_trajectory({"a", "b"}, {0.0, 1.0}, {{1e-5, 3.0}, {0.0, -2.0}},
                                            {{0, 0}, {0, 0}}, {{0, 0}, {0, 0}});
  const std::string y = trajectory_to_ros_yaml(t);
  EXPECT_NE(y.find("joint_names: [\"a\", \"b\"]"), std::string::npos) << y;
  EXPECT_NE(y.find("  - positions: [1.0e-05, 0.0]"), std::string::npos) << y;
  EXPECT_NE(y.find("  - positions: [3.0, -2.0]"), std::string::npos) << y;
  EXPECT_NE(y.find("    time_from_start:\n      sec: 1\n      nanosec: 0\n"), std::string::npos);
}

TEST(TrajectoryWriters, RejectInvalidTrajectories) {
  JointTrajectory bad = six_joint_move(25.0);
  bad.velocities_rad_s.clear();  // not a valid trajectory any more
  EXPECT_THROW(trajectory_to_csv(bad), InvalidArgument);
  EXPECT_THROW(trajectory_to_ros_json(bad), InvalidArgument);
  EXPECT_THROW(trajectory_to_ros_yaml(bad), InvalidArgument);
  EXPECT_THROW(trajectory_to_servoj(bad), InvalidArgument);
}

// ROS messages carry UTF-8 names and int32 seconds: a joint name that is not UTF-8 and a time
// beyond 2^31 s are refused with a message (they aborted and overflowed before).
TEST(TrajectoryRos, RefusesNamesAndTimesTheMessageCannotHold) {
  const JointTrajectory ok = parse_trajectory_csv(
      "time_s,J\xc3\xa9"
      "1\n0,0\n1,1\n",
      "u.csv");
  EXPECT_NE(trajectory_to_ros_json(ok).find("J\xc3\xa9"
                                            "1"),
            std::string::npos);
  for (const char* name : {"J\xff", "J\xc3", "J\xc0\xaf", "J\xed\xa0\x80", "J\xf4\x90\x80\x80"}) {
    const JointTrajectory t =
        parse_trajectory_csv("time_s," + std::string(name) + "\n0,0\n1,1\n", "b.csv");
    EXPECT_THROW(trajectory_to_ros_json(t), InvalidArgument) << name;
    EXPECT_THROW(trajectory_to_ros_yaml(t), InvalidArgument) << name;
    EXPECT_NO_THROW(trajectory_to_csv(t));  // CSV takes any bytes
  }
  const JointTrajectory long_one = parse_trajectory_csv("time_s,J\n0,0\n1.1e89,1\n", "l.csv");
  EXPECT_THROW(trajectory_to_ros_json(long_one), InvalidArgument);
  EXPECT_THROW(trajectory_to_ros_yaml(long_one), InvalidArgument);
  const JointTrajectory edge = parse_trajectory_csv("time_s,J\n0,0\n2147483646.5,1\n", "e.csv");
  EXPECT_NE(trajectory_to_ros_yaml(edge).find("sec: 2147483646\n      nanosec: 500000000"),
            std::string::npos);
}

// Joint names are CSV column names: unique, no commas or line breaks (the CSV reader already
// refuses a repeated column; the planner's --joint-names did not).
TEST(TrajectoryWriters, RefuseNamesACsvCannotHold) {
  EXPECT_THROW(make_trajectory({"J1", "J1"}, {0.0, 1.0}, {{0.0, 1.0}, {0.0, 1.0}}),
               InvalidArgument);
  for (const char* name : {"a,b", "a\nb", "#a", " a", "a\t"}) {
    EXPECT_THROW(make_trajectory({name}, {0.0, 1.0}, {{0.0, 1.0}}), InvalidArgument) << name;
  }
  EXPECT_NO_THROW(make_trajectory({"a b", "J2"}, {0.0, 1.0}, {{0.0, 1.0}, {0.0, 1.0}}));
}

TEST(TrajectoryServoJ, CommandsInDegreesAtTheCommandRate) {
  const JointTrajectory t = six_joint_move(25.0);
  const std::string s = trajectory_to_servoj(t);
  EXPECT_EQ(static_cast<std::size_t>(std::count(s.begin(), s.end(), '\n')), t.samples());
  EXPECT_EQ(s.substr(0, s.find('\n')),
            "ServoJ(0.000000,0.000000,0.000000,0.000000,0.000000,0.000000,t=0.04)");
  const std::string last = s.substr(s.rfind('\n', s.size() - 2) + 1);
  EXPECT_EQ(last, "ServoJ(28.647890,-11.459156,17.188734,0.000000,5.729578,57.295780,t=0.04)\n");
  EXPECT_THROW(trajectory_to_servoj(six_joint_move(1000.0)), InvalidArgument);  // t < 0.02 s
  JointTrajectory five = t;
  five.joint_names.pop_back();
  five.positions_rad.pop_back();
  five.velocities_rad_s.pop_back();
  five.accelerations_rad_s2.pop_back();
  EXPECT_THROW(trajectory_to_servoj(five), InvalidArgument);
  JointTrajectory uneven = t;
  uneven.time_s[2] += 0.001;
  EXPECT_THROW(trajectory_to_servoj(uneven), InvalidArgument);
  EXPECT_THROW(trajectory_to_servoj(resample(t, std::vector<double>{0.0})), InvalidArgument);
}
