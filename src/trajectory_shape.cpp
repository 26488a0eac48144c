// Offline shaping (trajectory.hpp): every impulse's term evaluated at its exact shifted time,
// one shaper for the whole trajectory or one per segment of a path.

#include <algorithm>
#include <cmath>

#include "settle/error.hpp"
#include "settle/trajectory.hpp"
#include "trajectory_detail.hpp"

namespace settle {

namespace {

// Guards against an output that would exhaust memory (a typo'd rate of 1e9 Hz).
constexpr double kMaxShapedValues = 1e8;

}  // namespace

namespace detail {

std::vector<double> output_times(const JointTrajectory& in, const ShapeOptions& o,
                                 double first_shift, double last_shift) {
  const double begin = in.start_time_s() + first_shift;
  const double end = in.end_time_s() + last_shift;
  const double joints = static_cast<double>(in.joints());
  std::vector<double> times;
  if (o.sample_rate_hz > 0.0) {
    const double rate = o.sample_rate_hz;
    double count = std::ceil((end - begin) * rate);
    if (!(count * joints <= kMaxShapedValues)) {
      throw InvalidArgument("shaping " + format_number(end - begin) + " s at " +
                            format_number(rate) + " Hz would give " + format_number(count + 1) +
                            " samples of " + format_number(joints) +
                            " joints; at most 1e8 values are produced");
    }
    auto k_max = static_cast<long long>(count);
    while (begin + static_cast<double>(k_max) / rate < end) ++k_max;
    times.reserve(static_cast<std::size_t>(k_max) + 1);
    for (long long k = 0; k <= k_max; ++k) times.push_back(begin + static_cast<double>(k) / rate);
    return times;
  }
  const auto& ts = in.time_s;
  if (ts.size() == 1) return ts;  // a single sample at rest: nothing to extend
  // A uniform input continues its own grid t_0 + k h (no accumulated rounding); any other
  // continues at its first and last spacing.
  const bool uniform = is_uniform(in);
  const double h_mean = (ts.back() - ts.front()) / static_cast<double>(ts.size() - 1);
  const double h_first = uniform ? h_mean : ts[1] - ts[0];
  const double h_last = uniform ? h_mean : ts[ts.size() - 1] - ts[ts.size() - 2];
  const double before = first_shift < 0.0 ? std::ceil(-first_shift / h_first) : 0.0;
  const double after = last_shift > 0.0 ? std::ceil(last_shift / h_last) + 1.0 : 0.0;
  if (!((before + after + static_cast<double>(ts.size())) * joints <= kMaxShapedValues)) {
    throw InvalidArgument("shaping would give more than 1e8 values; resample the input first");
  }
  const auto last = static_cast<double>(ts.size() - 1);
  auto grid = [&](double k) { return ts.front() + k * h_mean; };
  for (auto m = static_cast<long long>(before); m >= 1; --m) {
    times.push_back(uniform ? grid(-static_cast<double>(m))
                            : ts.front() - static_cast<double>(m) * h_first);
  }
  times.insert(times.end(), ts.begin(), ts.end());
  for (long long m = 1; times.back() < end; ++m) {
    times.push_back(uniform ? grid(last + static_cast<double>(m))
                            : ts.back() + static_cast<double>(m) * h_last);
  }
  return times;
}

}  // namespace detail

namespace {

using detail::Interpolant;
using detail::kInf;
using detail::output_times;
using detail::Value;

struct ShiftedSegment {
  std::vector<double> shift_s;    // t_i minus the centring offset
  std::vector<double> amplitude;  // A_i
  double lo = -kInf, hi = kInf;   // the segment's part of the input's time axis
};

double clamp_time(double t, double lo, double hi) {
  return t < lo ? lo : (t > hi ? hi : t);
}

double centroid(const Shaper& s) {
  double c = 0.0;
  for (const Impulse& p : s.impulses) c += p.amplitude * p.time_s;
  return c;
}

void check_options(const ShapeOptions& o) {
  if (!std::isfinite(o.sample_rate_hz) || o.sample_rate_hz < 0.0) {
    throw InvalidArgument("output sample rate " + format_number(o.sample_rate_hz) +
                          " Hz of shaping must be finite and ≥ 0 (0 = the input's times)");
  }
}

ShapeResult shape_impl(const JointTrajectory& in, std::vector<ShiftedSegment> segs,
                       const ShapeOptions& options) {
  double first_shift = kInf, last_shift = -kInf;
  for (const auto& s : segs) {
    for (double d : s.shift_s) {
      first_shift = std::min(first_shift, d);
      last_shift = std::max(last_shift, d);
    }
  }
  const std::vector<double> times = output_times(in, options, first_shift, last_shift);
  const std::size_t n = in.joints(), m = times.size();
  const Interpolant q(in);

  ShapeResult result;
  result.unshaped = peaks(in);
  result.shaped.velocity_rad_s.assign(n, 0.0);
  result.shaped.acceleration_rad_s2.assign(n, 0.0);
  result.shaped.jerk_rad_s3.assign(n, 0.0);
  std::vector<std::vector<double>> pos(n, std::vector<double>(m)), vel = pos, acc = pos;
  using Location = Interpolant::Location;
  // Per segment: where its reference and each of its impulses read the input at this time.
  struct Reads {
    Location ref;
    std::vector<Location> at;
    std::vector<char> moving;  // the impulse reads inside the segment: its derivatives count
  };
  std::vector<Reads> reads(segs.size());
  for (std::size_t s = 0; s < segs.size(); ++s) {
    reads[s].at.resize(segs[s].shift_s.size());
    reads[s].moving.resize(segs[s].shift_s.size());
  }
  for (std::size_t k = 0; k < m; ++k) {
    const double t = times[k];
    // The reference q(t − D), D the latest delay, makes every term a difference that is
    // exactly zero once the motion has ended, so the last sample is the last input exactly.
    const double ref = t - last_shift;
    const Location ref_at = q.locate(ref);
    for (std::size_t s = 0; s < segs.size(); ++s) {
      const ShiftedSegment& sg = segs[s];
      reads[s].ref = q.locate(clamp_time(ref, sg.lo, sg.hi));
      for (std::size_t i = 0; i < sg.shift_s.size(); ++i) {
        const double tau = t - sg.shift_s[i];
        reads[s].moving[i] = tau >= sg.lo && tau < sg.hi;
        reads[s].at[i] = q.locate(clamp_time(tau, sg.lo, sg.hi));
      }
    }
    for (std::size_t j = 0; j < n; ++j) {
      double y = q.position(j, ref_at), yv = 0.0, ya = 0.0, yj = 0.0;
      for (std::size_t s = 0; s < segs.size(); ++s) {
        const ShiftedSegment& sg = segs[s];
        const double qref = q.position(j, reads[s].ref);
        for (std::size_t i = 0; i < sg.shift_s.size(); ++i) {
          const double a = sg.amplitude[i];
          if (reads[s].moving[i]) {
            const Value v = q.value(j, reads[s].at[i]);
            y += a * (v.p - qref);
            yv += a * v.v;
            ya += a * v.a;
            yj += a * v.j;
          } else {
            y += a * (q.position(j, reads[s].at[i]) - qref);
          }
        }
      }
      pos[j][k] = y;
      vel[j][k] = yv;
      acc[j][k] = ya;
      result.shaped.velocity_rad_s[j] = std::max(result.shaped.velocity_rad_s[j], std::abs(yv));
      result.shaped.acceleration_rad_s2[j] =
          std::max(result.shaped.acceleration_rad_s2[j], std::abs(ya));
      result.shaped.jerk_rad_s3[j] = std::max(result.shaped.jerk_rad_s3[j], std::abs(yj));
    }
  }
  result.trajectory = make_trajectory(in.joint_names, times, std::move(pos), std::move(vel),
                                      std::move(acc), in.interpolation);
  auto within = [](const std::vector<double>& after, const std::vector<double>& before) {
    for (std::size_t j = 0; j < after.size(); ++j) {
      if (after[j] > before[j] * (1.0 + 1e-9) + 1e-12) return false;
    }
    return true;
  };
  result.within_unshaped_peaks =
      within(result.shaped.velocity_rad_s, result.unshaped.velocity_rad_s) &&
      within(result.shaped.acceleration_rad_s2, result.unshaped.acceleration_rad_s2) &&
      within(result.shaped.jerk_rad_s3, result.unshaped.jerk_rad_s3);
  return result;
}

ShiftedSegment shifted(const Shaper& s, bool centre) {
  ShiftedSegment out;
  const double offset = centre ? centroid(s) : 0.0;
  for (const Impulse& p : s.impulses) {
    out.shift_s.push_back(p.time_s - offset);
    out.amplitude.push_back(p.amplitude);
  }
  return out;
}

}  // namespace

std::string SegmentShaper::to_string() const {
  return "SegmentShaper{" + format_number(start_time_s) + ", " + shaper.to_string() + "}";
}

std::string ShapeResult::to_string() const {
  return "ShapeResult{" + trajectory.to_string() + ", " + unshaped.to_string() + ", " +
         shaped.to_string() + ", " + (within_unshaped_peaks ? "true" : "false") + "}";
}

std::string ShapeOptions::to_string() const {
  return "ShapeOptions{" + format_number(sample_rate_hz) + ", " +
         (centre_delay ? "true" : "false") + "}";
}

ShapeResult shape(const JointTrajectory& trajectory, const Shaper& shaper,
                  const ShapeOptions& options) {
  trajectory.validate();
  shaper.validate();
  check_options(options);
  return shape_impl(trajectory, {shifted(shaper, options.centre_delay)}, options);
}

ShapeResult shape(const JointTrajectory& trajectory, std::span<const SegmentShaper> segments,
                  const ShapeOptions& options) {
  trajectory.validate();
  check_options(options);
  if (segments.empty()) throw InvalidArgument("segment shaping needs at least one segment");
  std::vector<ShiftedSegment> segs;
  for (std::size_t s = 0; s < segments.size(); ++s) {
    const SegmentShaper& seg = segments[s];
    if (!std::isfinite(seg.start_time_s)) {
      throw InvalidArgument("start time of segment " + std::to_string(s) + " is " +
                            format_number(seg.start_time_s) + " s; it must be finite");
    }
    if (s > 0 && !(seg.start_time_s > segments[s - 1].start_time_s)) {
      throw InvalidArgument(
          "segment " + std::to_string(s) + " starts at " + format_number(seg.start_time_s) +
          " s, not after segment " + std::to_string(s - 1) + " (" +
          format_number(segments[s - 1].start_time_s) + " s): start times must increase strictly");
    }
    seg.shaper.validate();
    ShiftedSegment sh = shifted(seg.shaper, options.centre_delay);
    sh.lo = s == 0 ? -kInf : seg.start_time_s;
    sh.hi = s + 1 == segments.size() ? kInf : segments[s + 1].start_time_s;
    segs.push_back(std::move(sh));
  }
  return shape_impl(trajectory, std::move(segs), options);
}

}  // namespace settle
