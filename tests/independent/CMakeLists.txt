# The independent test set (README.md here): stereo pairs and LED calibration
# samples generated from our own rigs, renderer and arm errors, run through
# the real tdh-vision locate and tdh-calib solve. `measure.sh` prints the full
# tables; the ctest runs the short set (--quick) and checks what must hold on
# any honest detector and solver. The short set costs about 40 s of one core
# (17 pairs, 3 calibration sets of 11 solves); the timeout leaves room for a
# shared, loaded machine.
set(independent_args
  ${CMAKE_CURRENT_SOURCE_DIR}/measure.py --quick
  --vision $<TARGET_FILE:tdh-vision> --calib $<TARGET_FILE:tdh-calib>)

# No tool crashes or prints garbage on any input of the set.
add_test(NAME independent.no_crash COMMAND /usr/bin/python3 ${independent_args} --check crash)
set_tests_properties(independent.no_crash PROPERTIES LABELS independent TIMEOUT 900)

# Every result within 15 mm of the truth or refused, no pipe on a frame
# without one, no NaN from a solved model. It was disabled from 7d755f4 until
# the 3-D diameter check was tightened to 6 %: a right camera turned 1 deg
# about its vertical axis after the model was made (the epipolar rows still
# agree) gave a grab point 238 mm off at confidence 0.83; it is now refused by
# its diameter. The full set (`measure.sh`) still has one result over 15 mm,
# a 60.3 mm pipe 22 mm off (tests/independent/README.md). The box's proposed
# model within 1.10 times the best candidate's error on the true positions:
# over 10 held-out blocks and at 3 standard errors the backlash set's
# proposal was 1.45 times the SDLT's.
add_test(NAME independent.must_hold COMMAND /usr/bin/python3 ${independent_args} --check all)
set_tests_properties(independent.must_hold PROPERTIES LABELS independent TIMEOUT 900)
