# Shared helpers: one place that sets warnings, language level and sanitizers per target.

# CINEPILOT_SANITIZE selects the sanitizer build (tools/check_sanitizers.sh drives both):
#   OFF (default)   no sanitizer
#   address         AddressSanitizer + UndefinedBehaviorSanitizer (ON is kept as an alias, it
#                   meant exactly this before the option took a value)
#   thread          ThreadSanitizer (cannot be combined with ASan; the runtime's stage threads,
#                   rings and snapshots are what it is for)
# The top-level CMakeLists.txt declares the cache entry with option(); a value given with -D
# survives that, and here it is re-typed as a string with its valid values.
if(NOT DEFINED CINEPILOT_SANITIZE)
  set(CINEPILOT_SANITIZE OFF)
endif()
if(DEFINED CACHE{CINEPILOT_SANITIZE})
  set_property(CACHE CINEPILOT_SANITIZE PROPERTY TYPE STRING)
  set_property(CACHE CINEPILOT_SANITIZE PROPERTY HELPSTRING
    "Sanitizer build: OFF, address (ASan + UBSan; ON is an alias) or thread (TSan)")
  set_property(CACHE CINEPILOT_SANITIZE PROPERTY STRINGS OFF address thread ON)
endif()
string(TOLOWER "${CINEPILOT_SANITIZE}" _cinepilot_sanitize)
if(_cinepilot_sanitize MATCHES "^(off|no|false|0|none|)$")
  set(CINEPILOT_SANITIZER_FLAGS "")
elseif(_cinepilot_sanitize MATCHES "^(on|yes|true|1|address|asan)$")
  set(CINEPILOT_SANITIZER_FLAGS -fsanitize=address,undefined)
elseif(_cinepilot_sanitize MATCHES "^(thread|tsan)$")
  set(CINEPILOT_SANITIZER_FLAGS -fsanitize=thread)
else()
  message(FATAL_ERROR "CINEPILOT_SANITIZE='${CINEPILOT_SANITIZE}': use OFF, address (or ON) or thread")
endif()
if(CINEPILOT_SANITIZER_FLAGS AND NOT CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  message(FATAL_ERROR "CINEPILOT_SANITIZE needs GCC or Clang (have ${CMAKE_CXX_COMPILER_ID})")
endif()
unset(_cinepilot_sanitize)

# CINEPILOT_TEST_TIMEOUT_SCALE multiplies every test's ctest TIMEOUT (tools/check_sanitizers.sh
# --timeout-scale: the instrumented builds run the simulator several times slower). ctest's own
# --timeout cannot do it: it only sets the limit of tests without a TIMEOUT property, and every
# cinepilot test has one. Applied by cinepilot_add_test and cinepilot_scale_test_timeouts.
set(CINEPILOT_TEST_TIMEOUT_SCALE 1 CACHE STRING "Multiplier (integer >= 1) for every test's TIMEOUT")
if(NOT CINEPILOT_TEST_TIMEOUT_SCALE MATCHES "^[1-9][0-9]*$")
  message(FATAL_ERROR "CINEPILOT_TEST_TIMEOUT_SCALE='${CINEPILOT_TEST_TIMEOUT_SCALE}': use an integer >= 1")
endif()
if(CINEPILOT_BUILD_FUZZERS AND NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "CINEPILOT_BUILD_FUZZERS needs Clang (libFuzzer): CC=clang-14 CXX=clang++-14")
endif()

function(cinepilot_target_defaults target)
  target_compile_features(${target} PUBLIC cxx_std_20)
  if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
    target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic)
    if(CINEPILOT_SANITIZER_FLAGS)
      # PUBLIC, so every executable linking a module library gets the runtime linked in.
      target_compile_options(${target} PUBLIC ${CINEPILOT_SANITIZER_FLAGS} -fno-omit-frame-pointer)
      target_link_options(${target} PUBLIC ${CINEPILOT_SANITIZER_FLAGS})
    endif()
    if(CINEPILOT_BUILD_FUZZERS)
      # Coverage instrumentation for libFuzzer in every cinepilot target; fuzz/ links the
      # fuzzer main (-fsanitize=fuzzer) into its own executables only.
      target_compile_options(${target} PRIVATE -fsanitize=fuzzer-no-link)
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
  if(CINEPILOT_SANITIZER_FLAGS STREQUAL "-fsanitize=thread")
    # OpenCV on the calling thread under TSan (tests/support/tsan_serial_opencv.cpp says why).
    find_package(OpenCV REQUIRED COMPONENTS core)
    target_sources(${target} PRIVATE ${PROJECT_SOURCE_DIR}/tests/support/tsan_serial_opencv.cpp)
    target_link_libraries(${target} PRIVATE opencv_core)
  endif()
  cinepilot_target_defaults(${target})
  include(GoogleTest)
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 300)
  endif()
  math(EXPR ARG_TIMEOUT "${ARG_TIMEOUT} * ${CINEPILOT_TEST_TIMEOUT_SCALE}")
  gtest_discover_tests(${target}
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
    PROPERTIES TIMEOUT ${ARG_TIMEOUT} LABELS "${module};${ARG_LABELS}"
    DISCOVERY_TIMEOUT 60)
endfunction()

# cinepilot_scale_test_timeouts(): multiplies the TIMEOUT of the tests that add_test() defined in
# the current directory by CINEPILOT_TEST_TIMEOUT_SCALE (cinepilot_add_test scales its own).
# Call it at the end of every tests/ CMakeLists.txt that uses add_test.
function(cinepilot_scale_test_timeouts)
  if(CINEPILOT_TEST_TIMEOUT_SCALE EQUAL 1)
    return()
  endif()
  get_property(tests DIRECTORY PROPERTY TESTS)
  foreach(t IN LISTS tests)
    get_test_property(${t} TIMEOUT timeout)
    if(timeout)
      math(EXPR timeout "${timeout} * ${CINEPILOT_TEST_TIMEOUT_SCALE}")
      set_tests_properties(${t} PROPERTIES TIMEOUT ${timeout})
    endif()
  endforeach()
endfunction()

# Adds a subdirectory only if it has a CMakeLists.txt, so modules can land one at a time.
macro(cinepilot_optional_subdirectory dir)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endmacro()
