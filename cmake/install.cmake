# Install rules and the CMake package: `cmake --install build --prefix P` lays out
#   P/bin/settle, P/bin/settle-mock-robot            the command-line tools
#   P/include/settle/...                             the public headers (version.hpp included)
#   P/lib/libsettle_{core,io,robot,twin,robot_io}    static, or shared with BUILD_SHARED_LIBS
#   P/lib/cmake/settle/                              settleConfig.cmake, version, targets
#   P/share/settle/robots/                           the robot descriptions (data_dir())
# and a consumer writes find_package(settle CONFIG REQUIRED) and links settle::core, ...
include(CMakePackageConfigHelpers)

set(SETTLE_INSTALL_CMAKEDIR "${CMAKE_INSTALL_LIBDIR}/cmake/settle" CACHE STRING
    "Where settleConfig.cmake is installed, relative to the prefix")

install(TARGETS settle_core settle_io settle_robot settle_twin settle_robot_io
        EXPORT settleTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
        RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR}
        INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(DIRECTORY include/settle DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}
        FILES_MATCHING PATTERN "*.hpp")
install(FILES ${PROJECT_BINARY_DIR}/generated/settle/version.hpp
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/settle)
install(DIRECTORY data/robots DESTINATION ${CMAKE_INSTALL_DATADIR}/settle
        FILES_MATCHING PATTERN "*.json" PATTERN "*.xml")

if(SETTLE_BUILD_CLI)
  install(TARGETS settle_cli settle_mock_robot RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  if(BUILD_SHARED_LIBS)
    # The installed tools find the installed libraries relative to themselves: a moved prefix
    # keeps working.
    file(RELATIVE_PATH _settle_bin_to_lib "${CMAKE_INSTALL_FULL_BINDIR}" "${CMAKE_INSTALL_FULL_LIBDIR}")
    set_target_properties(settle_cli settle_mock_robot PROPERTIES
                          INSTALL_RPATH "$ORIGIN/${_settle_bin_to_lib}")
  endif()
endif()

install(EXPORT settleTargets NAMESPACE settle:: DESTINATION ${SETTLE_INSTALL_CMAKEDIR})
# The static libraries' link lines name settle::mujoco, the imported target cmake/mujoco.cmake
# makes: the package ships that file so that its config can make it again.
if(BUILD_SHARED_LIBS)
  set(SETTLE_SHARED ON)
else()
  set(SETTLE_SHARED OFF)
endif()
configure_package_config_file(cmake/settleConfig.cmake.in
                              ${PROJECT_BINARY_DIR}/package/settleConfig.cmake
                              INSTALL_DESTINATION ${SETTLE_INSTALL_CMAKEDIR}
                              PATH_VARS CMAKE_INSTALL_DATADIR)
# 0.x: a minor release may change the API, so only the same MAJOR.MINOR is compatible.
write_basic_package_version_file(${PROJECT_BINARY_DIR}/package/settleConfigVersion.cmake
                                 COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/package/settleConfig.cmake
              ${PROJECT_BINARY_DIR}/package/settleConfigVersion.cmake
              cmake/mujoco.cmake
        DESTINATION ${SETTLE_INSTALL_CMAKEDIR})
