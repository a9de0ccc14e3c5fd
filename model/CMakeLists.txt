# Pure computation: error model, simulator, detector, estimators, calibrator.
add_library(gyrod_model STATIC
  allan.cpp
  clock_sync.cpp
  calibrator.cpp
  cnn.cpp
  cnn_train.cpp
  estimators.cpp
  evaluation.cpp
  gyro_sim.cpp
  prior.cpp
  stationarity.cpp
)
add_library(gyrod::model ALIAS gyrod_model)
target_include_directories(gyrod_model PUBLIC ${PROJECT_SOURCE_DIR})

target_link_libraries(gyrod_model PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json Threads::Threads)
