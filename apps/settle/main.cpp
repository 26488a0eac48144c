// settle: input shaping that makes robot arms stop dead. See `settle --help`.

#include <CLI/CLI.hpp>
#include <cerrno>
#include <cstring>
#include <exception>
#include <filesystem>
#include <functional>
#include <iostream>
#include <new>
#include <string>

#include "cli.hpp"
#include "settle/error.hpp"
#include "settle/robot_io/fault.hpp"
#include "settle/version.hpp"

namespace {

// One line on stderr: "settle: <kind>: <message>", line breaks in the message flattened.
int report(const char* kind, std::string message, int code) {
  for (char& c : message) {
    if (c == '\n' || c == '\r') c = ' ';
  }
  std::cerr << "settle: " << kind << ": " << message << '\n';
  return code;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace settle::cli;
  CLI::App app{
      "settle: suppress the residual vibration of robot arms with input shaping.\n"
      "Exit codes: 0 ok, 1 internal failure, 2 bad usage, 3 bad input data or output that\n"
      "cannot be written, 4 no result, 5 robot fault (nothing sent), 6 motion started and\n"
      "stopped."};
  app.set_version_flag("--version", std::string("settle ") + settle::kVersion);
  app.require_subcommand(1);
  register_design(app);
  register_sensitivity(app);
  register_fit(app);
  register_predict(app);
  register_modes(app);
  register_simulate(app);
  register_shape(app);
  register_trajectory(app);
  register_evaluate(app);
  register_demo(app);
  register_calibrate(app);
  register_identify(app);
  register_run(app);
  register_record(app);
  register_tune(app);
  try {
    // CLI11 answers "A subcommand is required" to `settle bogus` and `settle --nope`: name the
    // word instead.
    if (argc > 1) {
      const std::string first = argv[1];
      std::string names;
      bool known = first == "-h" || first == "--help" || first == "--version";
      const CLI::App& root = app;
      for (const CLI::App* c : root.get_subcommands(std::function<bool(const CLI::App*)>{})) {
        names += (names.empty() ? "" : ", ") + c->get_name();
        known = known || c->get_name() == first;
      }
      if (!known) {
        throw settle::InvalidArgument(
            (first.rfind('-', 0) == 0 ? "unknown option '" : "unknown command '") + first +
            "'; settle takes a command first: " + names + " (settle --help)");
      }
    }
    app.parse(argc, argv);
    // Output written by a command straight to std::cout must have got through too.
    errno = 0;
    flush_stdout();
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    // CLI11's own words for the option, on one line like every other error.
    return report("error", std::string(e.what()) + " (see --help)", kBadUsage);
  } catch (const settle::robot_io::RobotError& e) {
    return report(("robot " + std::string(settle::robot_io::to_string(e.kind()))).c_str(), e.what(),
                  e.motion_sent() ? kMotionStopped : kRobotFault);
  } catch (const settle::InvalidArgument& e) {
    return report("error", e.what(), kBadUsage);
  } catch (const settle::InvalidData& e) {
    return report("bad input", e.what(), kBadInput);
  } catch (const settle::IoError& e) {
    return report("bad input", e.what(), kBadInput);
  } catch (const settle::NoResult& e) {
    return report("no result", e.what(), kNoResult);
  } catch (const std::filesystem::filesystem_error& e) {
    // A path the user gave that cannot be created, read or written.
    const std::string path = e.path1().string();
    return report("bad input",
                  (path.empty() ? std::string() : "'" + path + "': ") + e.code().message(),
                  kBadInput);
  } catch (const std::bad_alloc&) {
    return report("failed", "out of memory (a size given on the command line is too large?)",
                  kFailure);
  } catch (const std::exception& e) {
    return report("internal error", e.what(), kFailure);
  } catch (...) {
    return report("internal error", "unknown exception", kFailure);
  }
  return kOk;
}
