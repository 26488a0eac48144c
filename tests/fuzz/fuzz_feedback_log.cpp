// libFuzzer target: `settle record --from-log LOG --accel ACCEL`, the alignment of an external
// accelerometer's CSV to a feedback log's (align_accelerometer()). The first byte picks the
// clock (bit 0: the accelerometer's times are already on the log's time_s) and the offset
// added to the accelerometer's times (bits 1-3, from a table of plausible, extreme and
// non-finite values);
// the rest is the log's CSV text, a NUL byte, then the accelerometer's. Each file is refused
// only with InvalidData, the alignment only with a settle::Error; what it accepts has the
// documented columns, at least two rows, times inside the log's span, the accelerometer's
// samples in their order, finite values only, and reads back from its CSV to the same table.

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "fuzz_support.hpp"
#include "settle/error.hpp"
#include "settle/io.hpp"
#include "settle/robot_io/feedback_log.hpp"

namespace {

using settle::fuzz::require;

const std::vector<std::string>& aligned_columns() {
  static const std::vector<std::string> columns = [] {
    std::vector<std::string> c{"time_s", "unix_time_s"};
    for (const char* kind : {"_cmd", "_actual"}) {
      for (int j = 1; j <= 6; ++j) c.push_back(std::string("q") + std::to_string(j) + kind);
    }
    for (const char* a : {"acc_x", "acc_y", "acc_z"}) c.push_back(a);
    return c;
  }();
  return columns;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace settle;
  if (size == 0) return 0;
  // The CLI passes any double (--accel-offset-s nan too).
  static constexpr double kOffsets[] = {0.0,
                                        0.25,
                                        -0.25,
                                        1e-3,
                                        -1e9,
                                        1e308,
                                        std::numeric_limits<double>::infinity(),
                                        std::numeric_limits<double>::quiet_NaN()};
  robot_io::AccelAlignment alignment;
  alignment.log_clock = (data[0] & 1) != 0;
  alignment.offset_s = kOffsets[(data[0] >> 1) & 7];
  const std::string_view text(reinterpret_cast<const char*>(data) + 1, size - 1);
  const std::size_t nul = text.find('\0');
  if (nul == std::string_view::npos) return 0;
  CsvTable log, accel;
  try {
    log = parse_csv(text.substr(0, nul), "log.csv");
    accel = parse_csv(text.substr(nul + 1), "accel.csv");
  } catch (const InvalidData&) {
    return 0;
  }
  CsvTable out;
  try {
    out = robot_io::align_accelerometer(log, accel, alignment);
  } catch (const Error&) {
    return 0;
  }
  require(out.columns == aligned_columns(), "the aligned table has the documented columns");
  require(out.data.size() == out.columns.size(), "a column of data per name");
  const std::size_t rows = out.rows();
  require(rows >= 2, "an aligned table has two rows or more");
  for (const std::vector<double>& c : out.data) {
    require(c.size() == rows, "every column has every row");
    for (double v : c) require(std::isfinite(v), "finite logs align to finite values");
  }
  const std::vector<double>& log_t = log.column("time_s");
  for (double t : out.data[0]) {
    require(t >= log_t.front() && t <= log_t.back(), "aligned times lie in the log's span");
  }
  // The accelerometer's samples, in order: a subsequence of its rows.
  const std::vector<double>* axes[3] = {&accel.column("acc_x"), &accel.column("acc_y"),
                                        &accel.column("acc_z")};
  std::size_t next = 0;
  for (std::size_t r = 0; r < rows; ++r) {
    while (next < accel.rows() &&
           !((*axes[0])[next] == out.data[14][r] && (*axes[1])[next] == out.data[15][r] &&
             (*axes[2])[next] == out.data[16][r])) {
      ++next;
    }
    require(next < accel.rows(), "aligned samples are the accelerometer's, in order");
    ++next;
  }
  const CsvTable back = parse_csv(format_csv(out.columns, out.data), "aligned.csv");
  require(back.columns == out.columns && back.data == out.data,
          "the aligned CSV reads back to the same table");
  return 0;
}
