add_subdirectory(base)

# Pure computation: error model, simulator, detector, estimators, CNN
# inference, calibrator, prior. No I/O, no clocks, no sockets.
add_library(gyrod_model STATIC
  allan_meter.cpp
  array_fusion.cpp
  calibrator.cpp
  clock_sync.cpp
  cnn.cpp
  estimators.cpp
  gyro_sim.cpp
  prior.cpp
  stationarity.cpp
)
add_library(gyrod::model ALIAS gyrod_model)
target_link_libraries(gyrod_model PUBLIC gyrod::base Eigen3::Eigen nlohmann_json::nlohmann_json)

add_subdirectory(lab)
