# The process: event loop, server, protocol, state store, calibration flow.
add_library(gyrod_daemon STATIC
  calibration_record.cpp
  clock_offsets.cpp
  config.cpp
  configuration.cpp
  daemon.cpp
  device.cpp
  event_loop.cpp
  gpio.cpp
  protocol.cpp
  record_queue.cpp
  server.cpp
  state_store.cpp
  systemd.cpp
  virtual_device.cpp
  worker.cpp
)
add_library(gyrod::daemon ALIAS gyrod_daemon)
pkg_check_modules(LIBSYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
pkg_check_modules(LIBGPIODCXX REQUIRED IMPORTED_TARGET libgpiodcxx>=1.6)
target_include_directories(gyrod_daemon PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(gyrod_daemon PUBLIC gyrod::drivers gyrod::model nlohmann_json::nlohmann_json Threads::Threads
                      PRIVATE CLI11::CLI11 PkgConfig::LIBSYSTEMD PkgConfig::LIBGPIODCXX)
include(GNUInstallDirs)
target_compile_definitions(gyrod_daemon PRIVATE
  GYROD_WEIGHTS_INSTALLED="${CMAKE_INSTALL_FULL_DATADIR}/gyrod/gyrod-cnn.json"
  GYROD_WEIGHTS_BESIDE="../${CMAKE_INSTALL_DATADIR}/gyrod/gyrod-cnn.json")
# The build tree has the installed layout for the weights too: build/daemon/gyrod
# finds build/share/gyrod/gyrod-cnn.json as /usr/sbin/gyrod finds /usr/share/gyrod/.
configure_file(${PROJECT_SOURCE_DIR}/model/weights/gyrod-cnn.json
               ${PROJECT_BINARY_DIR}/${CMAKE_INSTALL_DATADIR}/gyrod/gyrod-cnn.json COPYONLY)
gyrod_uses_version(gyrod_daemon)
install(FILES ${PROJECT_SOURCE_DIR}/model/weights/gyrod-cnn.json DESTINATION ${CMAKE_INSTALL_DATADIR}/gyrod)

# libgyrod-client, the SDK: gyroctl, the tools and the tests use it too.
# Only the public API (<gyrod/client.h>) is exported.
add_library(gyrod_client SHARED client.cpp)
add_library(gyrod::client ALIAS gyrod_client)
# The soname's number moves when the ABI breaks (1: Rate grew the IMU's
# fields in 0.3.0); the file is libgyrod-client.so.SONAME.MINOR.PATCH.
set(GYROD_CLIENT_SOVERSION 1)
set_target_properties(gyrod_client PROPERTIES
  OUTPUT_NAME gyrod-client
  VERSION ${GYROD_CLIENT_SOVERSION}.${PROJECT_VERSION_MINOR}.${PROJECT_VERSION_PATCH}
  SOVERSION ${GYROD_CLIENT_SOVERSION}
  CXX_VISIBILITY_PRESET hidden
  VISIBILITY_INLINES_HIDDEN ON)
target_compile_definitions(gyrod_client PRIVATE GYROD_CLIENT_BUILD)
target_link_options(gyrod_client PRIVATE "-Wl,--version-script=${CMAKE_CURRENT_SOURCE_DIR}/gyrod-client.map")
set_property(TARGET gyrod_client APPEND PROPERTY LINK_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/gyrod-client.map)
target_include_directories(gyrod_client PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(gyrod_client PRIVATE nlohmann_json::nlohmann_json)
gyrod_uses_version(gyrod_client)
set_target_properties(gyrod_client PROPERTIES EXPORT_NAME client)

# The SDK as integrators get it: the library, <gyrod/*.h>, pkg-config
# (gyrod-client.pc) and CMake (find_package(gyrod-client) -> gyrod::client).
install(TARGETS gyrod_client EXPORT gyrod-client-targets
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} NAMELINK_COMPONENT dev)
install(FILES include/gyrod/client.h include/gyrod/binary_record.h ${GYROD_GENERATED_INCLUDE}/gyrod/version.h
        DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/gyrod COMPONENT dev)
configure_file(gyrod-client.pc.in ${CMAKE_CURRENT_BINARY_DIR}/gyrod-client.pc @ONLY)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/gyrod-client.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig COMPONENT dev)
include(CMakePackageConfigHelpers)
install(EXPORT gyrod-client-targets NAMESPACE gyrod:: FILE gyrod-client-targets.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/gyrod-client COMPONENT dev)
configure_package_config_file(gyrod-client-config.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/gyrod-client-config.cmake
                              INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/gyrod-client)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/gyrod-client-config-version.cmake
                                 VERSION ${PROJECT_VERSION} COMPATIBILITY SameMajorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/gyrod-client-config.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/gyrod-client-config-version.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/gyrod-client COMPONENT dev)

add_executable(gyrod main.cpp)
target_link_libraries(gyrod PRIVATE gyrod::daemon)
install(TARGETS gyrod RUNTIME DESTINATION sbin)
install(FILES gyrod.conf DESTINATION ${CMAKE_INSTALL_FULL_SYSCONFDIR}/gyrod)

# python3-gyrod: the Python client (standard library only). The build tree
# holds it as installed (build/python/gyrod, with its version), for the tests.
set(GYROD_PYTHONDIR "lib/python3/dist-packages" CACHE STRING
    "the gyrod Python package's folder under the prefix (Debian's dist-packages)")
set(GYROD_PYTHON_BUILD_DIR ${PROJECT_BINARY_DIR}/python CACHE INTERNAL "")
configure_file(python/gyrod/__init__.py ${GYROD_PYTHON_BUILD_DIR}/gyrod/__init__.py COPYONLY)
file(WRITE ${GYROD_PYTHON_BUILD_DIR}/gyrod/_version.py.in "__version__ = \"@PROJECT_VERSION@\"\n")
configure_file(${GYROD_PYTHON_BUILD_DIR}/gyrod/_version.py.in ${GYROD_PYTHON_BUILD_DIR}/gyrod/_version.py @ONLY)
install(FILES ${GYROD_PYTHON_BUILD_DIR}/gyrod/__init__.py ${GYROD_PYTHON_BUILD_DIR}/gyrod/_version.py
        DESTINATION ${GYROD_PYTHONDIR}/gyrod COMPONENT python)
