# Manual pages, generated at build time with help2man from the programs' own --help, so they can
# never disagree with the binaries; the *.h2m files add what --help cannot say (files, environment,
# exit codes, see also).
find_program(MAGCAL_HELP2MAN help2man)
if(NOT MAGCAL_HELP2MAN)
  message(STATUS "magcal: help2man not found (tools/install-deps.sh); no manual pages are built")
  return()
endif()
set(_man_pages)
if(TARGET magcal)
  add_custom_command(
    OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/magcal.1
    COMMAND ${MAGCAL_HELP2MAN} --no-info --section=1
            "--name=on-orbit magnetometer calibration, ground tools"
            --include=${CMAKE_CURRENT_SOURCE_DIR}/magcal.h2m
            --output=${CMAKE_CURRENT_BINARY_DIR}/magcal.1 $<TARGET_FILE:magcal>
    DEPENDS magcal ${CMAKE_CURRENT_SOURCE_DIR}/magcal.h2m
    COMMENT "help2man magcal.1" VERBATIM)
  list(APPEND _man_pages ${CMAKE_CURRENT_BINARY_DIR}/magcal.1)
  install(FILES ${CMAKE_CURRENT_BINARY_DIR}/magcal.1 DESTINATION ${CMAKE_INSTALL_MANDIR}/man1
          COMPONENT tools)
endif()
if(TARGET magcald)
  add_custom_command(
    OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/magcald.8
    COMMAND ${MAGCAL_HELP2MAN} --no-info --section=8
            "--name=on-orbit magnetometer calibration daemon"
            --include=${CMAKE_CURRENT_SOURCE_DIR}/magcald.h2m
            --output=${CMAKE_CURRENT_BINARY_DIR}/magcald.8 $<TARGET_FILE:magcald>
    DEPENDS magcald ${CMAKE_CURRENT_SOURCE_DIR}/magcald.h2m
    COMMENT "help2man magcald.8" VERBATIM)
  list(APPEND _man_pages ${CMAKE_CURRENT_BINARY_DIR}/magcald.8)
  install(FILES ${CMAKE_CURRENT_BINARY_DIR}/magcald.8 DESTINATION ${CMAKE_INSTALL_MANDIR}/man8
          COMPONENT magcald)
endif()
add_custom_target(magcal_man ALL DEPENDS ${_man_pages})
