// settle::robot: descriptions, kinematics, mass matrix and modal analysis, checked against an
// independent implementation of the CR16 chain written straight from the CR16 URDF (URDF joint
// origins, masses, centres of mass and inertias), against the paper's measured rig mode, and
// against the robot's own equilibrium conditions.

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <random>
#include <thread>

#include "settle/error.hpp"
#include "settle/io.hpp"
#include "settle/robot.hpp"
#include "test_support.hpp"

using namespace settle;

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

using settle::test::deg;

// ---- An independent CR16 chain (the URDF), Eigen only ----------------------------------------

struct UrdfLink {
  Eigen::Vector3d xyz, rpy;
  double mass;
  Eigen::Vector3d com, inertia;
};

const std::array<UrdfLink, 6>& cr16_links() {
  const double h = std::numbers::pi / 2;
  static const std::array<UrdfLink, 6> links{{
      {{0, 0, 0.1765},
       {0, 0, 0},
       4.1649,
       {-1.66e-6, -0.010819, 0.0028389},
       {0.020714, 0.018824, 0.014575}},
      {{0, 0, 0}, {h, h, 0}, 10.222, {-0.20512, 0, 0.19538}, {0.031498, 0.06945, 0.062387}},
      {{-0.512, 0, 0},
       {0, 0, 0},
       3.75359,
       {-0.170201, 0, 0.061173},
       {0.0060381, 0.0119444, 0.0107482}},
      {{-0.363, 0, 0.191},
       {0, 0, -h},
       1.16884,
       {0, 0.0079873, -0.0058907},
       {0.0029261, 0.0015005, 0.0027327}},
      {{0, -0.125, 0},
       {h, 0, 0},
       1.22303,
       {0, -0.0145468, -0.0045489},
       {0.0033790, 0.0014926, 0.0032330}},
      {{0, 0.1084, 0}, {-h, 0, 0}, 0.20544, {0, 0, -0.0205298}, {1.1012e-4, 1.1066e-4, 2.0518e-4}},
  }};
  return links;
}

