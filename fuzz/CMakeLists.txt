# libFuzzer targets (-DCINEPILOT_BUILD_FUZZERS=ON, Clang only; tools/fuzz.sh builds them in
# build-fuzz/ with -fsanitize=fuzzer,address,undefined and runs them).
#
# Adding a target is one file: fuzz/<name>_fuzz.cpp defining LLVMFuzzerTestOneInput, whose
# first lines declare what it links and where its seeds come from:
#
#   // fuzz-libs: cinepilot::drivers
#   // fuzz-seeds: tests/drivers/data/*.pcap fuzz/corpus/<name>
#
# `fuzz-libs` are CMake targets; when one of them does not exist in this tree (a module that
# has not landed yet), the target is skipped with a status message. `fuzz-seeds` are paths or
# globs relative to the project root (files, or directories whose files are all seeds), plus
# fuzz/corpus/<name>/ when it exists, plus the output of fuzz/<name>_seeds.cpp when that
# generator exists (see below). The target is fuzz_<name>; its seed list is written to
# <build>/fuzz/fuzz_<name>.seeds (one absolute path a line: files, or directories whose files
# are all seeds) for tools/fuzz.sh.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "CINEPILOT_BUILD_FUZZERS needs Clang (libFuzzer); configure with "
                      "CXX=clang++-14 CC=clang-14, as tools/fuzz.sh does")
endif()

set(CINEPILOT_FUZZERS "")
file(GLOB _fuzz_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_fuzz.cpp)
list(SORT _fuzz_sources)
foreach(_src IN LISTS _fuzz_sources)
  get_filename_component(_file ${_src} NAME)
  string(REGEX REPLACE "_fuzz\\.cpp$" "" _name ${_file})
  set(_target fuzz_${_name})
  file(STRINGS ${_src} _libs_line REGEX "^// fuzz-libs:" LIMIT_COUNT 1)
  file(STRINGS ${_src} _seeds_line REGEX "^// fuzz-seeds:" LIMIT_COUNT 1)
  # Optional: `// fuzz-max-len: N` raises the input size limit (default 16 KiB in fuzz.sh) for
  # formats whose smallest valid file is larger (a ROS bag carries every message definition).
  file(STRINGS ${_src} _max_len_line REGEX "^// fuzz-max-len:" LIMIT_COUNT 1)
  string(REGEX REPLACE "^// fuzz-max-len:[ ]*" "" _max_len "${_max_len_line}")
  string(REGEX REPLACE "^// fuzz-libs:[ ]*" "" _libs "${_libs_line}")
  string(REGEX REPLACE "^// fuzz-seeds:[ ]*" "" _seeds "${_seeds_line}")
  separate_arguments(_libs UNIX_COMMAND "${_libs}")
  separate_arguments(_seeds UNIX_COMMAND "${_seeds}")

  set(_missing "")
  foreach(_lib IN LISTS _libs)
    if(NOT TARGET ${_lib})
      list(APPEND _missing ${_lib})
    endif()
  endforeach()
  if(_missing)
    message(STATUS "cinepilot: fuzzer ${_target} skipped (no target ${_missing} in this tree)")
    continue()
  endif()

  add_executable(${_target} ${_src})
  target_link_libraries(${_target} PRIVATE ${_libs})
  cinepilot_target_defaults(${_target})
  # The libraries carry -fsanitize=fuzzer-no-link (coverage) from cinepilot_target_defaults;
  # the fuzzer itself links libFuzzer's main.
  target_compile_options(${_target} PRIVATE -fsanitize=fuzzer)
  target_link_options(${_target} PRIVATE -fsanitize=fuzzer)

  set(_seed_files "")
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${_name})
    list(APPEND _seeds fuzz/corpus/${_name})
  endif()
  foreach(_pattern IN LISTS _seeds)
    set(_abs ${PROJECT_SOURCE_DIR}/${_pattern})
    if(IS_DIRECTORY ${_abs})
      file(GLOB_RECURSE _found CONFIGURE_DEPENDS ${_abs}/*)
    else()
      file(GLOB _found CONFIGURE_DEPENDS ${_abs})
    endif()
    list(APPEND _seed_files ${_found})
  endforeach()
  # fuzz/<name>_seeds.cpp, when present, is a program that writes generated seeds into the
  # directory it is given (seeds too big or too binary to commit); it runs after the fuzzer
  # is built, and its directory is listed in the seed file for tools/fuzz.sh to expand.
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${_name}_seeds.cpp)
    set(_gen_dir ${CMAKE_CURRENT_BINARY_DIR}/generated-seeds/${_target})
    add_executable(${_target}_seeds ${CMAKE_CURRENT_SOURCE_DIR}/${_name}_seeds.cpp)
    target_link_libraries(${_target}_seeds PRIVATE ${_libs})
    cinepilot_target_defaults(${_target}_seeds)
    add_dependencies(${_target} ${_target}_seeds)
    add_custom_command(TARGET ${_target} POST_BUILD
      COMMAND ${CMAKE_COMMAND} -E make_directory ${_gen_dir}
      # A leak report from the generator's exit (system libraries' statics) must not fail
      # the build; the generator is a build tool, not a fuzz target.
      COMMAND ${CMAKE_COMMAND} -E env ASAN_OPTIONS=detect_leaks=0
              $<TARGET_FILE:${_target}_seeds> ${_gen_dir}
      COMMENT "Writing generated seeds of ${_target}")
    list(APPEND _seed_files ${_gen_dir})
  endif()
  list(REMOVE_DUPLICATES _seed_files)
  list(JOIN _seed_files "\n" _seed_text)
  file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/${_target}.seeds "${_seed_text}\n")
  if(_max_len MATCHES "^[0-9]+$")
    file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/${_target}.max_len "${_max_len}\n")
  else()
    file(REMOVE ${CMAKE_CURRENT_BINARY_DIR}/${_target}.max_len)
  endif()
  list(LENGTH _seed_files _seed_count)
  message(STATUS "cinepilot: fuzzer ${_target} (${_seed_count} seed files)")
  list(APPEND CINEPILOT_FUZZERS ${_target})
endforeach()

# Convenience target and the list tools/fuzz.sh reads.
add_custom_target(fuzzers)
if(CINEPILOT_FUZZERS)
  add_dependencies(fuzzers ${CINEPILOT_FUZZERS})
endif()
list(JOIN CINEPILOT_FUZZERS "\n" _fuzzer_list)
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/fuzzers.txt "${_fuzzer_list}\n")
