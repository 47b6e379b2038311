# Shared helpers: one place that sets warnings, language level and sanitizers per target.

function(cinepilot_target_defaults target)
  target_compile_features(${target} PUBLIC cxx_std_20)
  if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
    target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic)
    if(CINEPILOT_SANITIZE)
      target_compile_options(${target} PUBLIC -fsanitize=address,undefined -fno-omit-frame-pointer)
      target_link_options(${target} PUBLIC -fsanitize=address,undefined)
    endif()
  endif()
endfunction()

# cinepilot_add_library(<module> SOURCES ... DEPS ...)
# Defines cinepilot_<module> with alias cinepilot::<module>.
function(cinepilot_add_library module)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;PRIVATE_DEPS" ${ARGN})
  set(target cinepilot_${module})
  add_library(${target} ${ARG_SOURCES})
  add_library(cinepilot::${module} ALIAS ${target})
  target_include_directories(${target} PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
    $<INSTALL_INTERFACE:include>)
  target_link_libraries(${target} PUBLIC ${ARG_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  set_target_properties(${target} PROPERTIES POSITION_INDEPENDENT_CODE ON)
  cinepilot_target_defaults(${target})
  set_property(GLOBAL APPEND PROPERTY CINEPILOT_LIBRARIES ${target})
endfunction()

# cinepilot_add_test(<module> <name> [LIBS ...] [LABELS ...])
# Adds tests/<module>/<name>_test.cpp as an executable linked with GTest and registers it.
function(cinepilot_add_test module name)
  cmake_parse_arguments(ARG "" "TIMEOUT" "LIBS;LABELS;SOURCES" ${ARGN})
  set(target ${module}_${name}_test)
  add_executable(${target} ${CMAKE_CURRENT_SOURCE_DIR}/${name}_test.cpp ${ARG_SOURCES})
  target_link_libraries(${target} PRIVATE ${ARG_LIBS} GTest::gtest GTest::gtest_main)
  cinepilot_target_defaults(${target})
  include(GoogleTest)
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 300)
  endif()
  gtest_discover_tests(${target}
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
    PROPERTIES TIMEOUT ${ARG_TIMEOUT} LABELS "${module};${ARG_LABELS}"
    DISCOVERY_TIMEOUT 60)
endfunction()

# Adds a subdirectory only if it has a CMakeLists.txt, so modules can land one at a time.
macro(cinepilot_optional_subdirectory dir)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endmacro()