// URDF rpy: fixed-axis roll about x, then pitch about y, then yaw about z.
Eigen::Matrix3d rpy_matrix(const Eigen::Vector3d& rpy) {
  using Eigen::AngleAxisd;
  return (AngleAxisd(rpy.z(), Eigen::Vector3d::UnitZ()) *
          AngleAxisd(rpy.y(), Eigen::Vector3d::UnitY()) *
          AngleAxisd(rpy.x(), Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

struct Frames {
  std::array<Eigen::Matrix3d, 6> R;
  std::array<Eigen::Vector3d, 6> p;
};

Frames chain(const std::vector<double>& q) {
  Frames f;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < 6; ++i) {
    const UrdfLink& l = cr16_links()[i];
    p += R * l.xyz;
    R = R * rpy_matrix(l.rpy) *
        Eigen::AngleAxisd(q[i], Eigen::Vector3d::UnitZ()).toRotationMatrix();
    f.R[i] = R;
    f.p[i] = p;
  }
  return f;
}

struct Body {
  std::size_t link;
  double mass;
  Eigen::Vector3d com_world;
  Eigen::Matrix3d inertia_world;
};

std::vector<Body> bodies(const std::vector<double>& q, double scale, const Payload& payload) {
  const Frames f = chain(q);
  std::vector<Body> out;
  for (std::size_t i = 0; i < 6; ++i) {
    const UrdfLink& l = cr16_links()[i];
    out.push_back({i, scale * l.mass, f.p[i] + f.R[i] * l.com,
                   f.R[i] * (scale * l.inertia).asDiagonal() * f.R[i].transpose()});
  }
  const Eigen::Vector3d pc(payload.com_m.data());
  const Eigen::Vector3d pi(payload.inertia_kgm2.data());
  out.push_back(
      {5, payload.mass_kg, f.p[5] + f.R[5] * pc, f.R[5] * pi.asDiagonal() * f.R[5].transpose()});
  return out;
}

// M = Σ Jvᵀ m Jv + Jωᵀ I Jω over the bodies: the kinetic energy definition, not CRB.
Eigen::MatrixXd independent_mass_matrix(const std::vector<double>& q, double scale,
                                        const Payload& payload) {
  const Frames f = chain(q);
  Eigen::MatrixXd M = Eigen::MatrixXd::Zero(6, 6);
  for (const Body& b : bodies(q, scale, payload)) {
    Eigen::MatrixXd Jv = Eigen::MatrixXd::Zero(3, 6), Jw = Eigen::MatrixXd::Zero(3, 6);
    for (std::size_t j = 0; j <= b.link; ++j) {
      const Eigen::Vector3d z = f.R[j].col(2);
      Jv.col(static_cast<Eigen::Index>(j)) = z.cross(b.com_world - f.p[j]);
      Jw.col(static_cast<Eigen::Index>(j)) = z;
    }
    M += b.mass * Jv.transpose() * Jv + Jw.transpose() * b.inertia_world * Jw;
  }
  return M;
}

double independent_potential(const std::vector<double>& q, double scale, const Payload& payload) {
  double u = 0.0;
  for (const Body& b : bodies(q, scale, payload)) u += b.mass * kStandardGravity * b.com_world.z();
  return u;
}

std::vector<double> random_pose(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> any(-std::numbers::pi, std::numbers::pi);
  std::uniform_real_distribution<double> elbow(-150 * kDeg, 150 * kDeg);
  return {any(rng), any(rng), elbow(rng), any(rng), any(rng), any(rng)};
}

Payload random_payload(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> mass(0.5, 16), off(-0.05, 0.1), inertia(0.001, 0.05);
  return {mass(rng), {off(rng), off(rng), off(rng)}, {inertia(rng), inertia(rng), inertia(rng)}};
}

}  // namespace

// ---- stiffness law --------------------------------------------------------------------------

TEST(JointStiffness, PiecewiseLawIsTheCatalogCurve) {
  // Harmonic-drive size 32 (Harmonic Drive LLC CSF/CSG catalog, torsional stiffness): T1 29 Nm,
  // K1 6.7e4; T2 108 Nm, K2 1.1e5; K3 1.2e5.
  const JointStiffness s{StiffnessLaw::piecewise, {6.7e4, 1.1e5, 1.2e5}, {29, 108}};
  s.validate("size 32");
  const double phi1 = 29 / 6.7e4, phi2 = phi1 + 79 / 1.1e5;
  EXPECT_NEAR(s.torque_nm(phi1), 29, 1e-12);
  EXPECT_NEAR(s.torque_nm(phi2), 108, 1e-12);
  EXPECT_NEAR(s.torque_nm(phi2 + 1e-3), 108 + 120, 1e-9);
  EXPECT_NEAR(s.torque_nm(-phi2 - 1e-3), -228, 1e-9);
  EXPECT_EQ(s.tangent_nm_per_rad(0.5 * phi1), 6.7e4);
  EXPECT_EQ(s.tangent_nm_per_rad(-0.5 * (phi1 + phi2)), 1.1e5);
  EXPECT_EQ(s.tangent_nm_per_rad(2 * phi2), 1.2e5);
  EXPECT_EQ(s.max_stiffness_nm_per_rad(), 1.2e5);
}

TEST(JointStiffness, EnergyAndInverseAreConsistentWithTheTorque) {
  std::mt19937_64 rng(test::seed());
  std::uniform_real_distribution<double> k(1e3, 2e5), t(1, 200), x(-5e-3, 5e-3);
  for (int trial = 0; trial < 50; ++trial) {
    std::array<double, 3> ks{k(rng), k(rng), k(rng)};
    std::array<double, 2> ts{t(rng), t(rng)};
    if (ts[0] > ts[1]) std::swap(ts[0], ts[1]);
    const JointStiffness s{StiffnessLaw::piecewise, ks, ts};
    const double phi = x(rng);
    // Energy is the integral of the torque (Simpson, 2000 panels; the law is piecewise linear
    // so the error is at the kinks only).
    const int n = 2000;
    double integral = 0.0;
    for (int i = 0; i < n; ++i) {
      const double a = phi * i / n, b = phi * (i + 1) / n;
      integral += (b - a) / 6 * (s.torque_nm(a) + 4 * s.torque_nm(0.5 * (a + b)) + s.torque_nm(b));
    }
    EXPECT_NEAR(s.energy_j(phi), integral, 1e-6 * std::abs(integral) + 1e-12);
    EXPECT_NEAR(s.deflection_rad(s.torque_nm(phi)), phi, 1e-15);
    // Tangent = derivative away from the kinks.
    const double h = 1e-9;
    const double slope = (s.torque_nm(phi + h) - s.torque_nm(phi - h)) / (2 * h);
    EXPECT_NEAR(slope, s.tangent_nm_per_rad(phi), 1e-3 * slope + 1);
  }
}

TEST(JointStiffness, RejectsBadLaws) {
  EXPECT_THROW((JointStiffness{StiffnessLaw::linear, {0, 1, 1}, {0, 0}}.validate("j")),
               InvalidData);
  EXPECT_THROW((JointStiffness{StiffnessLaw::piecewise, {1, 1, 1}, {5, 2}}.validate("j")),
               InvalidData);
  EXPECT_THROW((JointStiffness{StiffnessLaw::piecewise, {1, NAN, 1}, {1, 2}}.validate("j")),
               InvalidData);
}

// ---- descriptions ---------------------------------------------------------------------------

TEST(RobotDescription, ShippedRobotsLoad) {
  const auto names = robot_names();
  EXPECT_NE(std::find(names.begin(), names.end(), "cr16"), names.end());
  EXPECT_NE(std::find(names.begin(), names.end(), "rig"), names.end());
  const Robot cr16 = load_robot("cr16", 16);
  EXPECT_EQ(cr16.motor_count(), 6u);
  EXPECT_EQ(cr16.dof(), 6u);
  EXPECT_NEAR(cr16.limits()[2].upper_rad, 160 * kDeg, 1e-12);
  EXPECT_NEAR(cr16.limits()[0].max_speed_rad_s, 120 * kDeg, 1e-12);
  // The control case: cr16 with every joint linear at its catalog K₃.
  const RobotDescription linear = read_robot_description("cr16-linear");
  const RobotDescription nominal = read_robot_description("cr16");
  ASSERT_EQ(linear.joints.size(), nominal.joints.size());
  for (std::size_t j = 0; j < linear.joints.size(); ++j) {
    EXPECT_EQ(linear.joints[j].stiffness.law, StiffnessLaw::linear);
    EXPECT_EQ(linear.joints[j].stiffness.stiffness_nm_per_rad[0],
              nominal.joints[j].stiffness.stiffness_nm_per_rad[2]);
  }
  EXPECT_EQ(linear.mass_scale, nominal.mass_scale);
  const Robot rig = load_robot("rig", 0);
  EXPECT_EQ(rig.motor_count(), 1u);
  EXPECT_GE(rig.dof(), 6u);  // a lumped ruler with higher bending modes
}

TEST(RobotDescription, BadInputIsRejectedWithClearMessages) {
  try {
    (void)read_robot_description("cr17");
    FAIL() << "no error";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("unknown robot 'cr17'"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("cr16, cr16-linear, rig"), std::string::npos);
  }
  EXPECT_THROW((void)read_robot_description("/nonexistent/robot.json"), IoError);
  try {
    (void)load_robot("cr16", 16.5);
    FAIL() << "no error";
  } catch (const InvalidArgument& e) {
    EXPECT_EQ(std::string(e.what()), "payload 16.5 kg of robot 'cr16' must be in [0, 16] kg");
  }
  EXPECT_THROW((void)load_robot("cr16", -1), InvalidArgument);
  EXPECT_THROW((void)load_robot("cr16", NAN), InvalidArgument);
  EXPECT_THROW((void)load_robot("rig", 1.0), InvalidArgument);  // the rig takes 0.2 kg at most
  RobotDescription d = read_robot_description("cr16");
  EXPECT_THROW(Robot(d, Payload{1, {0, 0, 0}, {-1, 0, 0}}), InvalidArgument);

  const Robot r = load_robot("cr16", 0);
  try {
    r.check_pose(deg({0, 0, 170, 0, 0, 0}), "pose");
    FAIL() << "no error";
  } catch (const InvalidArgument& e) {
    EXPECT_EQ(std::string(e.what()), "pose: J3 = 170 deg is outside its limits [-160, 160] deg");
  }
  EXPECT_THROW((void)r.modes(deg({0, 0, 0})), InvalidArgument);
  EXPECT_THROW((void)r.modes(deg({0, 0, 0, 0, 0, 400})), InvalidArgument);
  EXPECT_THROW((void)r.flange_pose(deg({0, 0, NAN, 0, 0, 0})), InvalidArgument);
  EXPECT_THROW((void)r.mass_matrix(std::vector<double>(5, 0.0)), InvalidArgument);
}

// A description with a mistyped optional key, a deep nesting or an absurd value is bad input
// data with a message naming the file and the key, never an abort or a stack overflow.
TEST(RobotDescription, MistypedDeepAndAbsurdDescriptionsAreInvalidData) {
  const std::string good = read_text_file(data_dir() / "robots" / "rig.json");
  const std::filesystem::path where = data_dir() / "robots" / "rig.json";
  auto message = [&](const std::string& text) {
    try {
      (void)parse_robot_description(text, where);
    } catch (const InvalidData& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  auto replaced = [&](const std::string& from, const std::string& to) {
    std::string t = good;
    const auto at = t.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return at == std::string::npos ? t : t.replace(at, from.size(), to);
  };
  EXPECT_EQ(parse_robot_description(good, where).name, "rig");
  const std::string title = good.substr(0, good.find("\"title\"")) + "\"title\": 5, " +
                            good.substr(good.find("\"mjcf\""));
  EXPECT_NE(message(title).find("'title' must be a string, got 5"), std::string::npos);
  const std::string notes = good.substr(0, good.find("\"notes\"")) + "\"notes\": [1]}";
  EXPECT_NE(message(notes).find("'notes' must be a string, got [1]"), std::string::npos);
  EXPECT_NE(message(std::string(200000, '[') + std::string(200000, ']')).find("nested deeper"),
            std::string::npos);
  EXPECT_NE(message("{\"name\": " + std::string(200000, '[')).find("nested deeper"),
            std::string::npos);
  EXPECT_NE(message("[1, 2]").find("a robot description is a JSON object"), std::string::npos);
  EXPECT_NE(message(good.substr(0, good.size() / 2)).find("not valid JSON: line "),
            std::string::npos);
  const std::string beta = "\"damping_beta_s\": 0.0009959713518352745";
  EXPECT_NE(message(replaced(beta, "\"damping_beta_s\": 1e308"))
                .find("'damping_beta_s' 1e+308 s must be in [0, 1] s"),
            std::string::npos);
  EXPECT_NE(message(replaced("\"mass_scale\": 1.0", "\"mass_scale\": 1e-9")).find("mass_scale"),
            std::string::npos);
  EXPECT_NE(message(replaced("\"max_kg\": 0.2", "\"max_kg\": 1e9")).find("max_kg"),
            std::string::npos);
  EXPECT_NE(message(replaced("\"max_speed_deg_s\": 360", "\"max_speed_deg_s\": 1e300"))
                .find("max_speed_deg_s"),
            std::string::npos);
  EXPECT_NE(message(replaced("\"stiffness_nm_per_rad\": 7.03811690541856",
                             "\"stiffness_nm_per_rad\": 1e300"))
                .find("must be in (0, 1e12]"),
            std::string::npos);
  // A long value in a message is cut short, and invalid UTF-8 in it replaced.
  const std::string long_name =
      replaced("\"name\": \"rig\"", "\"name\": [" + std::string(5000, '7') + "]");
  EXPECT_LT(message(long_name).size(), where.string().size() + 260);
}

TEST(RobotDescription, InconsistentDescriptionsAreInvalidData) {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("settle_robot_test_" + std::to_string(test::seed()));
  std::filesystem::create_directories(dir);
  const auto src = data_dir() / "robots";
  std::filesystem::copy_file(src / "cr16.xml", dir / "cr16.xml",
                             std::filesystem::copy_options::overwrite_existing);
  std::ifstream in(src / "cr16.json");
  const std::string good((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  auto write = [&](const std::string& name, const std::string& text) {
    std::ofstream(dir / name) << text;
    return (dir / name).string();
  };
  auto replaced = [&](const std::string& from, const std::string& to) {
    std::string t = good;
    const auto at = t.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    return t.replace(at, from.size(), to);
  };
  // The copy itself is fine and found by path.
  EXPECT_EQ(read_robot_description(write("ok.json", good)).name, "cr16");
  EXPECT_THROW((void)read_robot_description(write("a.json", "{ not json")), InvalidData);
  EXPECT_THROW((void)read_robot_description(write("b.json", replaced("\"tcp_site\"", "\"tcp\""))),
               InvalidData);
  EXPECT_THROW((void)read_robot_description(
                   write("c.json", replaced("\"mass_scale\": 1.6", "\"mass_scale\": -1"))),
               InvalidData);
  EXPECT_THROW((void)read_robot_description(write("d.json", replaced("[29, 108]", "[108, 29]"))),
               InvalidData);
  // Parsed, but inconsistent with the MJCF.
  const auto e = read_robot_description(
      write("e.json", replaced("{\"joint\": \"joint6\"", "{\"joint\": \"joint7\"")));
  EXPECT_THROW(Robot(e, Payload{}), InvalidData);
  const auto f = read_robot_description(
      write("f.json", replaced("\"tcp_site\": \"flange\"", "\"tcp_site\": \"nose\"")));
  EXPECT_THROW(Robot(f, Payload{}), InvalidData);
  const auto g = read_robot_description(
      write("g.json", replaced("\"mjcf\": \"cr16.xml\"", "\"mjcf\": \"missing.xml\"")));
  EXPECT_THROW(Robot(g, Payload{}), InvalidData);
  std::filesystem::remove_all(dir);
}

TEST(RobotDescription, DataDirectoryCanBeOverridden) {
  const auto dir = std::filesystem::temp_directory_path() / "settle_data_dir_test";
  std::filesystem::create_directories(dir / "robots");
  std::filesystem::copy_file(data_dir() / "robots" / "rig.json", dir / "robots" / "ruler.json",
                             std::filesystem::copy_options::overwrite_existing);
  std::filesystem::copy_file(data_dir() / "robots" / "rig.xml", dir / "robots" / "rig.xml",
                             std::filesystem::copy_options::overwrite_existing);
  ::setenv("SETTLE_DATA_DIR", dir.c_str(), 1);
  const auto names = robot_names();
  const bool loads = load_robot("ruler", 0).motor_count() == 1;
  ::unsetenv("SETTLE_DATA_DIR");
  std::filesystem::remove_all(dir);
  EXPECT_EQ(names, std::vector<std::string>{"ruler"});
  EXPECT_TRUE(loads);
}

// ---- kinematics and mass matrix against the independent chain -------------------------------

TEST(RobotKinematics, FlangePoseMatchesTheUrdfChain) {
  const Robot r = load_robot("cr16", 0);
  // At the zero pose the arm points straight up: flange at (0, -0.2994, 1.1765) m, z along +z
  // (joint origins summed by hand from the URDF: 0.1765 + 0.512 + 0.363 + 0.125 in z;
  // -0.191 - 0.1084 in y).
  const Pose zero = r.flange_pose(std::vector<double>(6, 0.0));
  EXPECT_NEAR(zero.position_m[0], 0.0, 1e-12);
  EXPECT_NEAR(zero.position_m[1], -0.2994, 1e-12);
  EXPECT_NEAR(zero.position_m[2], 1.1765, 1e-12);
  std::mt19937_64 rng(test::seed());
  for (int trial = 0; trial < 20; ++trial) {
    std::vector<double> q = random_pose(rng);
    const Pose p = r.flange_pose(q);
    const Frames f = chain(q);
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(p.position_m[i], f.p[5][i], 1e-12);
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) EXPECT_NEAR(p.rotation[3 * i + j], f.R[5](i, j), 1e-12);
    }
  }
}

TEST(RobotKinematics, MassMatrixMatchesAnIndependentComputation) {
  std::mt19937_64 rng(test::seed());
  const RobotDescription d = read_robot_description("cr16");
  for (int trial = 0; trial < 10; ++trial) {
    const Payload payload = trial == 0 ? Payload{} : random_payload(rng);
    const Robot r(d, payload);
    const std::vector<double> q = random_pose(rng);
    const Eigen::MatrixXd M = r.mass_matrix(q);
    const Eigen::MatrixXd ref = independent_mass_matrix(q, d.mass_scale, payload);
    EXPECT_LT((M - ref).cwiseAbs().maxCoeff(), 1e-6) << "trial " << trial << "\n"
                                                     << M << "\n\n"
                                                     << ref;
    EXPECT_LT((M - ref).norm() / ref.norm(), 1e-9);
    // Gravity: g = ∂U/∂q of the independent potential.
    const Eigen::VectorXd g = r.gravity_torque(q);
    for (std::size_t j = 0; j < 6; ++j) {
      std::vector<double> qp = q, qm = q;
      qp[j] += 1e-6;
      qm[j] -= 1e-6;
      const double dU = (independent_potential(qp, d.mass_scale, payload) -
                         independent_potential(qm, d.mass_scale, payload)) /
                        2e-6;
      EXPECT_NEAR(g[static_cast<Eigen::Index>(j)], dU, 1e-6 * (1 + std::abs(dU)));
    }
    EXPECT_NEAR(r.gravity_energy_j(q) - r.gravity_energy_j(std::vector<double>(6, 0.0)),
                independent_potential(q, d.mass_scale, payload) -
                    independent_potential(std::vector<double>(6, 0.0), d.mass_scale, payload),
                1e-9);
  }
}

TEST(RobotKinematics, GravityStiffnessIsTheDerivativeOfGravity) {
  const Robot r = load_robot("cr16", 12);
  const std::vector<double> q = deg({10, -40, 70, 20, 60, 30});
  const Eigen::MatrixXd G = r.gravity_stiffness(q);
  EXPECT_LT((G - G.transpose()).norm(), 1e-12);
  // A different step and a one-sided formula: an independent estimate of the same derivative.
  for (std::size_t j = 0; j < 6; ++j) {
    std::vector<double> qp = q;
    qp[j] += 1e-5;
    const Eigen::VectorXd col = (r.gravity_torque(qp) - r.gravity_torque(q)) / 1e-5;
    EXPECT_LT((col - G.col(static_cast<Eigen::Index>(j))).norm(), 1e-3 * (1 + G.norm()));
  }
}

TEST(RobotKinematics, QueriesDoNotDependOnEarlierQueriesOrOtherThreads) {
  // Queries reuse MuJoCo workspaces (reset before each use): a query after others, on a copy
  // and from several threads at once gives what it gives on a fresh robot, bit for bit.
  const std::vector<double> q = deg({10, -40, 70, 20, 60, 30});
  const Robot fresh = load_robot("cr16", 12);
  const Eigen::VectorXd g = fresh.gravity_torque(fresh.rigid_configuration(q));
  const ModalAnalysis modal = fresh.modes(q);
  const Robot r = load_robot("cr16", 12);
  const auto n = static_cast<Eigen::Index>(r.dof());
  // Inverse dynamics leaves speeds and accelerations in its workspace.
  (void)r.inverse_dynamics(Eigen::MatrixXd::Constant(n, 3, 0.3),
                           Eigen::MatrixXd::Constant(n, 3, 2.0),
                           Eigen::MatrixXd::Constant(n, 3, -5.0));
  (void)r.modes(deg({0, 30, 30, 0, 0, 0}));
  EXPECT_EQ(r.gravity_torque(r.rigid_configuration(q)), g);
  EXPECT_EQ(r.modes(q), modal);
  const Robot copy = r;
  std::vector<ModalAnalysis> results(4);
  std::vector<std::thread> threads;
  for (std::size_t t = 0; t < results.size(); ++t) {
    threads.emplace_back([&, t] {
      const Robot& which = t % 2 == 0 ? r : copy;
      (void)which.inverse_dynamics(Eigen::MatrixXd::Constant(n, 2, 0.1 * static_cast<double>(t)),
                                   Eigen::MatrixXd::Constant(n, 2, 1.0),
                                   Eigen::MatrixXd::Constant(n, 2, 1.0));
      results[t] = which.modes(q);
    });
  }
  for (std::thread& t : threads) t.join();
  for (const ModalAnalysis& m : results) EXPECT_EQ(m, modal);
}

// ---- equilibrium and modes ------------------------------------------------------------------

TEST(RobotModes, NoEquilibriumIsAStatusInTheTryForms) {
  // Joint 2 ten thousand times softer: gravity outweighs its spring, there is no rest.
  RobotDescription d = read_robot_description("cr16");
  for (double& k : d.joints[1].stiffness.stiffness_nm_per_rad) k *= 1e-4;
  const Robot r(d, default_payload(d, 16));
  const std::vector<double> q = deg({0, 60, 0, 0, 0, 0});
  const Outcome<ModalAnalysis> none = r.try_modes(q);
  ASSERT_FALSE(none.ok());
  EXPECT_NE(none.message.find("no static equilibrium"), std::string::npos) << none.message;
  EXPECT_FALSE(r.try_equilibrium(q).ok());
  EXPECT_THROW((void)r.modes(q), NoResult);
  EXPECT_THROW((void)r.try_modes(deg({0, 0, 0})), InvalidArgument);  // bad input still throws
  const Robot ok = load_robot("cr16", 16);
  const Outcome<ModalAnalysis> some = ok.try_modes(q);
  ASSERT_TRUE(some.ok()) << some.message;
  EXPECT_EQ(*some.value, ok.modes(q));
}

TEST(RobotModes, EquilibriumBalancesGravity) {
  const Robot r = load_robot("cr16", 16);
  const StaticState s = r.equilibrium(deg({0, -90, 0, 0, 90, 0}));  // arm horizontal
  const Eigen::VectorXd g = r.gravity_torque(s.link_rad);
  for (std::size_t i = 0; i < 6; ++i) {
    EXPECT_NEAR(s.torque_nm[i], g[static_cast<Eigen::Index>(i)], 1e-9);
    EXPECT_NEAR(s.pose_rad[i] - s.link_rad[i], s.deflection_rad[i], 1e-15);
  }
  // The horizontal arm with 16 kg loads J2 beyond T2 = 108 Nm: the stiffest segment.
  EXPECT_GT(std::abs(s.torque_nm[1]), 108);
  EXPECT_EQ(s.tangent_nm_per_rad[1], 1.2e5);
  // Unloaded and upright, J2 carries little: the soft first segment.
  const StaticState up = load_robot("cr16", 0).equilibrium(deg({0, 0, 0, 0, 0, 0}));
  EXPECT_EQ(up.tangent_nm_per_rad[1], 6.7e4);
}

TEST(RobotModes, Cr16FirstModeLiesInThePapersBand) {
  // The paper (Table 3) measured 44–82 rad/s (7–13 Hz) with 16 kg; without payload the arm is
  // much lighter, so clearly higher; the frequency varies with the pose.
  const std::vector<std::vector<double>> poses = {
      deg({0, 0, 90, 0, 90, 0}),    deg({0, -30, 60, -30, 90, 0}), deg({0, -90, 0, 0, 90, 0}),
      deg({0, -45, 90, 45, 90, 0}), deg({0, 30, -60, 0, -90, 0}),  deg({0, -60, 120, 0, 60, 0})};
  const Robot loaded = load_robot("cr16", 16);
  const Robot empty = load_robot("cr16", 0);
  double lo = 1e9, hi = 0;
  for (const auto& pose : poses) {
    const ModalAnalysis a = loaded.modes(pose);
    const ModalAnalysis b = empty.modes(pose);
    const double w = a.modes[0].omega_rad_s();
    EXPECT_GE(w, 44.0);
    EXPECT_LE(w, 82.0);
    EXPECT_GT(b.modes[0].omega_rad_s(), 1.3 * w);
    lo = std::min(lo, w);
    hi = std::max(hi, w);
    for (std::size_t k = 1; k < a.modes.size(); ++k) {
      EXPECT_GE(a.modes[k].frequency_hz, a.modes[k - 1].frequency_hz);
    }
    double norm = 0;
    for (double c : a.modes[0].tcp_direction) norm += c * c;
    EXPECT_NEAR(norm, 1.0, 1e-12);
  }
  EXPECT_GT(hi / lo, 1.1);
}

TEST(RobotModes, DampingIsAboutOnePercentOnTheFirstMode) {
  // damping_beta_s was chosen as 2 · 0.01 / ω₁ at the home pose with 16 kg, ω₁ of the springs
  // alone (without the drives' hysteresis slope, which raises ω₁ and lowers ζ = β K_t / 2ω).
  const RobotDescription d = without_drive_effects(read_robot_description("cr16"));
  const Robot r(d, default_payload(d, 16));
  const ModalAnalysis a = r.modes(r.description().home_rad);
  EXPECT_NEAR(a.modes[0].damping_ratio, 0.01, 0.0002);
  // Stiffness-proportional: the higher modes are more damped.
  EXPECT_GT(a.modes[1].damping_ratio, a.modes[0].damping_ratio);
}

TEST(RobotModes, ModalDampingMatchesTheStateSpaceEigenvalues) {
  // An independent path: eigenvalues λ of ẋ = [0 I; −M⁻¹K −M⁻¹D] x give ω = |λ| and
  // ζ = −Re λ / |λ| exactly; the modal projection φᵀDφ/2ω is its first-order approximation.
  const Robot r = load_robot("cr16", 16);
  const std::vector<double> pose = deg({0, -30, 60, -30, 90, 0});
  const ModalAnalysis a = r.modes(pose);
  const Eigen::MatrixXd M = r.mass_matrix(a.rest.link_rad);
  const Eigen::MatrixXd K = r.effective_stiffness(a.rest);
  const Eigen::MatrixXd D = r.damping_matrix(a.rest);
  Eigen::MatrixXd A = Eigen::MatrixXd::Zero(12, 12);
  A.topRightCorner(6, 6).setIdentity();
  A.bottomLeftCorner(6, 6) = -M.ldlt().solve(K);
  A.bottomRightCorner(6, 6) = -M.ldlt().solve(D);
  const Eigen::VectorXcd lambda = Eigen::EigenSolver<Eigen::MatrixXd>(A).eigenvalues();
  for (std::size_t k = 0; k < 3; ++k) {
    const double w = a.modes[k].omega_rad_s();
    std::complex<double> best = lambda[0];
    for (const auto& l : lambda) {
      if (l.imag() > 0 && std::abs(std::abs(l) - w) < std::abs(std::abs(best) - w)) best = l;
    }
    EXPECT_NEAR(std::abs(best), w, 1e-3 * w) << "mode " << k;
    EXPECT_NEAR(-best.real() / std::abs(best), a.modes[k].damping_ratio,
                0.05 * a.modes[k].damping_ratio)
        << "mode " << k;
  }
}

TEST(RobotModes, DriveHysteresisAddsItsSmallAmplitudeSlope) {
  // effective_stiffness() = the springs' tangents + each hysteretic drive's σ + gravity: the
  // same rest state with and without the drive effects differs by diag(σ) exactly, and the
  // modes move up accordingly.
  const RobotDescription full = read_robot_description("cr16");
  const RobotDescription bare = without_drive_effects(full);
  const Robot a(full, default_payload(full, 8)), b(bare, default_payload(bare, 8));
  const std::vector<double> pose = deg({10, 20, 60, -20, 70, 5});
  const StaticState rest = a.equilibrium(pose);
  const Eigen::MatrixXd diff = a.effective_stiffness(rest) - b.effective_stiffness(rest);
  for (Eigen::Index i = 0; i < 6; ++i) {
    for (Eigen::Index j = 0; j < 6; ++j) {
      const auto& e = full.joints[static_cast<std::size_t>(i)].drive;
      const double want = i == j && e.hysteresis_nm > 0 ? e.hysteresis_stiffness_nm_per_rad : 0.0;
      EXPECT_NEAR(diff(i, j), want, 1e-9 * a.effective_stiffness(rest).norm()) << i << "," << j;
    }
  }
  ASSERT_GT(full.joints[1].drive.hysteresis_stiffness_nm_per_rad, 0);
  EXPECT_GT(a.modes(pose).modes[0].frequency_hz, b.modes(pose).modes[0].frequency_hz * 1.01);
}

TEST(RobotModes, RigReproducesThePapersMeasuredMode) {
  // The paper's rig: ω_n = 17.872 rad/s, ζ = 0.0089 (rad/s, not Hz: the paper's eq. 33 holds only
  // for that).
  const Robot rig = load_robot("rig", 0);
  const ModalAnalysis a = rig.modes(std::vector<double>{0.0});
  EXPECT_NEAR(a.modes[0].omega_rad_s(), 17.872, 0.005 * 17.872);
  EXPECT_NEAR(a.modes[0].damping_ratio, 0.0089, 0.0089 * 0.01);
  // Higher bending modes: a cantilever's second mode is 6.27 × the first (Euler–Bernoulli,
  // (4.694/1.875)²), a little more with the tip sensor's mass.
  const double ratio = a.modes[1].omega_rad_s() / a.modes[0].omega_rad_s();
  EXPECT_GT(ratio, 6.0);
  EXPECT_LT(ratio, 7.0);
  // The tip swings sideways (the ruler lies along x at pose 0, bending about z).
  EXPECT_NEAR(a.modes[0].tcp_direction[1], 1.0, 1e-9);
  // A tip payload lowers the frequency.
  EXPECT_LT(load_robot("rig", 0.1).modes(std::vector<double>{0.0}).modes[0].omega_rad_s(),
            0.8 * 17.872);
}

TEST(RobotModes, PayloadMassEntersTheModel) {
  // The payload adds exactly its mass and moment to the flange: for J6 (axis along the flange
  // normal) the inertia grows by I_zz + m (x² + y²) of the payload.
  const RobotDescription d = read_robot_description("cr16");
  const std::vector<double> q = deg({0, 0, 90, 0, 90, 0});
  const Payload p{8, {0.03, -0.02, 0.1}, {0.01, 0.02, 0.03}};
  const double m0 = Robot(d, Payload{}).mass_matrix(q)(5, 5);
  const double m1 = Robot(d, p).mass_matrix(q)(5, 5);
  EXPECT_NEAR(m1 - m0, 0.03 + 8 * (0.03 * 0.03 + 0.02 * 0.02), 1e-12);
  EXPECT_EQ(default_payload(d, 16).mass_kg, 16);
  EXPECT_EQ(Payload{}.to_string(), "Payload{0, {0, 0, 0}, {0, 0, 0}}");
  EXPECT_EQ((JointLimit{-1, 1, 2}.to_string()), "JointLimit{-1, 1, 2}");
  EXPECT_EQ((ElasticMode{2, 0.01, {0, 1, 0}, {1, 0.5}}.to_string()),
            "ElasticMode{2, 0.01, {0, 1, 0}, {1, 0.5}}");
  EXPECT_EQ((ElasticMode{2, 0.01, {}, {}}.to_mode()), (Mode{2, 0.01}));
  EXPECT_THROW((void)(ElasticMode{2, 1.5, {}, {}}.to_mode()), InvalidArgument);
}

// ---- planning limits ------------------------------------------------------------------------

TEST(Robot, MotionLimitsFollowTheMotorsSpeeds) {
  const Robot robot = load_robot("cr16", 0.0);
  const JointLimits full = motion_limits(robot);
  const JointLimits half = motion_limits(robot, 0.5);
  ASSERT_EQ(full.velocity_rad_s.size(), robot.motor_count());
  for (std::size_t j = 0; j < robot.motor_count(); ++j) {
    const JointLimit& l = robot.limits()[j];
    EXPECT_EQ(full.velocity_rad_s[j], l.max_speed_rad_s);
    EXPECT_DOUBLE_EQ(full.acceleration_rad_s2[j], l.max_speed_rad_s / 0.25);
    EXPECT_DOUBLE_EQ(full.jerk_rad_s3[j], l.max_speed_rad_s / 0.25 / 0.05);
    EXPECT_EQ(full.position_min_rad[j], l.lower_rad);
    EXPECT_EQ(full.position_max_rad[j], l.upper_rad);
    EXPECT_DOUBLE_EQ(half.velocity_rad_s[j], 0.5 * l.max_speed_rad_s);
  }
  EXPECT_THROW(motion_limits(robot, 0.0), InvalidArgument);
  EXPECT_THROW(motion_limits(robot, 1.5), InvalidArgument);
}

// The cr16 description gives the CR16 data sheet's speeds and ranges with settle's acceleration
// and jerk (robot.hpp), which the tests of the core plan with as test::six_joint_limits().
TEST(Robot, Cr16MotionLimits) {
  const JointLimits l = motion_limits(load_robot("cr16", 0.0));
  EXPECT_NEAR(l.velocity_rad_s[1] / kDeg, 120.0, 1e-12);
  EXPECT_NEAR(l.velocity_rad_s[2] / kDeg, 180.0, 1e-12);
  EXPECT_NEAR(l.acceleration_rad_s2[0] / kDeg, 480.0, 1e-12);
  EXPECT_NEAR(l.jerk_rad_s3[5] / kDeg, 14400.0, 1e-9);
  EXPECT_NEAR(l.position_max_rad[2] / kDeg, 160.0, 1e-12);
  EXPECT_NO_THROW(l.validate(6));
  EXPECT_THROW(l.validate(5), InvalidArgument);
  const JointLimits written_out = test::six_joint_limits();
  for (std::size_t j = 0; j < 6; ++j) {
    EXPECT_DOUBLE_EQ(l.velocity_rad_s[j], written_out.velocity_rad_s[j]);
    EXPECT_DOUBLE_EQ(l.acceleration_rad_s2[j], written_out.acceleration_rad_s2[j]);
    EXPECT_DOUBLE_EQ(l.jerk_rad_s3[j], written_out.jerk_rad_s3[j]);
    EXPECT_DOUBLE_EQ(l.position_min_rad[j], written_out.position_min_rad[j]);
    EXPECT_DOUBLE_EQ(l.position_max_rad[j], written_out.position_max_rad[j]);
  }
}
