magcal_add_gtest(NAME rm3100_test SOURCES emulator_test.cpp rm3100_test.cpp no_alloc_test.cpp
                 LIBS magcal_rm3100 magcal_test_counting_allocator
                 LABELS unit TIMEOUT 120)

# `magcal probe` end to end: the output format against the emulator, and the clear failure
# (exit 1, device named) on this machine, which has no SPI device.
if(TARGET magcal)
  set(_magcal_cli magcal)
elseif(TARGET magcal_probe_only)
  set(_magcal_cli magcal_probe_only)
endif()
if(_magcal_cli)
  add_test(NAME probe_emulator_output
           COMMAND $<TARGET_FILE:${_magcal_cli}> probe --emulator --samples 5 --cc 100 --tmrc 148)
  set_tests_properties(probe_emulator_output PROPERTIES LABELS "integration" TIMEOUT 30
    PASS_REGULAR_EXPRESSION "REVID +0x22.*BIST.*gain 38.00 LSB/uT.*\n +5 +0.026667.*5 samples, measured rate 150.00 Hz")
  add_test(NAME probe_missing_device_exits_1
           COMMAND sh -c "\"$0\" probe --spi /dev/spidev9.9 --drdy gpiochip9:4 2>&1; echo \"rc=$?\""
                   $<TARGET_FILE:${_magcal_cli}>)
  set_tests_properties(probe_missing_device_exits_1 PROPERTIES LABELS "integration" TIMEOUT 30
    PASS_REGULAR_EXPRESSION "cannot open SPI device /dev/spidev9.9: NOT_FOUND: No such file or directory \\(errno 2\\)\nrc=1")
  add_test(NAME probe_wrong_revid_exits_1
           COMMAND sh -c "\"$0\" probe --emulator --emulator-fault wrong-revid 2>&1; echo \"rc=$?\""
                   $<TARGET_FILE:${_magcal_cli}>)
  set_tests_properties(probe_wrong_revid_exits_1 PROPERTIES LABELS "integration" TIMEOUT 30
    PASS_REGULAR_EXPRESSION "WRONG_REVID: REVID read 0x21, expected 0x22.*rc=1")
  add_test(NAME probe_bad_mode_exits_2
           COMMAND sh -c "\"$0\" probe --emulator --mode 2 2>&1; echo \"rc=$?\"" $<TARGET_FILE:${_magcal_cli}>)
  set_tests_properties(probe_bad_mode_exits_2 PROPERTIES LABELS "integration" TIMEOUT 30
    PASS_REGULAR_EXPRESSION "rc=2")
endif()
