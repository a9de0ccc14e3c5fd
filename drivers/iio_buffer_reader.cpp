#include "drivers/iio_buffer_reader.h"

#include <iio.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

#include "model/base/clock.h"

namespace gyrod {

Status IioBufferReader::open(iio_device* dev, const std::string& dev_name, size_t scan_bytes, const iio::Timestamp& ts,
                             double rate_hz, size_t samples, bool blocking, const Logger& log, bool trigger_hint) {
    close();
    ts_ = ts;
    scan_bytes_ = scan_bytes;
    period_ns_ = 1e9 / rate_hz;
    buf_ = iio_device_create_buffer(dev, samples, false);
    if (!buf_) {
        const int e = errno ? errno : EIO;
        return make_error(e, "iio: " + dev_name + ": cannot create a buffer of " + std::to_string(samples) +
                                 " samples: " + std::strerror(e) +
                                 (trigger_hint ? " (does the device need a trigger? name one with trigger=)" : ""));
    }
    if (int r = iio_buffer_set_blocking_mode(buf_, blocking); r < 0)
        return make_error(
            -r, "iio: " + dev_name + ": " + (blocking ? "blocking" : "non-blocking") + " mode: " + iio::errno_text(r));
    const ptrdiff_t step = iio_buffer_step(buf_);
    if (step > 0 && size_t(step) != scan_bytes_)
        log.warn("libiio sizes a scan at %td bytes, the kernel at %zu; using the kernel's", step, scan_bytes_);
    staging_.assign(samples * std::max(scan_bytes_, size_t(std::max<ptrdiff_t>(step, 1))) + scan_bytes_, 0);
    staging_.clear();  // capacity stays: no allocation per refill
    return Ok{};
}

void IioBufferReader::close() {
    if (buf_) iio_buffer_destroy(buf_);
    buf_ = nullptr;
}

void IioBufferReader::cancel() {
    if (buf_) iio_buffer_cancel(buf_);
}

ssize_t IioBufferReader::refill() { return buf_ ? iio_buffer_refill(buf_) : -EBADF; }

void IioBufferReader::stage(size_t n_bytes) {
    // Scans are a byte stream: a refill need not end on a scan boundary when
    // libiio and the kernel disagree on the scan size, so the remainder waits.
    const auto* data = static_cast<const uint8_t*>(iio_buffer_start(buf_));
    n_bytes = std::min(n_bytes, size_t(static_cast<const uint8_t*>(iio_buffer_end(buf_)) - data));
    const size_t room = staging_.capacity() - staging_.size();
    staging_.insert(staging_.end(), data, data + std::min(n_bytes, room));
}

int64_t IioBufferReader::clock_offset_ns(int64_t arrival_ns) const {
    return ts_.present() && ts_.clock >= 0 ? clock_ns(ts_.clock) - arrival_ns : 0;
}

}  // namespace gyrod
