# The SDK consumer, as an integrator's project finds it: find_package only.
cmake_minimum_required(VERSION 3.18)
project(gyrod_sdk_consumer CXX)
set(CMAKE_CXX_STANDARD 20)
find_package(gyrod-client 0.2 REQUIRED)
add_executable(consumer consumer.cpp)
target_link_libraries(consumer PRIVATE gyrod::client)
