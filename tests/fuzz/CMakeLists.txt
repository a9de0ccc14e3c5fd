# libFuzzer targets for every parser that takes bytes from outside: phone
# lines, IIO scan types and mount matrices, protocol requests, state files,
# config files, and every path that turns input into text (daemon_text).
# Built with clang (GYROD_FUZZ=ON) and run by tools/run-fuzzers.
add_custom_target(fuzzers)
function(gyrod_fuzzer name lib)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE ${lib})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  add_dependencies(fuzzers ${name})
endfunction()
gyrod_fuzzer(fuzz_phone_line gyrod::drivers)
gyrod_fuzzer(fuzz_scan_type gyrod::drivers)
gyrod_fuzzer(fuzz_protocol gyrod::daemon)
gyrod_fuzzer(fuzz_state gyrod::daemon)
gyrod_fuzzer(fuzz_config gyrod::daemon)
gyrod_fuzzer(fuzz_daemon_text gyrod::daemon)
