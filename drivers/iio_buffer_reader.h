// One buffered IIO device: its libiio buffer, the bytes of a refill staged
// as whole scans, and each scan's time. The gyro reads it blocking (the
// device paces the reader thread); a separate accel device reads it
// non-blocking, after each gyro refill. Allocates only in open().
#pragma once
#include <sys/types.h>

#include <cstdint>
#include <vector>

#include "drivers/iio_discovery.h"

struct iio_buffer;

namespace gyrod {

class IioBufferReader {
public:
    IioBufferReader() = default;
    ~IioBufferReader() { close(); }
    IioBufferReader(const IioBufferReader&) = delete;
    IioBufferReader& operator=(const IioBufferReader&) = delete;

    // A buffer of `samples` scans of `scan_bytes` (the kernel's size, from
    // iio::enable_and_place) on the enabled channels. The error says whether
    // a trigger may be missing (`trigger_hint`).
    Status open(iio_device* dev, const std::string& dev_name, size_t scan_bytes, const iio::Timestamp& ts,
                double rate_hz, size_t samples, bool blocking, const Logger& log, bool trigger_hint = false);
    void close();
    bool is_open() const { return buf_ != nullptr; }
    // Unblocks a refill waiting in another thread (the caller serialises with open/close).
    void cancel();

    // Bytes read, or a negative errno (-ETIMEDOUT/-EAGAIN: nothing yet).
    ssize_t refill();
    // Every whole scan of the last refill, oldest first, as fn(scan, t_ns);
    // a partial scan waits for the next refill. Returns the scans decoded.
    template <class Fn>
    size_t for_each_scan(size_t n_bytes, int64_t arrival_ns, Fn&& fn);

private:
    void stage(size_t n_bytes);
    int64_t clock_offset_ns(int64_t arrival_ns) const;

    iio_buffer* buf_ = nullptr;
    iio::Timestamp ts_;
    size_t scan_bytes_ = 0;
    double period_ns_ = 0;
    std::vector<uint8_t> staging_;  // a refill plus a partial scan; capacity fixed at open
};

template <class Fn>
size_t IioBufferReader::for_each_scan(size_t n_bytes, int64_t arrival_ns, Fn&& fn) {
    if (scan_bytes_ == 0) return 0;
    stage(n_bytes);
    const size_t count = staging_.size() / scan_bytes_;
    // Device timestamps mapped from their clock; without them, the refill
    // completed now, one sample period apart.
    const int64_t clock_offset = clock_offset_ns(arrival_ns);
    for (size_t i = 0; i < count; ++i) {
        const uint8_t* scan = staging_.data() + i * scan_bytes_;
        const int64_t t_ns = ts_.present() ? decode_scan_element(scan + ts_.offset_bytes, ts_.type) - clock_offset
                                           : arrival_ns - int64_t(double(count - 1 - i) * period_ns_);
        fn(scan, t_ns);
    }
    staging_.erase(staging_.begin(), staging_.begin() + long(count * scan_bytes_));
    return count;
}

}  // namespace gyrod
