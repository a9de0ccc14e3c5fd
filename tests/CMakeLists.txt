include(GNUInstallDirs)
# Three tiers: unit (one area), sim (whole pipeline on the simulated device),
# system (the real gyrod binary over real sockets), and the slow tier run once.
# Exit code 77 = skipped.
add_library(gyrod_test_main OBJECT test_main.cpp)
target_link_libraries(gyrod_test_main PUBLIC Catch2::Catch2)
# Catch's own runner, compiled into every test binary: -O1 (no test
# measures it; -O0 would trip _FORTIFY_SOURCE's warning in the package
# builds), and without ASan and UBSan, which checked only Catch's code
# and cost 54 s of CPU in the ASan build (13 s without them).
target_compile_options(gyrod_test_main PRIVATE -O1 $<$<BOOL:${GYROD_SANITIZE}>:-fno-sanitize=all>)

set(GYROD_DEFAULT_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data")

# An LD_PRELOAD shim that makes open() of chosen paths slow (support/slow_open.cpp).
add_library(gyrod_slow_open MODULE support/slow_open.cpp)
target_link_libraries(gyrod_slow_open PRIVATE ${CMAKE_DL_LIBS})

function(gyrod_test name tier)
  set(sources ${ARGN})
  if(GYROD_THREADS_TESTS_ONLY)
    # The ThreadSanitizer pass runs -L threads only: the files without a
    # [threads] test would be compiled for nothing. Support files stay.
    set(sources)
    foreach(source ${ARGN})
      file(STRINGS ${source} threads_tags REGEX "\\[threads\\]")
      if(threads_tags OR source MATCHES "^support/")
        list(APPEND sources ${source})
      endif()
    endforeach()
    set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${ARGN})
  endif()
  add_executable(${name} ${sources} $<TARGET_OBJECTS:gyrod_test_main>)
  # A test binary is a unity build everywhere (half its compile time; every
  # build sees the same units). The slow tier starts first, beside the rest.
  set_target_properties(${name} PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 8)
  set(cost 1)
  if(tier STREQUAL "slow")
    set(cost 1000)
  endif()
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  gyrod_uses_version(${name})
  target_link_libraries(${name} PRIVATE gyrod::daemon gyrod::lab gyrod::client Catch2::Catch2)
  target_compile_definitions(${name} PRIVATE
    GYROD_BIN="$<TARGET_FILE:gyrod>"
    GYROD_SLOW_OPEN="$<TARGET_FILE:gyrod_slow_open>"
    GYROD_TOOLS_DIR="$<TARGET_FILE_DIR:gyroctl>"
    GYROD_DEFAULT_DATA_DIR="${GYROD_DEFAULT_DATA_DIR}"
    GYROD_WEIGHTS="${PROJECT_SOURCE_DIR}/model/weights/gyrod-cnn.json"
    GYROD_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    GYROD_BUILD_DIR="${PROJECT_BINARY_DIR}"
    GYROD_INSTALL_PREFIX="${CMAKE_INSTALL_PREFIX}"
    GYROD_INSTALL_SYSCONFDIR="${CMAKE_INSTALL_FULL_SYSCONFDIR}")
  # -w NoTests: a name that selects no test fails instead of passing empty.
  # Catch tags that become part of the CTest label: [threads] (run under
  # ThreadSanitizer too) gives "TIER_threads", [install] (needs every target
  # built: the release pass only) "TIER_install". -L TIER still selects all of
  # a tier, -L threads the threaded tests of every tier. (One label per test:
  # a list would not survive Catch's discovery script.)
  # Only the specs that can select a test: a spec that selects none is a
  # warning from Catch's discovery on every build, and noise hides warnings.
  set(specs)
  set(tagged_threads FALSE)
  set(tagged_install FALSE)
  foreach(source ${sources})
    file(STRINGS ${source} tags REGEX "\\[(threads|install)\\]")
    if(tags MATCHES "\\[threads\\]")
      set(tagged_threads TRUE)
    endif()
    if(tags MATCHES "\\[install\\]")
      set(tagged_install TRUE)
    endif()
  endforeach()
  if(tagged_threads)
    list(APPEND specs "[threads]")
  endif()
  if(tagged_install)
    list(APPEND specs "[install]~[threads]")
  endif()
  # ~[.]: Catch lets a spec of exclusions only select its hidden tests (the
  # tables to read, run by their tag): CTest runs none of them.
  if(NOT GYROD_THREADS_TESTS_ONLY)
    list(APPEND specs "~[threads]~[install]~[.]")
  endif()
  foreach(spec ${specs})
    set(label ${tier})
    if(spec MATCHES "^\\[threads\\]")
      set(label ${tier}_threads)
    elseif(spec MATCHES "^\\[install\\]")
      set(label ${tier}_install)
    endif()
    catch_discover_tests(${name} TEST_SPEC "${spec}"
      TEST_PREFIX "${tier}:"
      EXTRA_ARGS -w NoTests
      PROPERTIES LABELS ${label} SKIP_RETURN_CODE 77 TIMEOUT 600 COST ${cost})
  endforeach()
