// accel=: an accelerometer registered as a device of its own (st_lsm6dsx,
// bmi088 and many others register gyro and accel apart). It is read beside
// the gyro in the reader thread, never waiting: after each gyro refill,
// drain() takes what the accel device has. Its readings are attached to gyro
// samples by time (the latest at or before each gyro sample). Accel is
// optional to gyrod: when the device stops, gyro rates go on without it.
#pragma once
#include <array>
#include <atomic>

#include "drivers/iio_buffer_reader.h"

namespace gyrod {

struct IioAccelOptions {
    std::string device;       // name or label
    double stale_s = 1.0;     // no readings this long: samples go out without accel (s)
    double buffer_s = 0.020;  // one drain covers at most this long (s)
    bool has_mount_override = false;
    Mat3 mount_override = Mat3::Identity();
};

class IioAccelCompanion {
public:
    // `log` (the gyro source's) outlives this.
    IioAccelCompanion(IioAccelOptions options, const Logger& log) : opt_(std::move(options)), log_(log) {}

    // Finds the device in `ctx` and opens a non-blocking buffer on it.
    Status connect(iio_context* ctx, double gyro_rate_hz);
    void disconnect();
    bool connected() const { return reader_.is_open(); }
    // Reads what the device has now, without waiting, and updates staleness.
    void drain();
    // The latest reading at or before t_ns, in the sensor frame; false when
    // there is none fresh enough.
    // reading_t_ns is when it was taken: a reading held for several gyro samples
    // keeps its time, so the detector counts it once.
    bool at(int64_t t_ns, Vec3& accel_sensor, int64_t& reading_t_ns) const;
    const Mat3& mount() const { return mount_; }
    double rate_hz() const { return rate_hz_; }  // the accel device's own
    bool stale() const { return stale_.load(std::memory_order_relaxed); }
    const std::string& name() const { return name_; }

private:
    IioAccelOptions opt_;
    const Logger& log_;
    IioBufferReader reader_;
    std::string name_;
    iio::Channel axes_[3];
    Mat3 mount_ = Mat3::Identity();
    double rate_hz_ = 0;
    static constexpr size_t kRecent = 64;  // readings kept for the hold by time
    std::array<int64_t, kRecent> t_ns_{};
    std::array<Vec3, kRecent> value_{};
    size_t count_ = 0, next_ = 0;
    int64_t last_data_ns_ = 0;
    std::atomic<bool> stale_{false};  // written by the reader thread only, read by status
};

}  // namespace gyrod
