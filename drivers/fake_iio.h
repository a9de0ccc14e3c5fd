// A fake IIO gyro that the real libiio local backend reads: a sysfs tree under
// /sys/bus/iio/devices and a FIFO at /dev/iio:deviceN, fed with sim: samples
// encoded in any scan layout. Only inside a private mount namespace (tmpfs on
// /sys/bus and /dev), so the host is never touched. For tests and for
// tools/gyro-fake-iio; gyrod itself never links it.
//
// Like the kernel it honours what the reader configures: scans hold only the
// channels whose scan_elements/*_en are 1, laid out by index, and nothing is
// produced while buffer/enable is 0.
#pragma once
#include <atomic>
#include <memory>
#include <mutex>
#include <span>
#include <string>
#include <thread>

#include "drivers/iio_scan.h"
#include "drivers/sample.h"
#include "model/base/result.h"
#include "model/types.h"

namespace gyrod {

struct FakeIioConfig {
    std::string sysfs_root = "/sys/bus/iio/devices";
    std::string dev_root = "/dev";
    int number = 0;  // iio:deviceN
    std::string name = "fake-gyro";
    std::string label;                                   // "" = no label file
    std::string parent;                                  // bus address of the parent device ("1-0068"); "" = none
    std::string sim_uri = "sim:";                        // what the device measures (its rate is the device's)
    ScanType gyro_type;                                  // default le:s16/16>>0
    double gyro_scale = 0.000266316;                     // rad/s per LSB (bmi160 at 500 dps)
    std::string gyro_scale_text;                         // written instead of gyro_scale when set (garbage tests)
    bool per_axis_scale = false;                         // in_anglvel_x_scale... instead of in_anglvel_scale
    double gyro_offset = 0;                              // LSB
    Mat3 mount = Mat3::Identity();                       // sensor -> body, as the driver reports it
    std::string mount_attr = "in_anglvel_mount_matrix";  // or "mount_matrix"; "" = none
    bool with_gyro = true;                               // false: an accel-only device (for accel=)
    bool with_accel = true;
    ScanType accel_type;               // default le:s16/16>>0
    double accel_scale = 0.000598550;  // m/s^2 per LSB (bmi160 at 2 g)
    bool with_temp = false;
    ScanType temp_type;  // default le:s16/16>>0
    bool with_timestamp = true;
    bool buffered = true;                  // false: only _raw attributes
    bool timestamp_clock_writable = true;  // false: current_timestamp_clock is absent
    std::string rates_available;           // sampling_frequency_available; "" = just the sim's rate
    std::string trigger_name;              // "" = no trigger; else a triggerN device of that name
    // Scans reach the FIFO in batches of buffer/watermark, as a kernel's poll
    // wakes a blocking reader. A FIFO cannot also give a non-blocking reader
    // what waits below the watermark, as a kernel does, so a device read that
    // way (gyrod's separate accel) turns this off.
    bool deliver_at_watermark = true;
    double delivery_delay_s = 0;  // scans reach the reader this late (a loaded machine, a slow bus) (s)
};

class FakeIioDevice {
public:
    // unshare(CLONE_NEWNS), make every mount private, then tmpfs on /sys/bus
    // and on /dev (with null, zero, full, random, urandom, tty). Needs root
    // (CAP_SYS_ADMIN); the error says so. Affects this process and its children.
    static Status enter_private_namespace();

    explicit FakeIioDevice(FakeIioConfig config);
    ~FakeIioDevice();

    Status create();                       // the sysfs tree, the FIFO and the streaming thread
    void stall(bool stalled);              // stop producing scans (time still passes)
    Status remove();                       // the device disappears: tree and node gone, the reader sees EOF
    Status restore(bool buffered = true);  // it comes back, fresh (buffer disabled, channels off); buffered=false: a
                                           // different, unbuffered driver

    uint64_t scans_written() const { return scans_written_.load(); }
    uint64_t scans_dropped() const { return scans_dropped_.load(); }
    std::string device_dir() const;  // sysfs_root/iio:deviceN (a link into the parent's directory with a parent)
    std::string node_path() const;
    std::string read_attr(const std::string& rel) const;  // "" if absent

private:
    struct StreamState;
    std::string real_dir() const;
    Status build_tree();
    bool write_channel_attributes(const std::string& dir) const;
    void stream();
    void follow_reader(StreamState& st, int64_t now_ns);
    void write_raw(const StreamState& st, const Sample& last);
    void encode(StreamState& st, std::span<const Sample> samples);
    void deliver(StreamState& st);

    FakeIioConfig cfg_;
    std::atomic<bool> stop_{false}, stalled_{false};
    std::atomic<uint64_t> scans_written_{0}, scans_dropped_{0};
    mutable std::mutex mu_;  // fifo_fd_ and the tree, against remove()/restore()
    int fifo_fd_ = -1;
    bool present_ = false;
    std::thread thread_;
};

}  // namespace gyrod