endfunction()

gyrod_test(unit_tests unit
  unit/test_allan_meter.cpp
  unit/test_array_fusion.cpp
  unit/test_calibration_record.cpp
  unit/test_calibrator.cpp
  unit/test_clock_sync.cpp
  unit/test_cnn.cpp
  unit/test_command_line.cpp
  unit/test_config.cpp
  unit/test_csv_recording.cpp
  unit/test_docs.cpp
  unit/test_event_loop.cpp
  unit/test_file.cpp
  unit/test_gpio.cpp
  unit/test_iio_scan.cpp
  unit/test_log.cpp
  unit/test_phone_formats.cpp
  unit/test_prior.cpp
  unit/test_protocol.cpp
  unit/test_sample_path_alloc.cpp
  unit/test_server.cpp
  unit/test_sim_source.cpp
  unit/test_source_uri.cpp
  unit/test_spsc_ring.cpp
  unit/test_state_store.cpp
  unit/test_stationarity.cpp
  unit/test_text.cpp
  unit/test_time_guard.cpp
  support/alloc_counter.cpp)
if(GYROD_SIM_TESTS)
  gyrod_test(sim_tests sim
    sim/test_cnn_sim.cpp
    sim/test_detector.cpp
    sim/test_estimation.cpp
    sim/test_sim_error_model.cpp
    sim/test_sim_pipeline.cpp
    sim/test_first_boots.cpp
    sim/test_learned_settling.cpp
    sim/test_transient.cpp
    sim/test_array_still.cpp
    sim/test_sigma_coverage.cpp
    sim/test_sigma_feasibility.cpp
    sim/test_sigma_honesty.cpp)
endif()
gyrod_test(system_tests system
  system/test_gyro_bench.cpp
  system/test_gyro_eval.cpp
  system/test_gyrod_array.cpp
  system/test_gyrod_config.cpp
  system/test_gyrod_hostile.cpp
  system/test_gyrod_hostile_input.cpp
  system/test_gyrod_imu.cpp
  system/test_gyrod_iio.cpp
  system/test_gyrod_phone.cpp
  system/test_gyrod_protocol.cpp
  system/test_gyrod_replay.cpp
  system/test_gyrod_server.cpp
  system/test_gyrod_service.cpp
  system/test_gyrod_sim.cpp
  system/test_gyrod_state.cpp
  system/test_gyrod_systemd.cpp
  system/test_man_pages.cpp)
# The slow tier runs once, in the release pass: real-data retraining, the
# 60 s soak, 200 SIGKILLs of gyrod. Sanitizer builds leave it out.
if(GYROD_SLOW_TESTS)
  gyrod_test(slow_tests slow
    slow/test_cnn_real_data.cpp
    slow/test_gyrod_crash.cpp
    slow/test_gyrod_soak.cpp)
  add_dependencies(slow_tests gyrod gyro-train)
endif()

add_dependencies(unit_tests gyrod gyro-fake-iio)
# The tools' command-line wrapper is tested on its own (unit/test_command_line.cpp).
target_link_libraries(unit_tests PRIVATE gyrod::command_line)
# Everything the system tests run or read, so that building only the test
# binaries (the sanitizer passes do) builds it too: --version is asked of
# every program, and the units' man: pages must be there.
# The [threads] tests run gyrod, gyroctl and gyro-fake-iio only.
if(GYROD_THREADS_TESTS_ONLY)
  add_dependencies(system_tests gyrod gyrod_slow_open gyroctl gyro-fake-iio)
else()
  add_dependencies(system_tests gyrod gyrod_slow_open gyroctl gyro-sim gyro-fake-iio gyro-phone-sim gyro-bench gyro-train
                   gyro-eval gyro-allan gyro-iio-bench gyro-cnn-bench man)
endif()

# It replaces operator new and delete for the whole binary: a unit of its own.
set_source_files_properties(support/alloc_counter.cpp PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)

