# The process: event loop, server, protocol, state store, calibration flow.
add_library(gyrod_daemon STATIC
  calibration_record.cpp
  config.cpp
  daemon.cpp
  device.cpp
  event_loop.cpp
  gpio.cpp
  protocol.cpp
  record_queue.cpp
  server.cpp
  state_store.cpp
  systemd.cpp
)
add_library(gyrod::daemon ALIAS gyrod_daemon)
pkg_check_modules(LIBSYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
pkg_check_modules(LIBGPIODCXX REQUIRED IMPORTED_TARGET libgpiodcxx>=1.6)
target_include_directories(gyrod_daemon PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(gyrod_daemon PUBLIC gyrod::drivers gyrod::model nlohmann_json::nlohmann_json Threads::Threads
                      PRIVATE CLI11::CLI11 PkgConfig::LIBSYSTEMD PkgConfig::LIBGPIODCXX)
include(GNUInstallDirs)
target_compile_definitions(gyrod_daemon PRIVATE
  GYROD_VERSION="${PROJECT_VERSION}"
  GYROD_WEIGHTS_INSTALLED="${CMAKE_INSTALL_FULL_DATADIR}/gyrod/gyrod-cnn.json"
  GYROD_WEIGHTS_SOURCE="${PROJECT_SOURCE_DIR}/model/weights/gyrod-cnn.json")
install(FILES ${PROJECT_SOURCE_DIR}/model/weights/gyrod-cnn.json DESTINATION ${CMAKE_INSTALL_DATADIR}/gyrod)

# libgyrod-client, the SDK: gyroctl, the tools and the tests use it too.
# Only the public API (<gyrod/client.h>) is exported.
add_library(gyrod_client SHARED client.cpp)
add_library(gyrod::client ALIAS gyrod_client)
set_target_properties(gyrod_client PROPERTIES
  OUTPUT_NAME gyrod-client
  VERSION ${PROJECT_VERSION}
  SOVERSION 0
  CXX_VISIBILITY_PRESET hidden
  VISIBILITY_INLINES_HIDDEN ON)
target_compile_definitions(gyrod_client PRIVATE GYROD_CLIENT_BUILD)
target_include_directories(gyrod_client PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(gyrod_client PRIVATE nlohmann_json::nlohmann_json)

add_executable(gyrod main.cpp)
target_link_libraries(gyrod PRIVATE gyrod::daemon)
install(TARGETS gyrod RUNTIME DESTINATION sbin)
install(FILES gyrod.conf DESTINATION ${CMAKE_INSTALL_FULL_SYSCONFDIR}/gyrod)
