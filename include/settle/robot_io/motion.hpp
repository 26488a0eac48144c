#pragma once
/// \file motion.hpp
/// Streaming a joint trajectory to a robot: the setpoints at the controller's rate, the checks
/// made before the first byte is sent (robot ready, trajectory starts at the actual pose, every
/// setpoint within the position, speed and acceleration limits), the absolute-time pacing
/// loop, the clean stop on a fault, and the sender's timing jitter.

#include <atomic>
#include <cstddef>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "settle/robot_io/driver.hpp"
#include "settle/trajectory.hpp"

namespace settle::robot_io {

/// Setpoints at a fixed period: setpoint k is sent at t₀ + k·period.
struct SetpointPlan {
  /// Command period [s], > 0.
  double period_s = 0.008;
  /// The joint names of the trajectory (six).
  std::vector<std::string> joint_names;
  /// The setpoints [rad].
  std::vector<JointArray> q_rad;
  /// Duration of the plan [s]: (size − 1)·period.
  [[nodiscard]] double duration_s() const;
  friend bool operator==(const SetpointPlan&, const SetpointPlan&) = default;
};

/// The setpoints of a six-joint trajectory at `rate_hz`: its samples when they are already
/// uniform at that rate (within 1e-6 relative), else its interpolant resampled at the rate
/// (resample()), which holds the last position exactly. `resampled` says which. Throws
/// InvalidData naming `source` unless the trajectory has six joints.
SetpointPlan plan_setpoints(const JointTrajectory& trajectory, double rate_hz,
                            std::string_view source, bool* resampled = nullptr);

/// Throws InvalidData naming `source`, the joint, the setpoint's index and time, the value and
/// the limit for the first setpoint that leaves the position limits (when `limits` has them)
/// or whose speed (first difference over the period) or acceleration (second difference)
/// exceeds the limit; the step from `start_rad` (the actual pose) to the first setpoint counts
/// as a move of one period from rest. Every value is checked before anything is sent.
void check_setpoints(const SetpointPlan& plan, const JointLimits& limits,
                     const JointArray& start_rad, std::string_view source);

/// Throws InvalidData naming the joint, both angles in degrees and the tolerance unless every
/// joint of the first setpoint is within `tolerance_rad` of `actual_rad`.
void check_start_pose(const SetpointPlan& plan, const JointArray& actual_rad, double tolerance_rad,
                      std::string_view source);

/// Timing of the sender: periods between consecutive sends and lateness against the
/// schedule.
struct JitterStats {
  /// Nominal period [s].
  double period_s = 0.0;
  /// Number of periods measured (sends − 1).
  std::size_t periods = 0;
  /// Median, 99th percentile and maximum of |measured period − nominal| [s].
  double p50_s = 0.0, p99_s = 0.0, max_s = 0.0;
  /// 99th percentile and maximum of send time − scheduled time [s] (≥ 0).
  double lateness_p99_s = 0.0, lateness_max_s = 0.0;
  /// Sends later than one whole period after their scheduled time (a missed period).
  std::size_t missed = 0;
  /// A C++ expression reproducing this value.
  [[nodiscard]] std::string to_string() const;
  friend bool operator==(const JitterStats&, const JitterStats&) = default;
};

/// The statistics of sends at `send_times_s` whose deadlines were `scheduled_s` (same size),
/// nominally `period_s` apart.
JitterStats jitter_stats(std::span<const double> send_times_s, std::span<const double> scheduled_s,
                         double period_s);

/// Sleeps until the absolute CLOCK_MONOTONIC time `deadline_s` (clock_nanosleep with
/// TIMER_ABSTIME). noexcept.
void sleep_until(double deadline_s) noexcept;

/// Absolute deadlines start + k·period on CLOCK_MONOTONIC: the period does not drift with the
/// work done in it. The start can be shifted by small steps (phase locking to the controller's
/// cycle). noexcept.
class Pacer {
 public:
  /// Deadlines from `start_s` (CLOCK_MONOTONIC [s]) every `period_s`.
  Pacer(double start_s, double period_s) noexcept : start_s_(start_s), period_s_(period_s) {}
  /// Sleeps until deadline k and returns it [s].
  double wait(std::size_t k) const noexcept;
  /// Deadline k [s].
  [[nodiscard]] double deadline(std::size_t k) const noexcept {
    return start_s_ + static_cast<double>(k) * period_s_;
  }
  /// Moves every later deadline by `shift_s`.
  void shift(double shift_s) noexcept { start_s_ += shift_s; }

