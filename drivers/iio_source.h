// iio: any mainline IIO gyro through libiio buffered capture.
//
//   iio:[NAME-OR-LABEL][@CONTEXT-URI][,rate=HZ][,trigger=NAME][,mount=a:b:c;d:e:f;g:h:i]
//       [,accel=NAME-OR-LABEL][,buffer_ms=20][,timeout_ms=500][,poll_hz=100]
//
// accel= reads the accelerometer from a separate device of the same context
// (many IMUs register gyro and accel apart, e.g. st_lsm6dsx, bmi088). Its
// readings are attached to the gyro samples by time (the latest one at or
// before each gyro sample). Accel is optional to gyrod: if that device stops,
// gyro rates flow on without it.
//
// No context means the local one; no name means the first device with anglvel
// scan channels. Rates come out in rad/s in the body frame: (raw + offset) *
// scale, then the mount matrix (in_anglvel_mount_matrix, else mount_matrix,
// else identity; mount= overrides both).
//
// Threading: a dedicated reader thread does the blocking iio_buffer_refill()
// and hands samples to the event loop through a lock-free SPSC ring, waking it
// with an eventfd. Not the buffer poll fd: the local backend's refill blocks
// until the whole buffer is full and the network backend has no poll fd, and
// reconnecting (context rescans, attribute reads) must not stall the loop
// either. The thread owns every libiio object after open().
#pragma once
#include <array>
#include <atomic>
#include <condition_variable>
#include <mutex>
#include <thread>

#include "drivers/iio_scan.h"
#include "drivers/source.h"
#include "drivers/source_uri.h"
#include "drivers/spsc_ring.h"
#include "drivers/unique_fd.h"

struct iio_context;
struct iio_device;
struct iio_buffer;
struct iio_channel;

namespace gyrod {

struct IioOptions {
    std::string device;             // name or label; "" = first device with anglvel channels
    std::string context_uri;        // libiio context URI; "" = local
    double rate_hz = 0;             // sampling_frequency to set; 0 = leave the device's
    std::string trigger;            // trigger to attach; "" = leave as is
    std::string accel_device;       // separate accel device, name or label; "" = the gyro device's own accel
    double accel_stale_s = 1.0;     // no accel readings this long: samples go out without accel (s)
    bool has_mount_override = false;
    Mat3 mount_override = Mat3::Identity();  // sensor -> body rotation
    double buffer_s = 0.020;        // one refill covers at most this long (s)
    double refill_timeout_s = 0.5;  // a refill with no data this long is a stall (s)
    double reopen_after_s = 5.0;    // a stall this long reopens the device (s)
    double retry_max_s = 5.0;       // reconnect backoff cap (s)
    double poll_hz = 100;           // _raw polling rate when the device has no buffer (Hz)
};

Result<IioOptions> iio_options_from_uri(SourceUri& uri);

class IioSource final : public Source {
public:
    IioSource(IioOptions options, std::string uri);
    ~IioSource() override;

    Status open() override;
    int fd() const override { return wake_fd_.get(); }
    Result<size_t> read(std::span<Sample> out) override;
    const std::string& device_id() const override { return device_id_; }
    double rate_hz() const override { return rate_hz_.load(std::memory_order_relaxed); }
    const std::string& uri() const override { return uri_; }
    SourceHealth health() const override;
    uint64_t generation() const override { return generation_.load(std::memory_order_acquire); }

private:
    struct Axis {  // one enabled scan channel
        iio_channel* ch = nullptr;
        ChannelConversion conv;  // offset_bytes filled per buffer from libiio's layout
    };
    Status connect();      // context, device, channels, conversion, buffer; sets rate_hz_
    void disconnect();
    void run();            // the reader thread
    Status compute_layout();  // offsets of the enabled channels, by the kernel's rule
    Status connect_accel();   // accel=: the separate device, its channels and a non-blocking buffer
    void drain_accel();       // reads what the accel device has, without waiting
    bool accel_at(int64_t t_ns, Vec3& accel_sensor) const;  // the latest accel reading at or before t_ns
    void read_buffer(size_t n_bytes);
    void poll_raw();
    void emit(Vec3 gyro_sensor, int64_t t_ns, bool has_accel, const Vec3& accel_sensor, bool has_temp, double temp_c);
    void wake();           // tells the event loop that the ring has samples
    void fault(const std::string& what);
    bool sleep_for(double seconds);  // false if stopping

    IioOptions opt_;
    std::string uri_, device_id_;
    std::atomic<double> rate_hz_{0};  // applied; written by connect(), read by the loop

    // Reader-thread state (and open(), before the thread starts).
    iio_context* ctx_ = nullptr;
    iio_device* dev_ = nullptr;
    iio_buffer* buf_ = nullptr;
    std::string dev_name_;
    Axis gyro_[3], accel_[3], temp_;
    bool has_accel_ = false, has_temp_ = false, has_ts_ = false, buffered_ = true;
    bool opened_buffered_ = false;    // the first open had a buffer; later ones must too
    iio_channel* ts_ch_ = nullptr;
    ScanType ts_type_;
    int ts_clock_ = -1;               // clockid of the device timestamps; -1 = already monotonic
    Mat3 mount_gyro_ = Mat3::Identity(), mount_accel_ = Mat3::Identity();
    size_t samples_per_refill_ = 1;
    size_t scan_bytes_ = 0, ts_offset_ = 0;
    std::vector<uint8_t> staging_;    // a refill plus a partial scan carried over; sized at connect
    int64_t last_t_ns_ = 0;
    uint64_t next_seq_ = 0;
    bool stalled_ = false;
    bool after_outage_ = false;      // the next time jump is the outage, not an overrun

    struct AccelDevice {  // accel=: read beside the gyro, in the reader thread
        iio_device* dev = nullptr;
        iio_buffer* buf = nullptr;
        std::string name;
        Axis axes[3];
        Mat3 mount = Mat3::Identity();
        bool has_ts = false;
        iio_channel* ts_ch = nullptr;
        ScanType ts_type;
        size_t ts_offset = 0, scan_bytes = 0;
        int ts_clock = -1;
        double rate_hz = 0;
        std::vector<uint8_t> staging;
        static constexpr size_t kRecent = 64;  // readings kept for the hold by time
        std::array<int64_t, kRecent> t_ns{};
        std::array<Vec3, kRecent> value{};
        size_t count = 0, next = 0;
        int64_t last_data_ns = 0;
    };
    AccelDevice accel_dev_;
    // Shown in health(): samples that carried accel, and the latest |accel|.
    std::atomic<uint64_t> accel_samples_{0};
    std::atomic<double> accel_norm_m_s2_{0};
    std::atomic<bool> accel_stale_{false};  // written by the reader thread only

    SpscRing<Sample> ring_;
    UniqueFd wake_fd_;
    std::thread thread_;
    mutable std::mutex mu_;           // health_, buf_ against cancel, and the stop condition
    std::condition_variable stop_cv_;
    std::atomic<bool> stop_{false};
    std::atomic<uint64_t> generation_{0};
    SourceHealth health_;
};

}  // namespace gyrod
