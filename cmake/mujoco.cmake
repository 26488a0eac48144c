# Finds MuJoCo and provides the target settle::mujoco.
#
# Debian's libmujoco-dev ships a CMake config (target mujoco::mujoco), but its interface
# include directories name /usr/include/libqhull_r/, which exists only if libqhull-dev is also
# installed, and CMake refuses a target with a missing include directory. MuJoCo's public
# headers do not include qhull, so the missing directory is dropped. Without a config the
# library and headers are searched directly.
find_package(mujoco CONFIG QUIET)
if(TARGET mujoco::mujoco)
  get_target_property(_settle_mujoco_includes mujoco::mujoco INTERFACE_INCLUDE_DIRECTORIES)
  set(_settle_existing "")
  foreach(_dir IN LISTS _settle_mujoco_includes)
    if(EXISTS "${_dir}")
      list(APPEND _settle_existing "${_dir}")
    endif()
  endforeach()
  set_target_properties(mujoco::mujoco PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_settle_existing}")
  add_library(settle::mujoco INTERFACE IMPORTED)
  target_link_libraries(settle::mujoco INTERFACE mujoco::mujoco)
  # The library file, for tests/check_layers.sh.
  set(SETTLE_MUJOCO_LIBRARY_FILE "$<TARGET_FILE:mujoco::mujoco>")
else()
  find_path(MUJOCO_INCLUDE_DIR mujoco/mujoco.h REQUIRED)
  find_library(MUJOCO_LIBRARY NAMES mujoco REQUIRED)
  add_library(settle::mujoco UNKNOWN IMPORTED)
  set_target_properties(settle::mujoco PROPERTIES
    IMPORTED_LOCATION "${MUJOCO_LIBRARY}"
    INTERFACE_INCLUDE_DIRECTORIES "${MUJOCO_INCLUDE_DIR}")
  set(SETTLE_MUJOCO_LIBRARY_FILE "${MUJOCO_LIBRARY}")
endif()
message(STATUS "settle: MuJoCo ${mujoco_VERSION} found")
