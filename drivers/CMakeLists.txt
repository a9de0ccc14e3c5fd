# Turns devices, streams and recordings into Samples.
add_library(gyrod_drivers STATIC
  csv_recording.cpp
  file_source.cpp
  iio_accel.cpp
  iio_buffer_reader.cpp
  iio_discovery.cpp
  iio_polled_reader.cpp
  iio_scan.cpp
  iio_source.cpp
  mounted_source.cpp
  phone_formats.cpp
  phone_source.cpp
  reconnect.cpp
  time_guard.cpp
  sim_source.cpp
  source_factory.cpp
  source_uri.cpp
)
add_library(gyrod::drivers ALIAS gyrod_drivers)
target_link_libraries(gyrod_drivers PUBLIC gyrod::model Threads::Threads PRIVATE PkgConfig::LIBIIO)

# A fake IIO device for tests and tools/gyro-fake-iio: a sysfs tree and a FIFO
# that the real libiio local backend reads. Never linked into gyrod.
add_library(gyrod_fake_iio STATIC fake_iio.cpp)
add_library(gyrod::fake_iio ALIAS gyrod_fake_iio)
target_link_libraries(gyrod_fake_iio PUBLIC gyrod::drivers PRIVATE Threads::Threads)
