#pragma once
// The journal of a long run written to a file (settle calibrate, settle evaluate): OUTPUT.partial
// holds the run's settings on its first line ("# settle COMMAND run: key=value …"), then each
// finished unit of work in run order, flushed as it finishes, so that an interrupted run keeps
// it; `--resume` reads it back and runs the rest. The output itself is written once, at the
// end, atomically, and the journal removed. What a unit's lines are is the command's own.

#include <cstddef>
#include <filesystem>
#include <fstream>
#include <optional>
#include <string>
#include <string_view>

#include "settle/error.hpp"

namespace settle::cli {

/// Where a run whose result goes to `output` journals: OUTPUT.partial, or nothing when the
/// result goes to stdout (empty or "-") or to something that is not a regular file (a device,
/// a FIFO). Throws InvalidArgument when `resume` asks to continue a run without a journal.
std::optional<std::filesystem::path> journal_path(const std::string& output, bool resume);

/// The text of the interrupted run journaled at `path`, or nothing when there is none (then,
/// with `resume`, a note on stderr, "LABEL: no PATH to resume; running from the first UNIT").
/// Throws InvalidArgument when there is one and `resume` is false: a journal is never
/// overwritten without it; IoError when it cannot be read.
std::optional<std::string> interrupted_run(const std::filesystem::path& path, bool resume,
                                           std::string_view label, std::string_view unit);

/// The refusal to resume the journal `source` whose settings line `had` differs from this run's
/// `want` (both "# settle COMMAND run: key=value …"): an InvalidArgument naming every setting
/// that differs ("seed 1 there, 9 here").
InvalidArgument settings_differ(const std::string& source, std::string_view had,
                                std::string_view want);

/// Appends to a journal, each append flushed before it returns. Throws IoError naming the
/// journal and the reason when it cannot be opened or written. A journal that holds no
/// finished work when it is destroyed (a run refused or failed before its first unit) is
/// deleted, so that it does not stand in the way of the next run.
class Journal {
 public:
  /// Opens the journal at `path` keeping its first `keep` bytes, the finished work of an
  /// interrupted run; with `keep` 0 a new journal, truncating any file there, that starts with
  /// `header` (the settings line and whatever precedes the first unit).
  Journal(std::filesystem::path path, std::size_t keep, std::string_view header);
  Journal(const Journal&) = delete;
  Journal& operator=(const Journal&) = delete;
  ~Journal();
  /// Appends a finished unit's text and flushes it.
  void append(std::string_view text);
  /// Closes and deletes the journal (the run's output is complete).
  void remove();

 private:
  void write(std::string_view text);
  [[noreturn]] void fail(int error) const;
  std::filesystem::path path_;
  std::ofstream out_;
  bool holds_work_ = false;
};

}  // namespace settle::cli
