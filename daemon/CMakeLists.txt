# The process: event loop, server, protocol, state store, calibration flow.
add_library(gyrod_daemon STATIC
  calibration_record.cpp
  config.cpp
  daemon.cpp
  device.cpp
  event_loop.cpp
  gpio.cpp
  protocol.cpp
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

# Client library used by gyroctl, the tools and the tests.
add_library(gyrod_client STATIC client.cpp)
add_library(gyrod::client ALIAS gyrod_client)
target_include_directories(gyrod_client PUBLIC ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(gyrod_client PUBLIC nlohmann_json::nlohmann_json)

add_executable(gyrod main.cpp)
target_link_libraries(gyrod PRIVATE gyrod::daemon)
install(TARGETS gyrod RUNTIME DESTINATION sbin)
install(FILES gyrod.conf DESTINATION ${CMAKE_INSTALL_FULL_SYSCONFDIR}/gyrod)
