cmake_minimum_required(VERSION 3.25)
project(gyrod VERSION 0.3.0 LANGUAGES CXX)

# A system daemon: FHS places by default (/usr/sbin, /etc/gyrod, /usr/lib/systemd/system).
if(CMAKE_INSTALL_PREFIX_INITIALIZED_TO_DEFAULT)
  set(CMAKE_INSTALL_PREFIX /usr CACHE PATH "install prefix" FORCE)
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()

option(GYROD_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(GYROD_WERROR "Treat warnings as errors" ON)
option(GYROD_TESTS "Build the tests" ON)
option(GYROD_SLOW_TESTS "Build the slow tier (real-data retraining, soak, 200 SIGKILLs)" ON)
option(GYROD_SIM_TESTS "Build the sim tier (the package builds, which run the unit tier only, leave it out)" ON)
option(GYROD_TSAN "Build with ThreadSanitizer (the reader and state-writer threads)" OFF)
option(GYROD_THREADS_TESTS_ONLY "Build only the test sources that hold [threads] tests, and what they run (the ThreadSanitizer pass)" OFF)
option(GYROD_FUZZ "Build the libFuzzer targets (clang only)" OFF)

# -Wformat-security: Debian's package build has it as an error; so does ours.
add_compile_options(-Wall -Wextra -Wpedantic -Wformat-security)
# 64-bit file offsets and inode numbers on 32-bit targets (armhf): without it
# readdir() fails with EOVERFLOW on filesystems with 64-bit inodes. No-op on 64-bit.
add_compile_definitions(_FILE_OFFSET_BITS=64)
# 32-bit ARM: GCC notes that passing some structs changed in GCC 7.1. Nothing
# gyrod links was built before that, so the notes are noise in every build.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^arm" AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  add_compile_options(-Wno-psabi)
endif()
if(GYROD_WERROR)
  add_compile_options(-Werror)
endif()
if(GYROD_SANITIZE)
  # GCC 12 reports false maybe-uninitialized warnings inside libstdc++ when
  # sanitizers instrument it (std::regex via Catch2); the release build keeps the warning.
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined
                      -Wno-maybe-uninitialized)
  add_link_options(-fsanitize=address,undefined)
endif()

if(GYROD_TSAN)
  if(GYROD_SANITIZE)
    message(FATAL_ERROR "GYROD_TSAN and GYROD_SANITIZE cannot be combined")
  endif()
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
endif()

if(GYROD_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "GYROD_FUZZ needs clang (CXX=clang++-14)")
  endif()
  # Every library is instrumented for coverage; the fuzz mains link libFuzzer.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

# Cross-built test programs run through target-run: natively where the
# machine runs them (tools/check-board copies this build tree into the
# emulated board), else under the toolchain's qemu-user.
if(CMAKE_CROSSCOMPILING AND CMAKE_CROSSCOMPILING_EMULATOR AND GYROD_CROSS_MACHINES)
  configure_file(cmake/target-run.in ${PROJECT_BINARY_DIR}/target-run @ONLY
                 FILE_PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ GROUP_EXECUTE WORLD_READ WORLD_EXECUTE)
  set(CMAKE_CROSSCOMPILING_EMULATOR ${PROJECT_BINARY_DIR}/target-run)
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBIIO REQUIRED IMPORTED_TARGET libiio>=0.24)

# The one version: gyrod/version.h, regenerated at every build (git describe).
set(GYROD_GENERATED_INCLUDE ${PROJECT_BINARY_DIR}/include)
add_custom_target(gyrod_version
  COMMAND ${CMAKE_COMMAND} -DVERSION=${PROJECT_VERSION} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
          -DOUTPUT=${GYROD_GENERATED_INCLUDE}/gyrod/version.h -P ${PROJECT_SOURCE_DIR}/cmake/version.cmake
  BYPRODUCTS ${GYROD_GENERATED_INCLUDE}/gyrod/version.h
  COMMENT "gyrod/version.h")
function(gyrod_uses_version target)
  add_dependencies(${target} gyrod_version)
  target_include_directories(${target} PRIVATE ${GYROD_GENERATED_INCLUDE})
endfunction()

# One library per folder; dependencies point one way:
#   model  <-  drivers  <-  daemon  <-  tools
add_subdirectory(model)
add_subdirectory(drivers)
add_subdirectory(daemon)
add_subdirectory(tools)
add_subdirectory(systemd)
add_subdirectory(docs)

if(GYROD_FUZZ)
  add_subdirectory(tests/fuzz)
endif()

if(GYROD_TESTS)
  find_package(Catch2 2 REQUIRED)
  include(CTest)
  include(Catch)
  add_subdirectory(tests)
endif()
