find_package(yaml-cpp REQUIRED)

# SuiteSparse CHOLMOD (Debian: libsuitesparse-dev, headers in /usr/include/suitesparse).
find_path(CHOLMOD_INCLUDE_DIR cholmod.h PATH_SUFFIXES suitesparse REQUIRED)
find_library(CHOLMOD_LIBRARY NAMES cholmod REQUIRED)
find_library(SUITESPARSE_CONFIG_LIBRARY NAMES suitesparseconfig)

cinepilot_add_library(planning
  SOURCES
    smoothness.cpp
    shot_quality.cpp
    obstacle.cpp
    occlusion.cpp
    speed_limit.cpp
    actor_standoff.cpp
    planning_problem.cpp
    cholmod_solver.cpp
    trajectory_planner.cpp
    planner_config_yaml.cpp
  DEPS cinepilot::core Eigen3::Eigen
  PRIVATE_DEPS yaml-cpp ${CHOLMOD_LIBRARY} ${SUITESPARSE_CONFIG_LIBRARY})
target_include_directories(cinepilot_planning PRIVATE ${CHOLMOD_INCLUDE_DIR})
