// iio: any mainline IIO gyro through libiio buffered capture.
//
//   iio:[NAME-OR-LABEL][@CONTEXT-URI][,rate=HZ][,trigger=NAME][,mount=a:b:c;d:e:f;g:h:i]
//       [,accel=NAME-OR-LABEL][,buffer_ms=20][,timeout_ms=500][,poll_hz=100]
//
// No context means the local one; no name means the first device with anglvel
// scan channels. Rates come out in rad/s in the body frame: (raw + offset) *
// scale, then the mount matrix (in_anglvel_mount_matrix, else mount_matrix,
// else identity; mount= overrides both). accel= reads the accelerometer from
// a separate device of the same context (iio_accel.h).
//
// The pieces: iio_discovery.h finds the device and its channels,
// iio_buffer_reader.h reads a buffered device, iio_polled_reader.h one
// without a buffer, iio_accel.h the accel companion. This file joins them
// with a reader thread and the reconnect loop.
//
// Threading: a dedicated reader thread does the blocking iio_buffer_refill()
// and hands samples to the event loop through a lock-free SPSC ring, waking it
// with an eventfd. Not the buffer poll fd: the local backend's refill blocks
// until the whole buffer is full and the network backend has no poll fd, and
// reconnecting (context rescans, attribute reads) must not stall the loop
// either. The thread owns every libiio object after open().
#pragma once
#include <atomic>
#include <condition_variable>
#include <mutex>
#include <thread>

#include "drivers/iio_accel.h"
#include "drivers/iio_buffer_reader.h"
#include "drivers/iio_polled_reader.h"
#include "drivers/reconnect.h"
#include "drivers/source.h"
#include "drivers/source_uri.h"
#include "drivers/spsc_ring.h"
#include "drivers/time_guard.h"
#include "model/base/unique_fd.h"

namespace gyrod {

struct IioOptions {
    std::string device;          // name or label; "" = first device with anglvel channels
    std::string context_uri;     // libiio context URI; "" = local
    double rate_hz = 0;          // sampling_frequency to set; 0 = leave the device's
    std::string trigger;         // trigger to attach; "" = leave as is
    std::string accel_device;    // separate accel device, name or label; "" = the gyro device's own accel
    double accel_stale_s = 1.0;  // no accel readings this long: samples go out without accel (s)
    bool has_mount_override = false;
    Mat3 mount_override = Mat3::Identity();  // sensor -> body rotation
    double buffer_s = 0.020;                 // one refill covers at most this long (s)
    double refill_timeout_s = 0.5;           // a refill with no data this long is a stall (s)
    double reopen_after_s = 5.0;             // a stall this long reopens the device (s)
    double retry_initial_s = 0.1;            // first reconnect attempt after a loss (s)
    double retry_max_s = 5.0;                // reconnect backoff cap (s)
    double presence_check_s = 0.5;           // a local device not found is looked for this often (s)
    double poll_hz = 100;                    // _raw polling rate when the device has no buffer (Hz)
};

Result<IioOptions> iio_options_from_uri(SourceUri& uri);

class IioSource final : public Source {
public:
    IioSource(IioOptions options, std::string uri);
    ~IioSource() override;

    Status open() override;
    int fd() const override { return wake_fd_.get(); }
    Result<size_t> read(std::span<Sample> out) override;
    std::string device_id() const override;
    std::vector<std::string> legacy_ids() const override;
    double rate_hz() const override { return rate_hz_.load(std::memory_order_relaxed); }
    const std::string& uri() const override { return uri_; }
    SourceHealth health() const override;
    uint64_t generation() const override { return generation_.load(std::memory_order_acquire); }

private:
    // connect(), in steps: context, device, channels, calibration, rate, then
    // a buffer (or polling), then the accel companion.
    Status connect();
    Status find_device();
    Status find_channels();
    Status read_calibration();
    Status apply_rate();
    Status start_buffer();
    void disconnect();

    void run();                          // the reader thread
    bool try_connect(Backoff& backoff);  // false if stopping
    void on_first_connect();
    void on_refill_timeout(double stalled_s);
    void read_scans(size_t n_bytes);
    void poll_once();
    void emit(const Vec3& gyro_sensor, int64_t t_ns, bool has_accel, const Vec3& accel_sensor, int64_t accel_t_ns,
              bool has_temp, double temp_c);
    void wake();
    bool sleep_for(double seconds);  // false if stopping
    // The backoff's wait before the next attempt, cut short when a local IIO
    // device appears or goes (sysfs is looked at every presence_check_s).
    bool wait_to_retry(Backoff& backoff);  // false if stopping

    IioOptions opt_;
    std::string uri_, device_id_;
    Logger log_;
    std::atomic<double> rate_hz_{0};  // applied; written by connect(), read by the loop

    // Reader-thread state (and open(), before the thread starts).
    iio_context* ctx_ = nullptr;
    iio_device* dev_ = nullptr;
    std::string dev_name_;
    iio::Channel gyro_[3], accel_[3], temp_;
    iio::Timestamp ts_;
    bool has_accel_ = false, has_temp_ = false, buffered_ = true;
    bool ever_connected_ = false;
    std::vector<std::string> legacy_ids_;  // under mu_
    bool opened_buffered_ = false;         // the first connection had a buffer; later ones must too
    Mat3 mount_gyro_ = Mat3::Identity(), mount_accel_ = Mat3::Identity();
    IioBufferReader reader_;
    IioPolledReader polled_;
    IioAccelCompanion accel_dev_;
    int64_t last_t_ns_ = 0;
    TimeGuard time_guard_;
    uint64_t next_seq_ = 0;
    bool stalled_ = false;
    bool after_outage_ = false;  // the next time jump is the outage, not an overrun

    // Shown in health(): samples that carried accel, and the latest |accel|.
    std::atomic<uint64_t> accel_samples_{0};
    std::atomic<double> accel_norm_m_s2_{0};

    SpscRing<Sample> ring_;
    UniqueFd wake_fd_;
    std::thread thread_;
    mutable std::mutex mu_;  // reader_ against cancel, device_id_, and the stop condition
    std::condition_variable stop_cv_;
    std::atomic<bool> stop_{false};
    std::atomic<uint64_t> generation_{0};
    LinkHealth health_;
};

}  // namespace gyrod
