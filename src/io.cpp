// Included first: it configures nlohmann::json (see json_input.hpp).
#include "json_input.hpp"

#include "settle/io.hpp"

#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <system_error>

#include "settle/error.hpp"

namespace settle {

std::size_t CsvTable::index_of(std::string_view name) const {
  for (std::size_t i = 0; i < columns.size(); ++i) {
    if (columns[i] == name) return i;
  }
  std::string known;
  for (std::size_t i = 0; i < columns.size() && i < 12; ++i) known += (i ? ", " : "") + columns[i];
  if (columns.size() > 12) known += ", … (" + std::to_string(columns.size()) + " in all)";
  throw InvalidData(source + ": no column '" + std::string(name) + "' (columns: " + known + ")");
}

bool CsvTable::has(std::string_view name) const {
  for (const auto& c : columns) {
    if (c == name) return true;
  }
  return false;
}

const std::vector<double>& CsvTable::column(std::string_view name) const {
  return data[index_of(name)];
}

namespace {

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r'))
    s.remove_suffix(1);
  return s;
}

// A field as quoted in a message: at most 40 bytes (a megabyte-long field stays readable).
std::string excerpt(std::string_view field) {
  return field.size() <= 40 ? std::string(field) : std::string(field.substr(0, 37)) + "...";
}

std::vector<std::string_view> split_fields(std::string_view line) {
  std::vector<std::string_view> fields;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = line.find(',', start);
    fields.push_back(
        trim(line.substr(start, comma == std::string_view::npos ? comma : comma - start)));
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  return fields;
}

}  // namespace

CsvTable parse_csv(std::string_view text, std::string source) {
  CsvTable table;
  table.source = std::move(source);
  std::size_t line_number = 0;
  std::size_t pos = 0;
  bool have_header = false;
  while (pos <= text.size()) {
    const std::size_t end = text.find('\n', pos);
    std::string_view line = text.substr(pos, end == std::string_view::npos ? end : end - pos);
    pos = end == std::string_view::npos ? text.size() + 1 : end + 1;
    ++line_number;
    line = trim(line);
    if (line.empty() || line.front() == '#') continue;
    const auto fields = split_fields(line);
    const std::string where = table.source + " line " + std::to_string(line_number);
    if (!have_header) {
      for (auto f : fields) {
        if (f.empty()) throw InvalidData(where + ": the header has an empty column name");
        table.columns.emplace_back(f);
      }
      table.data.resize(table.columns.size());
      have_header = true;
      continue;
    }
    if (fields.size() != table.columns.size()) {
      throw InvalidData(where + ": " + std::to_string(fields.size()) + " fields, the header has " +
                        std::to_string(table.columns.size()));
    }
    for (std::size_t c = 0; c < fields.size(); ++c) {
      const std::string_view f = fields[c];
      double value = 0.0;
      const char* first = f.data();
      const char* last = f.data() + f.size();
      if (!f.empty() && *first == '+') ++first;
      const auto [ptr, ec] = std::from_chars(first, last, value);
      if (f.empty() || ec != std::errc() || ptr != last) {
        throw InvalidData(where + ", column '" + excerpt(table.columns[c]) + "': '" + excerpt(f) +
                          "' is not a number");
      }
      if (!std::isfinite(value)) {
        throw InvalidData(where + ", column '" + excerpt(table.columns[c]) + "': '" + excerpt(f) +
                          "' is not a finite number");
      }
      table.data[c].push_back(value);
    }
  }
  if (!have_header) throw InvalidData(table.source + ": empty file, expected a header row");
  if (table.rows() == 0) throw InvalidData(table.source + ": a header but no data rows");
  return table;
}

std::string read_text_file(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError("cannot open '" + path.string() + "' for reading");
  std::ostringstream buffer;
  buffer << in.rdbuf();
  if (in.bad()) throw IoError("cannot read '" + path.string() + "'");
  return buffer.str();
}

CsvTable read_csv(const std::filesystem::path& path) {
  return parse_csv(read_text_file(path), path.string());
}

std::string format_csv(const std::vector<std::string>& columns,
                       const std::vector<std::vector<double>>& column_data) {
  std::string out;
  for (std::size_t c = 0; c < columns.size(); ++c) out += (c ? "," : "") + columns[c];
  out += '\n';
  const std::size_t rows = column_data.empty() ? 0 : column_data.front().size();
  for (std::size_t r = 0; r < rows; ++r) {
    for (std::size_t c = 0; c < column_data.size(); ++c) {
      if (c) out += ',';
      out += format_number(column_data[c][r]);
    }
    out += '\n';
  }
  return out;
}

namespace {

// Writes `content` to an already open stream; false on failure.
bool write_all(std::ofstream& out, std::string_view content) {
  out.write(content.data(), static_cast<std::streamsize>(content.size()));
  out.flush();
  return static_cast<bool>(out);
}

std::string reason(int error) {
  return error ? std::string(": ") + std::strerror(error) : std::string();
}

}  // namespace

