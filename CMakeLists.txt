cmake_minimum_required(VERSION 3.25)
# The version is defined here and only here; settle --version and settle.__version__ read it.
project(settle VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
# Under add_subdirectory() the including project decides the build type, and settle builds its
# libraries only: tests, benchmarks, examples and the Python module default to off there.
if(PROJECT_IS_TOP_LEVEL AND NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(SETTLE_BUILD_TESTS "Build the GoogleTest suite" ${PROJECT_IS_TOP_LEVEL})
option(SETTLE_BUILD_BENCH "Build the Google Benchmark targets" ${PROJECT_IS_TOP_LEVEL})
option(SETTLE_BUILD_EXAMPLES "Build the numbered examples" ${PROJECT_IS_TOP_LEVEL})
option(SETTLE_BUILD_CLI "Build the settle command-line tool and settle-mock-robot" ${PROJECT_IS_TOP_LEVEL})
option(SETTLE_INSTALL "Generate the install rules and the CMake package" ${PROJECT_IS_TOP_LEVEL})
option(SETTLE_SANITIZE "Build with address and undefined-behaviour sanitizers (reports are fatal)" OFF)
option(SETTLE_SANITIZE_THREAD "Build with the thread sanitizer (scripts/check_tsan.sh)" OFF)
# BUILD_SHARED_LIBS (CMake's own switch, off by default) builds the libraries shared.

include(GNUInstallDirs)

# Every dependency is a Debian package (scripts/setup.sh installs them); nothing is downloaded.
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3 REQUIRED)
include(${PROJECT_SOURCE_DIR}/cmake/mujoco.cmake)  # MuJoCo (libmujoco-dev): target settle::mujoco

# Warnings are errors on our own targets only, never on the dependencies' headers.
function(settle_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow -Wconversion
                                           -Wno-sign-conversion -Werror)
endfunction()

# The sanitizer build of scripts/check_clang.sh: every report is fatal (-fno-sanitize-recover),
# and with clang the code is also instrumented for libFuzzer's coverage, so that one build
# serves the suite and the fuzz targets of tests/fuzz.
if(SETTLE_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all
                      -fno-omit-frame-pointer -g1)
  add_link_options(-fsanitize=address,undefined -fno-sanitize-recover=all)
  if(CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    add_compile_options(-fsanitize=fuzzer-no-link)
  endif()
endif()
if(SETTLE_SANITIZE_THREAD)
  if(SETTLE_SANITIZE)
    message(FATAL_ERROR "SETTLE_SANITIZE and SETTLE_SANITIZE_THREAD exclude each other")
  endif()
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer -g1)
  add_link_options(-fsanitize=thread)
endif()

configure_file(include/settle/version.hpp.in ${PROJECT_BINARY_DIR}/generated/settle/version.hpp @ONLY)

# settle::core: the algorithms. Eigen only, no I/O.
add_library(settle_core
  src/error.cpp
  src/mode.cpp
  src/shaper.cpp
  src/robustness.cpp
  src/design.cpp
  src/design_ei.cpp
  src/design_si.cpp
  src/pose_model.cpp
  src/trajectory.cpp src/trajectory_plan.cpp src/trajectory_shape.cpp
  src/streaming.cpp
  src/identify.cpp src/identify_window.cpp src/identify_estimate.cpp src/identify_modes.cpp
  src/identify_stops.cpp src/identify_fit.cpp src/identify_signal.cpp
  src/servo.cpp
  src/tune.cpp
)
add_library(settle::core ALIAS settle_core)
target_include_directories(settle_core PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/generated>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(settle_core PUBLIC Eigen3::Eigen)
# The public headers are C++20: a consumer compiles them at that standard at least.
target_compile_features(settle_core PUBLIC cxx_std_20)
settle_warnings(settle_core)

# settle::io: CSV and JSON readers and writers, and the calibration from a recorded log. No
# MuJoCo (tests/check_layers.sh): pose-model files, which check a physics model against its
# robot description, are settle::robot's (model_io.hpp).
add_library(settle_io src/io.cpp src/io_dataset.cpp src/trajectory_io.cpp src/calibration_log.cpp)
add_library(settle::io ALIAS settle_io)
target_link_libraries(settle_io PUBLIC settle_core PRIVATE nlohmann_json::nlohmann_json)
settle_warnings(settle_io)

# settle::robot: robot descriptions, kinematics, mass matrix, elastic modes (MuJoCo).
add_library(settle_robot src/robot.cpp src/data_dir.cpp src/physics_model.cpp src/physics_fit.cpp
                         src/model_command.cpp src/model_io.cpp)
add_library(settle::robot ALIAS settle_robot)
target_link_libraries(settle_robot PUBLIC settle_core settle_io PRIVATE settle::mujoco nlohmann_json::nlohmann_json
                                                              ${CMAKE_DL_LIBS})
# Where the robot descriptions are found at run time (data_dir(), src/data_dir.cpp): unless
# $SETTLE_DATA_DIR says otherwise, the installed share/settle relative to the library or
# executable holding the code, then the source tree's data/ for code run from the build tree
# (CMAKE_BINARY_DIR: the including project's build tree under add_subdirectory), then the
# configured install prefix.
file(RELATIVE_PATH _settle_bin_to_data "${CMAKE_INSTALL_FULL_BINDIR}" "${CMAKE_INSTALL_FULL_DATADIR}/settle")
file(RELATIVE_PATH _settle_lib_to_data "${CMAKE_INSTALL_FULL_LIBDIR}" "${CMAKE_INSTALL_FULL_DATADIR}/settle")
set_property(SOURCE src/data_dir.cpp PROPERTY COMPILE_DEFINITIONS
  SETTLE_SOURCE_DATA_DIR="${PROJECT_SOURCE_DIR}/data"
  SETTLE_BUILD_DIR="${CMAKE_BINARY_DIR}"
  SETTLE_INSTALL_DATA_DIR="${CMAKE_INSTALL_FULL_DATADIR}/settle"
  SETTLE_BIN_TO_DATA="${_settle_bin_to_data}"
  SETTLE_LIB_TO_DATA="${_settle_lib_to_data}")
settle_warnings(settle_robot)

# settle::twin: the time-domain digital twin.
add_library(settle_twin src/twin.cpp src/evaluation.cpp src/calibration.cpp)
add_library(settle::twin ALIAS settle_twin)
target_link_libraries(settle_twin PUBLIC settle_robot settle_io PRIVATE settle::mujoco)
settle_warnings(settle_twin)

# settle::robot_io: drivers for real arms (Dobot CR, Universal Robots) over POSIX sockets, the
# streaming loop, the feedback log and mock controllers. Core and io only: no MuJoCo code.
find_package(Threads REQUIRED)
add_library(settle_robot_io
  src/robot_io/fault.cpp
  src/robot_io/socket.cpp
  src/robot_io/dobot.cpp
  src/robot_io/ur.cpp
  src/robot_io/motion.cpp
  src/robot_io/feedback_log.cpp
  src/robot_io/mock.cpp
)
add_library(settle::robot_io ALIAS settle_robot_io)
target_link_libraries(settle_robot_io PUBLIC settle_core settle_io Threads::Threads)
settle_warnings(settle_robot_io)

foreach(_lib core io robot twin robot_io)
  # settle::<name> in the build tree (the ALIAS above) and in the installed package alike.
  set_target_properties(settle_${_lib} PROPERTIES EXPORT_NAME ${_lib} VERSION ${PROJECT_VERSION}
                        SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR})
endforeach()

if(SETTLE_BUILD_CLI)
  find_package(CLI11 REQUIRED)
  add_subdirectory(apps/settle)
  add_subdirectory(apps/mock_robot)
endif()

if(SETTLE_BUILD_TESTS)
  if(NOT SETTLE_BUILD_CLI)
    message(FATAL_ERROR "SETTLE_BUILD_TESTS needs SETTLE_BUILD_CLI: the suite runs the settle executable")
  endif()
  enable_testing()
  add_subdirectory(tests)
  # libFuzzer ships with clang only.
  if(CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    add_subdirectory(tests/fuzz)
  endif()
endif()
if(SETTLE_BUILD_BENCH)
  add_subdirectory(bench)
endif()

option(SETTLE_BUILD_PYTHON "Build the settle Python module (pybind11)" ${PROJECT_IS_TOP_LEVEL})
if(SETTLE_BUILD_PYTHON)
  add_subdirectory(python)
endif()
if(SETTLE_BUILD_EXAMPLES)
  add_subdirectory(examples)
endif()
if(SETTLE_INSTALL)
  include(${PROJECT_SOURCE_DIR}/cmake/install.cmake)
endif()
