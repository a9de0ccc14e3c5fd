# Turns devices, streams and recordings into Samples.
add_library(gyrod_drivers STATIC
  csv_recording.cpp
  file_source.cpp
  sim_source.cpp
  source_factory.cpp
  source_uri.cpp
)
add_library(gyrod::drivers ALIAS gyrod_drivers)
target_link_libraries(gyrod_drivers PUBLIC gyrod::model)
