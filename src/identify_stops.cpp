// Stops of a commanded motion (identify.hpp): where the joint commands come to rest in a log,
// and the free decay identified after each.

#include <algorithm>
#include <cmath>

#include "identify_detail.hpp"
#include "settle/error.hpp"
#include "settle/identify.hpp"

namespace settle {

std::string Stop::to_string() const {
  return "Stop{" + std::to_string(index) + ", " + format_number(time_s) + ", " +
         std::to_string(end_index) + ", " + format_number(end_s) + "}";
}

void StopOptions::validate() const {
  if (!(speed_threshold_rad_s > 0.0) || !std::isfinite(speed_threshold_rad_s))
    throw InvalidArgument("stop speed threshold " + format_number(speed_threshold_rad_s) +
                          " rad/s must be finite and > 0");
  if (!(min_rest_s >= 0.0) || !std::isfinite(min_rest_s))
    throw InvalidArgument("minimum rest " + format_number(min_rest_s) +
                          " s must be finite and >= 0");
}

std::vector<Stop> find_stops(std::span<const double> time_s,
                             std::span<const std::vector<double>> joints,
                             const StopOptions& options) {
  options.validate();
  detail::check_time(time_s);
  if (joints.empty()) throw InvalidData("no joint commands to find stops in");
  for (std::size_t j = 0; j < joints.size(); ++j)
    detail::check_series(time_s, joints[j], "joint " + std::to_string(j) + " command");
  const std::size_t n = time_s.size();
  std::vector<bool> moving(n > 0 ? n - 1 : 0, false);
  for (std::size_t i = 0; i + 1 < n; ++i) {
    const double dt = time_s[i + 1] - time_s[i];
    for (const auto& q : joints)
      moving[i] = moving[i] || std::abs(q[i + 1] - q[i]) / dt > options.speed_threshold_rad_s;
  }
  std::vector<Stop> stops;
  for (std::size_t i = 0; i + 1 < moving.size(); ++i) {
    if (!(moving[i] && !moving[i + 1])) continue;
    const std::size_t index = i + 1;  // first sample of the rest
    std::size_t k = index;
    while (k < moving.size() && !moving[k]) ++k;
    const std::size_t end_index = k < moving.size() ? k + 1 : n;
    if (time_s[end_index - 1] - time_s[index] >= options.min_rest_s)
      stops.push_back({index, time_s[index], end_index, time_s[end_index - 1]});
  }
  return stops;
}

std::vector<IdentifyResult> identify_stops(std::span<const double> time_s,
                                           std::span<const double> signal,
                                           std::span<const std::vector<double>> joints,
                                           const IdentifyOptions& options,
                                           const StopOptions& stop_options) {
  options.validate();
  detail::check_series(time_s, signal, "signal");
  std::vector<IdentifyResult> out;
  for (const Stop& s : find_stops(time_s, joints, stop_options)) {
    // The rest after the stop is the record the decay is found in: the commands bound it,
    // the signal says where in it the arm's own motion (the servo's lag, its settling) ends.
    const double from = std::max(s.time_s, options.start_s.value_or(s.time_s));
    const double to = std::min(s.end_s, options.end_s.value_or(s.end_s));
    const auto at = [&](double time) {
      return static_cast<std::size_t>(std::lower_bound(time_s.begin(), time_s.end(), time) -
                                      time_s.begin());
    };
    const std::size_t begin = at(from), end = std::min(time_s.size(), at(to) + 1);
    if (!(to > from) || end < begin + 16) {
      IdentifyResult r;
      r.method = options.method;
      r.status = IdentifyStatus::too_few_cycles;
      r.segment = {from, std::max(from, to), begin, std::max(begin, end)};
      r.message = "the rest after the stop at " + format_number(s.time_s) + " s, " +
                  format_number(from) + " .. " + format_number(to) +
                  " s, holds fewer than 16 samples";
      out.push_back(std::move(r));
      continue;
    }
    IdentifyOptions o = options;
    o.end_s.reset();
    if (options.start_s && *options.start_s > s.time_s)
      o.start_s = from;  // as given: exact
    else
      o.start_s.reset();
    IdentifyResult r =
        identify(time_s.subspan(begin, end - begin), signal.subspan(begin, end - begin), o);
    r.segment.begin += begin;
    r.segment.end += begin;
    out.push_back(std::move(r));
  }
  return out;
}

}  // namespace settle
