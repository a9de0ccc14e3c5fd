# The bottom layer, used by every other: errors as values, file descriptors,
# the logger, clocks, text and number parsing, whole-file I/O, crc32 and rng.
add_library(gyrod_base STATIC
  file.cpp
  json.cpp
  log.cpp
  text.cpp
)
add_library(gyrod::base ALIAS gyrod_base)
target_include_directories(gyrod_base PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(gyrod_base PUBLIC nlohmann_json::nlohmann_json)
