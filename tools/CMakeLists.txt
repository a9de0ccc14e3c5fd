# Thin command-line mains over the libraries.
# Their command lines: CLI11 compiled once (command_line.h says why).
add_library(gyrod_command_line STATIC command_line.cpp)
add_library(gyrod::command_line ALIAS gyrod_command_line)
target_include_directories(gyrod_command_line PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(gyrod_command_line PRIVATE CLI11::CLI11)
add_executable(gyroctl gyroctl.cpp)
target_link_libraries(gyroctl PRIVATE gyrod::client gyrod::command_line)

add_executable(gyro-sim gyro-sim.cpp)
target_link_libraries(gyro-sim PRIVATE gyrod::drivers gyrod::command_line)

install(TARGETS gyroctl gyro-sim RUNTIME DESTINATION bin)

add_executable(gyro-eval gyro-eval.cpp)
target_link_libraries(gyro-eval PRIVATE gyrod::drivers gyrod::lab gyrod::command_line nlohmann_json::nlohmann_json)
# The weights as the daemon finds them: beside the binary in the installed
# layout (build/tools -> build/share/gyrod), else the installed path.
include(GNUInstallDirs)
set(weights_defs GYROD_WEIGHTS_INSTALLED="${CMAKE_INSTALL_FULL_DATADIR}/gyrod/gyrod-cnn.json"
                 GYROD_WEIGHTS_BESIDE="../${CMAKE_INSTALL_DATADIR}/gyrod/gyrod-cnn.json")
target_compile_definitions(gyro-eval PRIVATE ${weights_defs})

add_executable(gyro-allan gyro-allan.cpp)
target_link_libraries(gyro-allan PRIVATE gyrod::drivers gyrod::lab gyrod::command_line nlohmann_json::nlohmann_json)

install(TARGETS gyro-eval gyro-allan RUNTIME DESTINATION bin)

add_executable(gyro-train gyro-train.cpp)
target_link_libraries(gyro-train PRIVATE gyrod::drivers gyrod::lab gyrod::command_line)
install(TARGETS gyro-train RUNTIME DESTINATION bin)

add_executable(gyro-cnn-bench gyro-cnn-bench.cpp)
target_link_libraries(gyro-cnn-bench PRIVATE gyrod::lab gyrod::command_line)
target_compile_definitions(gyro-cnn-bench PRIVATE ${weights_defs})

add_executable(gyro-bench gyro-bench.cpp)
target_link_libraries(gyro-bench PRIVATE gyrod::client gyrod::drivers gyrod::command_line nlohmann_json::nlohmann_json)
target_compile_definitions(gyro-bench PRIVATE GYROD_BIN_PATH="$<TARGET_FILE:gyrod>")
add_dependencies(gyro-bench gyrod)

add_executable(gyro-fake-iio gyro-fake-iio.cpp)
target_link_libraries(gyro-fake-iio PRIVATE gyrod::fake_iio gyrod::command_line)
install(TARGETS gyro-fake-iio RUNTIME DESTINATION bin)

add_executable(gyro-iio-bench gyro-iio-bench.cpp)
target_link_libraries(gyro-iio-bench PRIVATE gyrod::drivers gyrod::command_line)

add_executable(gyro-phone-sim gyro-phone-sim.cpp)
target_link_libraries(gyro-phone-sim PRIVATE gyrod::drivers gyrod::command_line util)
install(TARGETS gyro-phone-sim RUNTIME DESTINATION bin)

# The benchmarks: gyrod's latency and load (gyro-bench), IIO throughput, the CNN against the mean.
install(TARGETS gyro-bench gyro-iio-bench gyro-cnn-bench RUNTIME DESTINATION bin)

# Every program says its version (--version): the project's, with git describe.
foreach(tool gyroctl gyro-sim gyro-eval gyro-allan gyro-train gyro-cnn-bench gyro-bench gyro-fake-iio gyro-iio-bench
             gyro-phone-sim)
  gyrod_uses_version(${tool})
endforeach()

# gyrod-exporter: Python, on the gyrod package and python3-prometheus-client.
install(PROGRAMS exporter/gyrod-exporter DESTINATION bin COMPONENT exporter)
# Bash completion (bash-completion's layout: one file per command, loaded on demand).
install(FILES completion/gyrod completion/gyroctl DESTINATION ${CMAKE_INSTALL_DATADIR}/bash-completion/completions)
