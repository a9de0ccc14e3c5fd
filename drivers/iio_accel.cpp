#include "drivers/iio_accel.h"

#include <iio.h>

#include <cmath>

#include "model/base/clock.h"

namespace gyrod {

Status IioAccelCompanion::connect(iio_context* ctx, double gyro_rate_hz) {
    disconnect();
    count_ = next_ = 0;
    stale_.store(false, std::memory_order_relaxed);
    iio_device* dev = iio::find_device(ctx, opt_.device);
    if (!dev)
        return make_error(ENODEV, "iio: accel=" + opt_.device + ": no such device; " + iio::describe_devices(ctx));
    name_ = iio::display_name(dev);
    (void)iio::find_xyz(dev, IIO_ACCEL, axes_);  // a missing axis stays null and is refused below
    for (int k = 0; k < 3; ++k) {
        if (!iio::is_scan_element(axes_[k].ch))
            return make_error(ENODEV, "iio: accel=" + name_ + ": no buffered accel " + "xyz"[k] + " channel");
        const char axis[2] = {"xyz"[k], 0};
        if (auto st = iio::read_conversion(dev, name_, axes_[k], "accel", axis, true); !st.ok()) return st;
    }
    if (auto st = iio::read_mount(dev, name_, {"in_accel_mount_matrix", "mount_matrix"}, mount_); !st.ok()) return st;
    if (opt_.has_mount_override) mount_ = opt_.mount_override;
    auto rate = iio::first_number(dev, {"in_accel_sampling_frequency", "sampling_frequency"});
    if (!rate.ok() && rate.error().code != ENOENT)
        return make_error(EINVAL, "iio: " + name_ + ": " + rate.error().message);
    rate_hz_ = rate.ok() && rate->second > 0 ? rate->second : gyro_rate_hz;
    iio::Timestamp ts;
    ts.ch = iio::find_channel(dev, IIO_TIMESTAMP, IIO_NO_MOD);
    if (!iio::is_scan_element(ts.ch)) ts.ch = nullptr;
    iio::select_timestamp_clock(dev, log_, ts);
    auto bytes = iio::enable_and_place(dev, name_, {&axes_[0], &axes_[1], &axes_[2]}, &ts);
    if (!bytes.ok()) return bytes.error();
    const size_t samples = size_t(std::max(1.0, std::floor(rate_hz_ * opt_.buffer_s)));
    // Never waits: the gyro refill paces the thread, the accel is read after it.
    if (auto st = reader_.open(dev, "accel=" + name_, *bytes, ts, rate_hz_, samples, false, log_); !st.ok()) return st;
    last_data_ns_ = monotonic_ns();
    log_.info("accel from %s at %g Hz", name_.c_str(), rate_hz_);
    return Ok{};
}

void IioAccelCompanion::disconnect() { reader_.close(); }

void IioAccelCompanion::drain() {
    if (!reader_.is_open()) return;
    const int64_t now = monotonic_ns();
    for (int round = 0; round < 16; ++round) {
        const ssize_t n = reader_.refill();
        if (n <= 0) break;  // -EAGAIN: nothing yet; other errors show as staleness below
        const size_t got = reader_.for_each_scan(size_t(n), now, [this](const uint8_t* scan, int64_t t_ns) {
            t_ns_[next_] = t_ns;
            value_[next_] = Vec3(convert_channel(scan, axes_[0].conv), convert_channel(scan, axes_[1].conv),
                                 convert_channel(scan, axes_[2].conv));
            next_ = (next_ + 1) % kRecent;
            count_ = std::min(count_ + 1, kRecent);
        });
        if (got > 0) last_data_ns_ = now;
    }
    const bool stale = double(now - last_data_ns_) * 1e-9 > opt_.stale_s;
    if (stale != stale_.load(std::memory_order_relaxed)) {
        if (stale)
            log_.warn("no data from accel device %s; gyro rates go on without accel", name_.c_str());
        else
            log_.notice("accel data from %s again", name_.c_str());
    }
    stale_.store(stale, std::memory_order_relaxed);
}

bool IioAccelCompanion::at(int64_t t_ns, Vec3& accel_sensor, int64_t& reading_t_ns) const {
    if (count_ == 0 || stale_.load(std::memory_order_relaxed)) return false;
    // Newest first: the latest reading at or before t_ns, else the oldest kept.
    size_t idx = (next_ + kRecent - 1) % kRecent;
    for (size_t k = 0; k < count_; ++k) {
        if (t_ns_[idx] <= t_ns || k + 1 == count_) break;
        idx = (idx + kRecent - 1) % kRecent;
    }
    // A reading held past a few periods would look, to the stillness test, like
    // a mean that jumped by one sample's noise: better no accel than a stale one.
    const double max_age_ns = (2 * opt_.buffer_s + 3.0 / rate_hz_) * 1e9;
    if (double(t_ns - t_ns_[idx]) > max_age_ns) return false;
    accel_sensor = value_[idx];
    reading_t_ns = t_ns_[idx];
    return true;
}

}  // namespace gyrod
