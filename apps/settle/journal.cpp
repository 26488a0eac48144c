// The journal of a long run (journal.hpp).

#include "journal.hpp"

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <iostream>
#include <utility>
#include <vector>

#include "settle/io.hpp"

namespace settle::cli {

std::optional<std::filesystem::path> journal_path(const std::string& output, bool resume) {
  std::error_code ec;
  const auto status = std::filesystem::status(output, ec);
  const bool to_file =
      !output.empty() && output != "-" &&
      (!std::filesystem::exists(status) || std::filesystem::is_regular_file(status));
  if (!to_file) {
    if (resume) {
      throw InvalidArgument("--resume continues a run journaled next to its -o file; give -o");
    }
    return std::nullopt;
  }
  return std::filesystem::path(output + ".partial");
}

std::optional<std::string> interrupted_run(const std::filesystem::path& path, bool resume,
                                           std::string_view label, std::string_view unit) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) {
    if (resume) {
      std::cerr << label << ": no " << path.string() << " to resume; running from the first "
                << unit << "\n";
    }
    return std::nullopt;
  }
  if (!resume) {
    throw InvalidArgument(path.string() +
                          " holds an interrupted run: continue it with --resume, or delete it to "
                          "start over");
  }
  return read_text_file(path);
}

InvalidArgument settings_differ(const std::string& source, std::string_view had,
                                std::string_view want) {
  // "# settle COMMAND run: a=1 b=2" → {{"a", "1"}, {"b", "2"}}.
  auto fields = [](std::string_view line) {
    std::vector<std::pair<std::string, std::string>> out;
    const std::size_t colon = line.find(": ");
    line.remove_prefix(colon == std::string_view::npos ? line.size() : colon + 2);
    while (!line.empty()) {
      const std::size_t space = std::min(line.find(' '), line.size());
      const std::string_view f = line.substr(0, space);
      const std::size_t eq = f.find('=');
      out.emplace_back(std::string(f.substr(0, eq)),
                       eq == std::string_view::npos ? "" : std::string(f.substr(eq + 1)));
      line.remove_prefix(std::min(line.size(), space + 1));
    }
    return out;
  };
  const auto a = fields(had), b = fields(want);
  std::string diff;
  for (const auto& [key, value] : b) {
    std::string there = "(none)";
    for (const auto& [k, v] : a) {
      if (k == key) there = v;
    }
    if (there != value) {
      diff += (diff.empty() ? "" : "; ") + key + " " + (there.empty() ? "''" : there) + " there, " +
              (value.empty() ? "''" : value) + " here";
    }
  }
  if (diff.empty()) diff = "its settings line differs";
  return InvalidArgument(source + " is a run with other settings (" + diff +
                         "): resume with the same options, or delete it to start over");
}

Journal::Journal(std::filesystem::path path, std::size_t keep, std::string_view header)
    : path_(std::move(path)), holds_work_(keep > 0) {
  if (keep > 0) {
    std::error_code ec;
    std::filesystem::resize_file(path_, keep, ec);
    if (ec) throw IoError("cannot truncate '" + path_.string() + "': " + ec.message());
  }
  errno = 0;
  out_.open(path_, std::ios::binary | (keep > 0 ? std::ios::app : std::ios::trunc));
  if (!out_) fail(errno);
  if (keep == 0) write(header);
}

Journal::~Journal() {
  if (!holds_work_) remove();
}

void Journal::append(std::string_view text) {
  write(text);
  holds_work_ = true;
}

void Journal::remove() {
  out_.close();
  std::error_code ignored;
  std::filesystem::remove(path_, ignored);
}

void Journal::write(std::string_view text) {
  errno = 0;
  out_.write(text.data(), static_cast<std::streamsize>(text.size()));
  out_.flush();
  if (!out_) fail(errno);
}

void Journal::fail(int error) const {
  throw IoError("cannot write the run's journal '" + path_.string() + "'" +
                (error ? std::string(": ") + std::strerror(error) : std::string()));
}

}  // namespace settle::cli
