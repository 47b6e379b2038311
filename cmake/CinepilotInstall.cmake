# Install headers and the module libraries with an exported cinepilot:: namespace, so that
# find_package(cinepilot) consumers get the same targets add_subdirectory consumers do.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
get_property(_cinepilot_libs GLOBAL PROPERTY CINEPILOT_LIBRARIES)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/include/cinepilot DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
foreach(_lib IN LISTS _cinepilot_libs)
  string(REPLACE "cinepilot_" "" _export_name ${_lib})
  set_target_properties(${_lib} PROPERTIES EXPORT_NAME ${_export_name})
endforeach()
if(_cinepilot_libs)
  install(TARGETS ${_cinepilot_libs} EXPORT cinepilotTargets
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
  install(EXPORT cinepilotTargets NAMESPACE cinepilot:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/cinepilot)
endif()
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/cinepilotConfig.cmake.in
"@PACKAGE_INIT@\ninclude(CMakeFindDependencyMacro)\nfind_dependency(Eigen3 NO_MODULE)\nfind_dependency(Threads)\nfind_dependency(OpenCV)\nfind_dependency(spdlog)\nfind_dependency(yaml-cpp)\ninclude(\"\${CMAKE_CURRENT_LIST_DIR}/cinepilotTargets.cmake\")\n")
configure_package_config_file(${CMAKE_CURRENT_BINARY_DIR}/cinepilotConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/cinepilotConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/cinepilot)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/cinepilotConfigVersion.cmake
  COMPATIBILITY SameMajorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/cinepilotConfig.cmake
  ${CMAKE_CURRENT_BINARY_DIR}/cinepilotConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/cinepilot)
