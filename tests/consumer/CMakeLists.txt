# A program that uses settle the way another project does: through the installed CMake package
# (find_package, the default) or with settle's source tree inside its own build
# (-DSETTLE_SOURCE_DIR=path: add_subdirectory). tests/package.sh builds and runs it both ways.
cmake_minimum_required(VERSION 3.25)
project(settle_consumer LANGUAGES CXX)

set(SETTLE_SOURCE_DIR "" CACHE PATH "settle's source tree, to build it with add_subdirectory")
if(SETTLE_SOURCE_DIR)
  # EXCLUDE_FROM_ALL: only the libraries this program links are built.
  add_subdirectory(${SETTLE_SOURCE_DIR} settle EXCLUDE_FROM_ALL)
else()
  find_package(settle 0.1 CONFIG REQUIRED)
endif()

add_executable(settle_consumer main.cpp)
target_link_libraries(settle_consumer PRIVATE settle::core settle::robot)
