# Man pages, from scdoc sources: gyrod(8), gyroctl(1), gyrod.conf(5),
# gyrod-protocol(7), gyrod-exporter(1) and one per tool (gyro-sim(1), ...).
# Built into build/man/manN/ (so `man -M build/man gyrod` and the unit's
# Documentation= find them) and installed under share/man.
find_program(SCDOC scdoc REQUIRED)
include(GNUInstallDirs)
set(pages gyrod.8 gyroctl.1 gyrod.conf.5 gyrod-protocol.7 gyrod-exporter.1
  gyro-sim.1 gyro-allan.1 gyro-eval.1 gyro-train.1 gyro-fake-iio.1 gyro-phone-sim.1
  gyro-bench.1 gyro-iio-bench.1 gyro-cnn-bench.1)
set(outputs)
foreach(page ${pages})
  string(REGEX MATCH "[0-9]$" section ${page})
  set(out ${PROJECT_BINARY_DIR}/man/man${section}/${page})
  add_custom_command(OUTPUT ${out}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${PROJECT_BINARY_DIR}/man/man${section}
    COMMAND ${SCDOC} < ${CMAKE_CURRENT_SOURCE_DIR}/man/${page}.scd > ${out}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/man/${page}.scd
    COMMENT "man page ${page}"
    VERBATIM)
  list(APPEND outputs ${out})
  install(FILES ${out} DESTINATION ${CMAKE_INSTALL_MANDIR}/man${section})
endforeach()
add_custom_target(man ALL DEPENDS ${outputs})
