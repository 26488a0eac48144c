// data_dir(): where the robot descriptions are found at run time, in the build tree and once
// installed (moved with its prefix or not).
#include <dlfcn.h>

#include <cstdlib>
#include <filesystem>
#include <string_view>
#include <system_error>
#include <vector>

#include "settle/robot.hpp"

#if !defined(SETTLE_SOURCE_DATA_DIR) || !defined(SETTLE_BUILD_DIR) ||    \
    !defined(SETTLE_INSTALL_DATA_DIR) || !defined(SETTLE_BIN_TO_DATA) || \
    !defined(SETTLE_LIB_TO_DATA)
#error "the build defines the SETTLE_*_DATA_DIR paths of data_dir.cpp (CMakeLists.txt)"
#endif

namespace settle {

namespace {

namespace fs = std::filesystem;

bool has_robots(const fs::path& dir) {
  std::error_code ec;
  return fs::is_directory(dir / "robots", ec);
}

fs::path canonical_or_empty(const fs::path& p) {
  std::error_code ec;
  fs::path c = fs::canonical(p, ec);
  return ec ? fs::path{} : c;
}

// The files that hold this code: the shared library it was built into (dladdr), and the
// running executable, which holds it when it was linked statically. dladdr names the main
// program by its argv[0], which may be relative to a directory long left, so only an absolute
// name is taken; /proc/self/exe is exact and has its symbolic links resolved.
std::vector<fs::path> code_locations() {
  std::vector<fs::path> out;
  Dl_info info{};
  if (dladdr(reinterpret_cast<const void*>(&code_locations), &info) != 0 &&
      info.dli_fname != nullptr && info.dli_fname[0] == '/') {
    if (fs::path p = canonical_or_empty(info.dli_fname); !p.empty()) out.push_back(p);
  }
  if (fs::path exe = canonical_or_empty("/proc/self/exe"); !exe.empty()) out.push_back(exe);
  return out;
}

bool is_within(const fs::path& p, const fs::path& dir) {
  const fs::path rel = p.lexically_relative(dir);
  return !rel.empty() && *rel.begin() != "..";
}

}  // namespace

std::filesystem::path data_dir() {
  if (const char* env = std::getenv("SETTLE_DATA_DIR"); env != nullptr && *env != '\0') {
    return env;
  }
  const auto locations = code_locations();
  // Installed: share/settle at the install layout's place relative to lib/ or bin/, wherever
  // the prefix is now; or, for the Python package (pip install), its own settle/data beside
  // the extension module.
  if (!locations.empty() && locations.front() != locations.back()) {
    if (const fs::path dir = locations.front().parent_path() / "data"; has_robots(dir)) return dir;
  }
  for (const fs::path& file : locations) {
    for (const std::string_view rel :
         {std::string_view(SETTLE_LIB_TO_DATA), std::string_view(SETTLE_BIN_TO_DATA)}) {
      const fs::path dir = (file.parent_path() / rel).lexically_normal();
      if (has_robots(dir)) return dir;
    }
  }
  // In the build tree (the including project's, under add_subdirectory): the source tree's
  // data, even if an older copy is installed under the configured prefix.
  const fs::path source = SETTLE_SOURCE_DATA_DIR;
  const fs::path build = canonical_or_empty(SETTLE_BUILD_DIR);
  for (const fs::path& file : locations) {
    if (!build.empty() && is_within(file, build) && has_robots(source)) return source;
  }
  // Linked statically into a program outside the prefix: the prefix it was configured for.
  if (const fs::path installed = SETTLE_INSTALL_DATA_DIR; has_robots(installed)) return installed;
  return source;
}

}  // namespace settle
