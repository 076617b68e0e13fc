# tdh-calib as a user runs it: the real binary on generated data and on bad
# files (exit status, message naming file and line, nothing written).
set(calib_cli_cases synth_solve_eval bad_samples degenerate failed_solve_keeps_model usage bad_model bad_scenario
  affine choice_and_reference study)
foreach(case IN LISTS calib_cli_cases)
  add_test(NAME calib_cli.${case}
    COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/calib_cli_test.py $<TARGET_FILE:tdh-calib> ${TDH_SOURCE_DIR} ${case})
  set_tests_properties(calib_cli.${case} PROPERTIES LABELS integration TIMEOUT 120)
endforeach()