 private:
  double start_s_;
  double period_s_;
};

/// Keeps the sender's deadlines in the middle of the controller's cycle, so that every cycle
/// receives exactly one setpoint even when the two clocks drift or the sender jitters: the
/// controller cycle is marked by its feedback packets (sent once per cycle), and each new
/// packet's arrival nudges the pacer towards deadline ≡ arrival + cycle/2 (modulo the cycle),
/// by at most `max_step_s` per packet. Active only when the command period is a whole
/// number of cycles.
class PhaseLock {
 public:
  /// Command period and controller cycle [s].
  PhaseLock(double period_s, double cycle_s, double gain = 0.1, double max_step_s = 50e-6) noexcept;
  /// True when the period is a whole number of cycles (locking applies).
  [[nodiscard]] bool active() const noexcept { return active_; }
  /// The shift to apply to a pacer whose next deadline is `deadline_s`, given a feedback
  /// packet that arrived at `arrival_s` [s]. 0 when inactive.
  [[nodiscard]] double correction(double deadline_s, double arrival_s) const noexcept;
  /// The first deadline at or after `earliest_s` that sits mid-cycle after `arrival_s`.
  [[nodiscard]] double first_deadline(double earliest_s, double arrival_s) const noexcept;

 private:
  double cycle_s_, gain_, max_step_s_;
  bool active_ = false;
};

/// Asks for SCHED_FIFO priority `priority` for the calling thread and locks memory; returns
/// false (and changes nothing) when the system refuses (no CAP_SYS_NICE).
bool request_realtime(int priority = 80) noexcept;

/// Settings of run_motion().
struct RunOptions {
  /// Largest distance of the first setpoint from the actual pose, per joint [rad].
  double start_tolerance_rad = 0.5 * 3.14159265358979323846 / 180.0;
  /// Planning limits (positions, speeds, accelerations) every setpoint is checked against;
  /// the clean stop decelerates within them.
  JointLimits limits;
  /// No feedback for this long stops the motion [s]; 0: 12 feedback periods, at least 50 ms.
  double feedback_timeout_s = 0.0;
  /// Feedback is logged this long after the last setpoint [s] (the free decay), ≥ 0.
  double settle_s = 1.0;
  /// Connect, read, check, but send no motion.
  bool dry_run = false;
  /// Set from a signal handler to stop the motion cleanly (may be null).
  const std::atomic<bool>* interrupt = nullptr;
  /// Ask for real-time scheduling of the sender (request_realtime()).
  bool realtime = true;
  /// Where the setpoints came from, for messages.
  std::string source = "trajectory";
};

/// What run_motion() did.
struct RunReport {
  /// The actual pose read before motion [rad].
  JointArray start_actual_rad{};
  /// Largest |first setpoint − actual pose| over the joints [rad].
  double start_error_rad = 0.0;
  /// Setpoints in the plan.
  std::size_t setpoints_planned = 0;
  /// Setpoints of the plan sent.
  std::size_t setpoints_sent = 0;
  /// Setpoints of the deceleration ramp sent after a fault or an interrupt.
  std::size_t stop_ramp_setpoints = 0;
  /// True when every setpoint was sent and no fault occurred.
  bool completed = false;
  /// Nothing was sent (dry run).
  bool dry_run = false;
  /// The first fault (kind none on success).
  Fault fault;
  /// Stop commands the driver sent.
  int stop_commands = 0;
  /// The sender ran with SCHED_FIFO.
  bool realtime = false;
  /// Timing of the setpoint sends.
  JitterStats jitter;
  /// Largest |target − actual| the feedback showed during the run [rad] (0 without feedback).
  double max_tracking_error_rad = 0.0;
};

/// Streams `plan` to a connected driver. Before the first byte: check_ready() (RobotError),
/// check_start_pose() and check_setpoints() (InvalidData); a dry run stops here. Then
/// prepare_motion(), and one setpoint per period at absolute deadlines, reading the feedback
/// after each send into `sink` (may be null). Any fault (driver, robot state, feedback
/// timeout, interrupt) ends the stream: for an interrupt, a feedback timeout or a rejected
/// command the motion is brought to rest by a ramp that decelerates every joint within its
/// acceleration limit before the stop command; for a robot error, a protective stop or a lost
/// connection the stop command goes out at once. After the last setpoint the feedback is read
/// for options.settle_s. The fault, if any, is in the report (nothing is thrown after motion
/// started, so the caller can write the log first).
RunReport run_motion(RobotDriver& driver, const SetpointPlan& plan, const RunOptions& options,
                     FeedbackSink* sink);

/// Reads the feedback of a connected driver into `sink` until `duration_s` has passed (0: no
/// limit), `interrupt` is set or a fault occurs; returns the fault (kind none when it ended
/// by time or interrupt). Sends nothing.
Fault record_feedback(RobotDriver& driver, double duration_s, const std::atomic<bool>* interrupt,
                      double feedback_timeout_s, FeedbackSink* sink);

}  // namespace settle::robot_io
