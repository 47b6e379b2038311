# runtime: the only module that knows about threads. It holds the lock-free plumbing
# (spsc_ring.hpp, snapshot.hpp, clock.hpp are header-only), the systemd integration, and the
# pipeline stages.
#
# To add sources (e.g. the pipeline threads), append them to CINEPILOT_RUNTIME_SOURCES and the
# modules they use to CINEPILOT_RUNTIME_DEPS; keep the systemd block below as it is.
set(CINEPILOT_RUNTIME_SOURCES
  systemd_notify.cpp
  app_config.cpp
  pipeline.cpp
  report.cpp
)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
find_package(yaml-cpp REQUIRED)
find_package(nlohmann_json REQUIRED)
set(CINEPILOT_RUNTIME_DEPS
  cinepilot::core
  cinepilot::mapping
  cinepilot::planning
  cinepilot::vision
  cinepilot::control
  cinepilot::sim
  Threads::Threads
)

cinepilot_add_library(runtime
  SOURCES ${CINEPILOT_RUNTIME_SOURCES}
  DEPS ${CINEPILOT_RUNTIME_DEPS}
  PRIVATE_DEPS ${OpenCV_LIBS} yaml-cpp nlohmann_json::nlohmann_json)

# libsystemd (sd_notify, sd_watchdog_enabled). Optional: without it the notify calls are
# no-ops and runtime::systemdSupportCompiled() returns false.
find_package(PkgConfig QUIET)
if(PkgConfig_FOUND)
  pkg_check_modules(SYSTEMD QUIET libsystemd)
endif()
if(SYSTEMD_FOUND)
  message(STATUS "cinepilot: libsystemd ${SYSTEMD_VERSION} found; sd_notify enabled")
  target_compile_definitions(cinepilot_runtime PRIVATE CINEPILOT_HAVE_SYSTEMD=1)
  target_include_directories(cinepilot_runtime PRIVATE ${SYSTEMD_INCLUDE_DIRS})
  # Full library path rather than the PkgConfig:: imported target, so the exported
  # cinepilot::runtime needs no pkg-config at the consumer.
  target_link_libraries(cinepilot_runtime PRIVATE ${SYSTEMD_LINK_LIBRARIES})
else()
  message(STATUS "cinepilot: libsystemd not found; sd_notify calls compile to no-ops")
  target_compile_definitions(cinepilot_runtime PRIVATE CINEPILOT_HAVE_SYSTEMD=0)
endif()
