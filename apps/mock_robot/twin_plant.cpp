#include "twin_plant.hpp"

#include <chrono>

#include "settle/error.hpp"

namespace settle::mock {

TwinPlant::TwinPlant(const std::string& robot, double payload_kg, double tick_hz,
                     double accel_rate_hz, std::uint64_t seed, const std::string& accel_csv)
    : robot_(load_robot(robot, payload_kg)) {
  config_.command_rate_hz = tick_hz;
  config_.interpolation = CommandInterpolation::linear;
  config_.accelerometer.sample_rate_hz = accel_rate_hz;
  config_.seed = seed;
  config_.validate();
  if (!accel_csv.empty()) {
    csv_ = std::fopen(accel_csv.c_str(), "w");
    if (!csv_) throw IoError("cannot write the accelerometer CSV " + accel_csv);
    std::fputs("unix_time_s,acc_x,acc_y,acc_z\n", csv_);
    std::fflush(csv_);
    pending_.reserve(1 << 16);
    writer_ = std::thread([this] {
      std::unique_lock lock(mutex_);
      while (!stopping_) {
        wake_.wait_for(lock, std::chrono::milliseconds(50));
        lock.unlock();
        write_pending();
        lock.lock();
      }
    });
  }
}

TwinPlant::~TwinPlant() {
  if (writer_.joinable()) {
    {
      std::lock_guard lock(mutex_);
      stopping_ = true;
    }
    wake_.notify_one();
    writer_.join();
  }
  write_pending();
  if (csv_) std::fclose(csv_);
}

std::vector<double> TwinPlant::home_rad() const {
  return robot_.description().home_rad;
}

void TwinPlant::reset(const robot_io::JointArray& q_rad) {
  twin_ = std::make_unique<Twin>(robot_, config_, q_rad);
  last_q_ = q_rad;
}

void TwinPlant::step(const robot_io::JointArray& target_rad, double dt_s, double unix_time_s,
                     robot_io::PlantOutput& out) {
  if (!twin_) reset(target_rad);
  const double t_start = twin_->time_s();
  twin_->step(target_rad);
  const auto times = twin_->sample_time_s();
  const auto acc = twin_->sample_acc_mps2();
  const auto enc = twin_->sample_encoder_rad();
  const std::size_t n = times.size();
  const std::size_t m = twin_->motor_count();
  if (n > 0) {
    for (std::size_t j = 0; j < robot_io::kJointCount && j < m; ++j) {
      out.q_rad[j] = enc[(n - 1) * m + j];
      out.qd_rad_s[j] = (out.q_rad[j] - last_q_[j]) / dt_s;
      last_q_[j] = out.q_rad[j];
    }
    for (std::size_t a = 0; a < 3; ++a) out.acc_mps2[a] = acc[3 * (n - 1) + a];
  }
  if (csv_) {
    // The logger's own clock: regular, started at the host's Unix time of the first tick (an
    // external accelerometer's crystal). The feedback packet of this tick carries the state at
    // the end of the step and leaves at `unix_time_s`: that instant is twin time t_start + dt.
    if (unix0_ < 0.0) unix0_ = unix_time_s - (t_start + dt_s);
    std::lock_guard lock(mutex_);
    for (std::size_t i = 0; i < n; ++i)
      pending_.push_back({unix0_ + times[i], acc[3 * i], acc[3 * i + 1], acc[3 * i + 2]});
  }
}

void TwinPlant::write_pending() {
  if (!csv_) return;
  std::vector<std::array<double, 4>> rows;
  {
    std::lock_guard lock(mutex_);
    rows.swap(pending_);
    pending_.reserve(1 << 16);
  }
  for (const auto& r : rows) std::fprintf(csv_, "%.6f,%.9g,%.9g,%.9g\n", r[0], r[1], r[2], r[3]);
  std::fflush(csv_);
}

void TwinPlant::flush() {
  write_pending();
}

}  // namespace settle::mock
