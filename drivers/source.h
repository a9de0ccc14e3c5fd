// A device that produces Samples, read from the event loop when fd() is
// readable. It knows nothing of bias or clients.
//
// open() starts it. An error means it cannot start now (the tty or the
// recording is not there, the port is taken): the daemon lists the device as
// no-data with that reason and calls open() again later. A source whose
// device may be lost afterwards (IIO, phone links) reconnects by itself and
// tells how it goes in health().
#pragma once
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "drivers/sample.h"
#include "model/base/result.h"

namespace gyrod {

// Source rates any driver accepts (a recording's, a URI's rate=) (Hz).
constexpr double kMinSourceRateHz = 1;
constexpr double kMaxSourceRateHz = 100000;

// What a source knows of its own noise; zero means unknown.
struct SourceNoise {
    double gyro_noise_density_rad_s_sqrt_hz = 0;  // white noise density N (rad/s/sqrt(Hz))
    double bias_instability_rad_s = 0;            // B (rad/s)
    double rrw_rad_s_sqrt_s = 0;                  // K (rad/s/sqrt(s))
};

// How a device has been behaving, for status; all zero for sources that
// cannot fail this way.
struct SourceHealth {
    bool connected = true;
    uint64_t reconnects = 0;   // times the device came back after a loss
    uint64_t stalls = 0;       // reads that timed out with no data
    uint64_t overruns = 0;     // samples lost before gyrod saw them (timestamp jumps, full hand-off)
    uint64_t time_errors = 0;  // timestamps back or jumping ahead, not served (drivers/time_guard.h)
    std::string last_error;    // the latest fault, "" if none
    // Source-specific figures (rejected lines per reason, clock skew, ...), for status.
    std::vector<std::pair<std::string, double>> extra;
};

class Source {
public:
    virtual ~Source() = default;

    virtual Status open() = 0;
    // Readable when read() may return samples; -1 if the source has none yet.
    virtual int fd() const = 0;
    // Up to out.size() samples; 0 when none are ready. An Error with ENODATA
    // means the stream ended (replay finished); other errors are faults.
    virtual Result<size_t> read(std::span<Sample> out) = 0;

    // Stable across boots: the key into the state store. Known once a sample
    // has arrived; before that it may still change (an IIO device found by
    // its channels is named when it is found).
    virtual std::string device_id() const = 0;
    // Ids earlier versions of gyrod gave this device, whose state files are
    // migrated to device_id() (docs/architecture.md, "Device identity").
    virtual std::vector<std::string> legacy_ids() const { return {}; }
    virtual double rate_hz() const = 0;
    virtual SourceNoise noise() const { return {}; }
    virtual const std::string& uri() const = 0;
    virtual SourceHealth health() const { return {}; }
    // Incremented each time the device is reopened after a loss: it may have
    // been power-cycled, so its turn-on bias may be new.
    virtual uint64_t generation() const { return 0; }
    // A path whose appearance means an open that failed may now succeed (a
    // serial device, a recording); "" = none. The daemon looks for it every
    // tick, so a device plugged in late starts at once, whatever the backoff.
    virtual std::string presence_path() const { return {}; }

    // The body frame's name for clients (frame= on any URI; "" = the device id).
    const std::string& frame() const { return frame_; }
    void set_frame(std::string frame) { frame_ = std::move(frame); }

private:
    std::string frame_;
};

// The longest frame= name (bytes).
constexpr size_t kMaxFrameBytes = 64;

// A source scheme as registered in drivers/source_factory.cpp.
struct SchemeInfo {
    std::string_view name;     // "sim", without the colon
    std::string_view summary;  // one line, for --help
    bool mounted;              // mount= applied by MountedSource (iio: applies it itself)
};
std::vector<SchemeInfo> source_schemes();
std::string source_scheme_list();  // "sim:, file:, ...", in registration order

// Builds a source from its URI (one of source_schemes()). Unknown schemes or keys give an
// error that names the offending part. Does not open it.
Result<std::unique_ptr<Source>> make_source(std::string_view uri);

}  // namespace gyrod
