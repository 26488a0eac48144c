// The calibration dataset CSV and the JSON form of a prediction (io.hpp, docs/pose_model.md).

// Included first: it configures nlohmann::json (see json_input.hpp).
#include "json_input.hpp"

#include <algorithm>
#include <nlohmann/json.hpp>

#include "settle/error.hpp"
#include "settle/io.hpp"

namespace settle {

namespace {

using ojson = nlohmann::ordered_json;

constexpr const char* kIdentifiedColumn = "identified";

// The 1-based file line of every data row, by the rule parse_csv() skips lines with (blank
// after trimming, or starting with '#'); the first kept line is the header.
std::vector<std::size_t> data_line_numbers(std::string_view text) {
  std::vector<std::size_t> lines;
  std::size_t number = 0;
  std::size_t pos = 0;
  bool header = false;
  while (pos <= text.size()) {
    const std::size_t end = text.find('\n', pos);
    std::string_view line = text.substr(pos, end == std::string_view::npos ? end : end - pos);
    pos = end == std::string_view::npos ? text.size() + 1 : end + 1;
    ++number;
    while (!line.empty() && (line.front() == ' ' || line.front() == '\t')) line.remove_prefix(1);
    while (!line.empty() && (line.back() == ' ' || line.back() == '\t' || line.back() == '\r')) {
      line.remove_suffix(1);
    }
    if (line.empty() || line.front() == '#') continue;
    if (!header) {
      header = true;
      continue;
    }
    lines.push_back(number);
  }
  return lines;
}

}  // namespace

constexpr std::string_view kServoComment = "# settle servo: ";

const std::vector<std::string>& calibration_dataset_columns() {
  static const std::vector<std::string> columns = [] {
    std::vector<std::string> c;
    for (auto name : pose_input_names()) c.emplace_back(name);
    for (const char* name : {"frequency_hz", "damping_ratio", "frequency_std_hz", "damping_std",
                             "quality", kIdentifiedColumn}) {
      c.emplace_back(name);
    }
    return c;
  }();
  return columns;
}

std::string format_calibration_dataset(const CalibrationDataset& dataset) {
  const auto& columns = calibration_dataset_columns();
  std::vector<std::vector<double>> data(columns.size());
  for (const CalibrationSample& s : dataset.samples) {
    const PoseInputs x = s.inputs();
    std::size_t c = 0;
    for (double v : x) data[c++].push_back(v);
    for (double v : {s.frequency_hz, s.damping_ratio, s.frequency_std_hz, s.damping_std, s.quality,
                     s.status == SampleStatus::identified ? 1.0 : 0.0}) {
      data[c++].push_back(v);
    }
  }
  std::string text = format_csv(columns, data);
  if (dataset.servo) text = std::string(kServoComment) + dataset.servo->to_fields() + "\n" + text;
  return text;
}

CalibrationDataset parse_calibration_dataset(std::string_view text, std::string source) {
  const CsvTable table = parse_csv(text, source);
  const auto& columns = calibration_dataset_columns();
  std::string missing;
  for (const auto& c : columns) {
    if (c != kIdentifiedColumn && !table.has(c)) missing += (missing.empty() ? "" : ", ") + c;
  }
  if (!missing.empty()) {
    std::string needed;
    for (const auto& c : columns) needed += (needed.empty() ? "" : ", ") + c;
    throw InvalidData(source + ": missing column(s) " + missing + " (a calibration dataset has " +
                      needed + ")");
  }
  std::vector<const std::vector<double>*> col;
  for (const auto& c : columns) col.push_back(table.has(c) ? &table.column(c) : nullptr);
  const std::vector<std::size_t> lines = data_line_numbers(text);
  CalibrationDataset dataset;
  dataset.samples.reserve(table.rows());
  for (std::size_t r = 0; r < table.rows(); ++r) {
    const std::string where = source + " line " + std::to_string(r < lines.size() ? lines[r] : 0);
    CalibrationSample s;
    for (std::size_t j = 0; j < kPoseJointCount; ++j) s.pose_rad[j] = (*col[j])[r];
    s.payload_kg = (*col[6])[r];
    s.frequency_hz = (*col[7])[r];
    s.damping_ratio = (*col[8])[r];
    s.frequency_std_hz = (*col[9])[r];
    s.damping_std = (*col[10])[r];
    s.quality = (*col[11])[r];
    if (col[12]) {
      const double flag = (*col[12])[r];
      if (flag != 0.0 && flag != 1.0) {
        throw InvalidData(where + ", column 'identified': " + format_number(flag) +
                          " must be 1 (identified) or 0 (failed)");
      }
      s.status = flag == 1.0 ? SampleStatus::identified : SampleStatus::failed;
    }
    if (auto problem = sample_problem(s)) throw InvalidData(where + ": " + *problem);
    dataset.samples.push_back(s);
  }
  // The servo fit rides in a comment line, so older readers and plain CSV tools skip it.
  std::size_t line_start = 0;
  while (line_start < text.size()) {
    const std::size_t line_end = std::min(text.find('\n', line_start), text.size());
    const std::string_view line = text.substr(line_start, line_end - line_start);
    if (line.starts_with(kServoComment)) {
      dataset.servo = ServoEstimate::from_fields(line.substr(kServoComment.size()), source);
    }
    line_start = line_end + 1;
  }
  return dataset;
}

CalibrationDataset read_calibration_dataset(const std::filesystem::path& path) {
  return parse_calibration_dataset(read_text_file(path), path.string());
}

std::string mode_prediction_to_json(const ModePrediction& p, int indent) {
  ojson j{{"frequency_hz", p.frequency_hz},         {"damping_ratio", p.damping_ratio},
          {"frequency_std_hz", p.frequency_std_hz}, {"damping_std", p.damping_std},
          {"extrapolated", p.extrapolated},         {"clamped", p.clamped}};
  return j.dump(indent);
}

}  // namespace settle