void write_file_atomic(const std::filesystem::path& path, std::string_view content) {
  const std::string shown = path.string();
  struct stat target {};
  const bool exists = ::stat(path.c_str(), &target) == 0;
  if (exists && S_ISDIR(target.st_mode)) throw IoError("cannot write '" + shown + "': a directory");
  if (exists && !S_ISREG(target.st_mode)) {
    // A device, a FIFO or a socket (or a symlink to one: /dev/stdout, /dev/null): written in
    // place. Renaming a temporary file over it would replace the node with a regular file.
    errno = 0;
    std::ofstream out(path, std::ios::binary);
    if (!out || !write_all(out, content))
      throw IoError("cannot write '" + shown + "'" + reason(errno));
    return;
  }
  // Through symlinks to the file itself, so that the link stays a link.
  std::error_code ec;
  const std::filesystem::path real = exists ? std::filesystem::canonical(path, ec) : path;
  const std::filesystem::path& final_path = ec ? path : real;
  const std::filesystem::path tmp =
      final_path.string() + ".tmp." + std::to_string(static_cast<long>(::getpid()));
  {
    errno = 0;
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    const bool opened = static_cast<bool>(out);
    if (!opened || !write_all(out, content)) {
      const int error = errno;
      out.close();
      std::error_code ignored;
      std::filesystem::remove(tmp, ignored);
      throw IoError("cannot write '" + shown + "'" + reason(error));
    }
  }
  // Keep the permissions of the file it replaces.
  if (exists) ::chmod(tmp.c_str(), target.st_mode & 07777);
  std::filesystem::rename(tmp, final_path, ec);
  if (ec) {
    std::error_code ignored;
    std::filesystem::remove(tmp, ignored);
    throw IoError("cannot write '" + shown + "': " + ec.message());
  }
}

std::string shaper_to_json(const Shaper& shaper, int indent) {
  nlohmann::ordered_json j;
  j["shaper"] = shaper.name;
  j["modes"] = nlohmann::ordered_json::array();
  for (const Mode& m : shaper.modes) {
    j["modes"].push_back({{"frequency_hz", m.frequency_hz}, {"damping_ratio", m.damping_ratio}});
  }
  j["impulses"] = nlohmann::ordered_json::array();
  for (const Impulse& p : shaper.impulses) {
    j["impulses"].push_back({{"time_s", p.time_s}, {"amplitude", p.amplitude}});
  }
  j["duration_s"] = shaper.duration_s();
  j["sample_rate_hz"] = shaper.sample_rate_hz;
  return j.dump(indent);
}

Shaper shaper_from_json(std::string_view text, std::string_view source) {
  try {
    const auto j = detail::parse_json_input(text, std::string(source));
    std::vector<Mode> modes;
    for (const auto& m : j.at("modes")) {
      modes.push_back({m.at("frequency_hz").get<double>(), m.at("damping_ratio").get<double>()});
    }
    std::vector<Impulse> impulses;
    for (const auto& p : j.at("impulses")) {
      impulses.push_back({p.at("time_s").get<double>(), p.at("amplitude").get<double>()});
    }
    Shaper s{j.at("shaper").get<std::string>(), std::move(modes), std::move(impulses),
             j.value("sample_rate_hz", 0.0)};
    s.validate();
    return s;
  } catch (const nlohmann::json::exception& e) {
    throw InvalidData(std::string(source) +
                      ": not a settle shaper document: " + detail::json_error_text(e));
  } catch (const InvalidArgument& e) {
    throw InvalidData(std::string(source) + ": " + e.what());
  }
}

namespace {

// JSON has no inf or nan: an unknown spread is null.
nlohmann::ordered_json number_or_null(double v) {
  return std::isfinite(v) ? nlohmann::ordered_json(v) : nlohmann::ordered_json(nullptr);
}

nlohmann::ordered_json mode_json(const IdentifiedMode& m) {
  return {{"frequency_hz", m.frequency_hz},
          {"damping_ratio", m.damping_ratio},
          {"amplitude", m.amplitude},
          {"frequency_std_hz", number_or_null(m.frequency_std_hz)},
          {"damping_std", number_or_null(m.damping_std)},
          {"phase_rad", m.phase_rad},
          {"amplitude_std", number_or_null(m.amplitude_std)},
          {"snr_db", number_or_null(m.snr_db)},
          {"displacement_amplitude", m.displacement_amplitude},
          {"dominant", m.dominant}};
}

}  // namespace

std::string identify_result_to_json(const IdentifyResult& r, int indent) {
  nlohmann::ordered_json j;
  j["method"] = std::string(to_string(r.method));
  j["segment"] = {{"start_s", r.segment.start_s}, {"end_s", r.segment.end_s}};
  j["modes"] = nlohmann::ordered_json::array();
  for (const IdentifiedMode& m : r.modes) j["modes"].push_back(mode_json(m));
  j["status"] = std::string(to_string(r.status));
  j["message"] = r.message;
  j["persistent"] = nlohmann::ordered_json::array();
  for (const IdentifiedMode& m : r.persistent) j["persistent"].push_back(mode_json(m));
  j["offset"] = r.offset;
  j["noise_std"] = r.noise_std;
  j["r_squared"] = r.r_squared;
  j["misfit"] = r.misfit;
  j["sample_rate_hz"] = r.sample_rate_hz;
  j["fit_sample_rate_hz"] = r.fit_sample_rate_hz;
  j["decimation"] = r.decimation;
  j["fit_samples"] = r.fit_samples;
  j["model_order"] = r.model_order;
  j["clipped_samples"] = r.clipped_samples;
  j["quantum"] = r.quantum;
  j["resampled"] = r.resampled;
  if (!r.direction.empty()) j["direction"] = r.direction;
  return j.dump(indent);
}

}  // namespace settle
