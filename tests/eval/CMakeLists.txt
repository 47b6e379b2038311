# The evaluation's quick mode end to end (tools/eval/run_eval.sh --quick): default.yaml under the
# four Table II conditions and the two localisation scenarios, 10 s each, into a temp dir. It
# fails when a run crashes or exits non-zero, when a report lacks a key the evaluation reads, or
# when the analysis cannot produce evaluation.md; it never fails on a bar or on timing (those
# are reported in the generated page only). Needs /usr/bin/python3 with numpy and matplotlib.
if(TARGET cinepilot)
  add_test(NAME Eval.Quick
           COMMAND bash ${PROJECT_SOURCE_DIR}/tools/eval/run_eval.sh --quick
                   --bin $<TARGET_FILE:cinepilot>
                   --out ${CMAKE_CURRENT_BINARY_DIR}/eval-quick
                   --markdown ${CMAKE_CURRENT_BINARY_DIR}/eval-quick/evaluation.md
           WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  # 77: run_eval.sh found no numpy/matplotlib for /usr/bin/python3.
  set_tests_properties(Eval.Quick PROPERTIES LABELS "eval" TIMEOUT 600 SKIP_RETURN_CODE 77)
endif()

# Sanitizer builds: CINEPILOT_TEST_TIMEOUT_SCALE (cmake/CinepilotHelpers.cmake).
cinepilot_scale_test_timeouts()
