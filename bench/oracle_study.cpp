// The oracle study of docs/results.md ("What limits it"): the random-pose evaluation with
// shapers designed from the twin's own modal analysis at each target (a perfect pose model),
// so that what remains is what linear input shaping itself leaves on the twin. Usage:
//
//   build/bench/oracle_study [--robot cr16|cr16-linear|PATH] [--poses 20] [--modes 2]
//                            [--block-s 0.005] [--seed 1]
//
// Prints the median and P10 reduction of the evaluation's shapers (ZV, ZVD, EI, EI2, SI) and
// of ZVDD and EI3 designed for the same modes, over the same moves.
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>

#include "settle/calibration.hpp"
#include "settle/design.hpp"
#include "settle/evaluation.hpp"
#include "settle/robot.hpp"

namespace {

// The twin's linear modes at the target as a pose model: exact frequencies and dampings, a
// nominal 1 % / 10 % std (only the SI band uses it). Its training range is the coarse
// calibration grid's, so the evaluation draws its targets where the models of the demo are
// trained.
struct TwinModes final : settle::PoseModel {
  settle::RobotDescription description;
  settle::TrainingRange range;
  [[nodiscard]] std::string_view kind() const override { return "twin-modes"; }
  [[nodiscard]] settle::ModePrediction predict(const settle::JointPose& q,
                                               double payload_kg) const override {
    return predict_modes(q, payload_kg, 1).front();
  }
  [[nodiscard]] std::vector<settle::ModePrediction> predict_modes(
      const settle::JointPose& q, double payload_kg, std::size_t count) const override {
    const settle::Robot robot(description, settle::default_payload(description, payload_kg));
    const settle::ModalAnalysis modal = robot.modes(std::vector<double>(q.begin(), q.end()));
    std::vector<settle::ModePrediction> out;
    for (std::size_t k = 0; k < count && k < modal.modes.size(); ++k) {
      settle::ModePrediction p;
      p.frequency_hz = modal.modes[k].frequency_hz;
      p.damping_ratio = modal.modes[k].damping_ratio;
      p.frequency_std_hz = 0.01 * p.frequency_hz;
      p.damping_std = 0.1 * p.damping_ratio;
      out.push_back(p);
    }
    return out;
  }
  [[nodiscard]] const settle::TrainingRange& training_range() const override { return range; }
  [[nodiscard]] std::unique_ptr<settle::PoseModel> clone() const override {
    return std::make_unique<TwinModes>(*this);
  }
};

}  // namespace

int main(int argc, char** argv) {
  std::string robot = "cr16";
  settle::EvaluationOptions o;
  o.poses = 20;
  o.modes = 2;
  o.move.block_s = 5e-3;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--robot")
      robot = argv[i + 1];
    else if (a == "--poses")
      o.poses = std::strtoul(argv[i + 1], nullptr, 10);
    else if (a == "--modes")
      o.modes = std::strtoul(argv[i + 1], nullptr, 10);
    else if (a == "--block-s")
      o.move.block_s = std::atof(argv[i + 1]);
    else if (a == "--seed")
      o.seed = std::strtoull(argv[i + 1], nullptr, 10);
    else {
      std::fprintf(stderr, "unknown option %s\n", a.c_str());
      return 2;
    }
  }
  TwinModes model;
  model.description = settle::read_robot_description(robot);
  settle::CalibrationDataset grid;
  for (const auto& q :
       settle::plan_calibration_poses(model.description, settle::CalibrationGrid::coarse)) {
    for (double m : {0.0, model.description.payload.max_kg}) {
      settle::CalibrationSample s;
      std::copy(q.begin(), q.end(), s.pose_rad.begin());
      s.payload_kg = m;
      s.frequency_hz = 1.0;  // the range of the inputs is what matters here
      s.damping_ratio = 0.01;
      grid.samples.push_back(s);
    }
  }
  model.range = settle::TrainingRange::of(grid, 1e-3, 1e-2);
  o.move.keep_trace = false;
  const settle::EvaluationResult r = settle::evaluate(robot, model, o);
  std::printf("robot %s, %zu moves, shapers for the twin's %zu lowest modes, %.0f ms blocks\n",
              robot.c_str(), o.poses, o.modes, 1e3 * o.move.block_s);
  for (const settle::ShaperSummary& s : r.summary) {
    if (s.shaper == "none") continue;
    std::printf("  %-5s median %5.1f %%  P10 %5.1f %%  delay %.3f s\n", s.shaper.c_str(),
                100 * s.median_reduction, 100 * s.p10_reduction, s.median_delay_s);
  }
  // More robust kinds on the same moves (the noise seeds of evaluate()).
  for (settle::ShaperKind kind : {settle::ShaperKind::zvdd, settle::ShaperKind::ei3}) {
    std::vector<double> reduction, delay;
    for (std::size_t i = 0; i < r.cases.size(); ++i) {
      const settle::EvaluationCase& c = r.cases[i];
      const settle::Robot rb(model.description,
                             settle::default_payload(model.description, c.move.payload_kg));
      settle::DesignRequest q;
      q.kind = kind;
      q.sample_rate_hz = o.move.command_rate_hz;
      for (const settle::ModePrediction& p : c.shaped_modes) q.modes.push_back(p.mode());
      settle::MoveOptions mo = o.move;
      mo.seed = o.seed + 7919 * (i + 1);
      const settle::Shaper shaper = settle::design(q);
      const settle::MoveMetrics m =
          settle::run_move(rb, c.move, shaper, mo, c.runs[0].threshold_mps2);
      reduction.push_back(settle::reduction(c.runs[0], m));
      delay.push_back(m.delay_s);
    }
    std::printf("  %-5s median %5.1f %%  P10 %5.1f %%  delay %.3f s\n",
                std::string(settle::to_string(kind)).c_str(),
                100 * settle::percentile(reduction, 0.5), 100 * settle::percentile(reduction, 0.1),
                settle::percentile(delay, 0.5));
  }
  return 0;
}