# The boot test: the installed units under the real systemd, as PID 1 of a
# PID namespace of its own on a copy-on-write root (tests/boot/). It installs
# the build, so it belongs to the release pass only (label system_install).
add_test(NAME "system:boot: the installed gyrod under a real systemd (activation, sandbox, calibrated target, reload, restart, watchdog)"
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/boot/gyrod-boot-test.sh ${PROJECT_BINARY_DIR})
set_tests_properties("system:boot: the installed gyrod under a real systemd (activation, sandbox, calibrated target, reload, restart, watchdog)"
                     PROPERTIES LABELS system_install SKIP_RETURN_CODE 77 TIMEOUT 420 COST 900)

# tools/check's exit trap, from the script itself: a failed pass leaves no
# background pass running (tests/scripts/).
add_test(NAME "unit:tools/check: when a pass fails, the exit trap kills every background pass"
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/scripts/check-cleanup-test.sh ${PROJECT_SOURCE_DIR}/tools/check)
set_tests_properties("unit:tools/check: when a pass fails, the exit trap kills every background pass"
                     PROPERTIES LABELS unit TIMEOUT 60)

# The Quick start's main job: tools/demo on this build's binaries (tests/scripts/).
add_test(NAME "system:demo: tools/demo calibrates on the simulated gyro and shows its bias"
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/scripts/demo-test.sh ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR})
set_tests_properties("system:demo: tools/demo calibrates on the simulated gyro and shows its bias"
                     PROPERTIES LABELS system TIMEOUT 120 COST 20)

# The SDK as integrators get it: built against a DESTDIR install (tests/sdk/).
add_test(NAME "system:sdk: a program built against the installed SDK (pkg-config and CMake) reads RATE lines from gyrod"
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/sdk/consumer-test.sh ${PROJECT_BINARY_DIR})
set_tests_properties("system:sdk: a program built against the installed SDK (pkg-config and CMake) reads RATE lines from gyrod"
                     PROPERTIES LABELS system_install SKIP_RETURN_CODE 77 TIMEOUT 300 COST 50)

# Python tests (tests/python/) against the real binaries, with Debian's own
# python3 (the one python3-gyrod is for); SKIPPED without what they need.
function(gyrod_python_test name module needs why env)
  add_test(NAME "${name}"
           COMMAND sh -c "${needs} || { echo 'SKIPPED: ${why}'; exit 77; }; exec /usr/bin/python3 -W error::ResourceWarning -m unittest -v ${module}"
           WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/python)
  set_tests_properties("${name}" PROPERTIES LABELS system SKIP_RETURN_CODE 77 TIMEOUT 300 COST 20 ENVIRONMENT "${env}")
endfunction()

# python3-gyrod as the build tree holds it.
gyrod_python_test("system:python: the gyrod package against the real gyrod (typed and binary watch, status, wait, state)"
  test_gyrod_client "[ -x /usr/bin/python3 ]" "no /usr/bin/python3"
  "PYTHONPATH=${GYROD_PYTHON_BUILD_DIR};GYROD_BIN=$<TARGET_FILE:gyrod>;GYROD_RELEASE_FILE=${GYROD_GENERATED_INCLUDE}/gyrod/version.h")
# gyrod-exporter beside the real gyrod, checked by promtool and scraped by a
# real Prometheus (Debian's; tools/deps installs both and the client library).
gyrod_python_test("system:exporter: gyrod-exporter's scrape passes promtool and a real Prometheus queries it"
  test_exporter "[ -x /usr/bin/python3 ] && /usr/bin/python3 -c 'import prometheus_client' 2>/dev/null && command -v promtool >/dev/null && command -v prometheus >/dev/null"
  "needs python3-prometheus-client and prometheus (promtool and the server; tools/deps installs both)"
  "PYTHONPATH=${GYROD_PYTHON_BUILD_DIR};GYROD_BIN=$<TARGET_FILE:gyrod>;GYROD_EXPORTER=${PROJECT_SOURCE_DIR}/tools/exporter/gyrod-exporter;GYROD_RELEASE_FILE=${GYROD_GENERATED_INCLUDE}/gyrod/version.h")
# gyro-eval's figures rendered by rsvg-convert (librsvg2-bin) and checked pixel by pixel.
gyrod_python_test("system:figures: gyro-eval's RMSE and convergence figures render with axes and a line per method"
  test_figures "[ -x /usr/bin/python3 ] && command -v rsvg-convert >/dev/null"
  "needs /usr/bin/python3 and rsvg-convert (librsvg2-bin)"
  "GYRO_EVAL=$<TARGET_FILE:gyro-eval>;GYROD_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
