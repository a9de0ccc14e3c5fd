// One served device, split by job: the source and its calibrator; the
// counters of what arrived (DeviceStats); whether data flows (liveness);
// and the calibration record the state file keeps (calibration_record.h).
#pragma once
#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "daemon/calibration_record.h"
#include "daemon/options.h"
#include "drivers/reconnect.h"
#include "drivers/source.h"
#include "model/base/log.h"
#include "model/calibrator.h"

namespace gyrod {

struct VirtualDevice;

// A device id as every line and file name can carry it: valid UTF-8, and at
// most kMaxDeviceIdJsonBytes once JSON-quoted (a longer one keeps its start
// and gets a hash of the whole, so two long ids stay apart). A source may
// name its device with any bytes (a label, a file name, device=).
constexpr size_t kMaxDeviceIdJsonBytes = 128;
std::string normalize_device_id(std::string_view raw);

// What arrived from a source: samples, gaps in its sequence, what the door
// rejects for every source alike (non-finite values, rates beyond the sanity
// limit, times that do not move forward), and the rate measured from sample
// times.
class DeviceStats {
public:
    static constexpr double kMinTempC = -100, kMaxTempC = 200;  // beyond any sensor's operating range (degC)
    // Counts one sample; false when it is rejected.
    bool count(const Sample& s, double max_abs_rate_rad_s);
    // A sample whose corrected rate would be beyond the sensor's range: not served.
    void count_absurd() { ++absurd_; }
    void count_read_error() { ++read_errors_; }
    uint64_t samples() const { return samples_; }
    uint64_t gaps() const { return gaps_; }
    uint64_t nonfinite() const { return nonfinite_; }
    uint64_t absurd() const { return absurd_; }
    uint64_t out_of_time() const { return out_of_time_; }
    uint64_t read_errors() const { return read_errors_; }
    double rate_measured_hz() const { return rate_measured_hz_; }
    int64_t last_t_ns() const { return last_t_ns_; }
    bool has_temp() const { return has_temp_; }
    double last_temp_c() const { return last_temp_c_; }

private:
    uint64_t samples_ = 0, gaps_ = 0, nonfinite_ = 0, absurd_ = 0, out_of_time_ = 0, read_errors_ = 0;
    uint64_t last_seq_ = 0;
    bool have_seq_ = false;
    int64_t last_t_ns_ = 0;
    double period_ema_s_ = 0, rate_measured_hz_ = 0;
    bool has_temp_ = false;
    double last_temp_c_ = 0;
};

// The calibrator's options for one device: its noise model from the
// configuration first, then what the source knows, then the device's stored
// history; otherwise the detector learns it online.
CalibratorOptions calibrator_options_for(const DaemonOptions& opt, const SourceNoise& source_noise, double rate_hz,
                                         const DeviceState* stored);

// One configured source and everything gyrod keeps of it. A device is
// started (its source opened) and, from its first sample on, calibrated: its
// id and rate are final then, so that is when its state file is read and its
// calibrator made. Until then it is listed as no-data, with the reason.
struct Device {
    static constexpr size_t kBatch = 64;  // samples read per source read()

    Device(int index, std::string uri, std::unique_ptr<Source> source);

    int index;  // stable for the life of the process (DEVICES, the binary record)
    std::string uri;
    std::string configured_id;  // the id its URI names: what a reload matches on
    std::unique_ptr<Source> source;
    std::string id, id_json;  // the state-store key, and it JSON-quoted for RATE lines
    std::string frame_json;   // the body frame's name (frame=, else the id), JSON-quoted
    Logger log;

    // Starting: a source that cannot open now is tried again, 1 s growing to 30 s.
    bool started = false;
    std::string start_error;
    Backoff start_backoff{1.0, 30.0};
    int64_t next_start_ns = 0;
    bool presence_absent = false;  // its presence path was missing at the last look

    // Calibration, from the first sample on. The state file is read then, off
    // the loop; until it is, the samples wait in `held`.
    uint64_t state_load_ticket = 0;  // the read under way, 0 none
    int64_t state_load_started_ns = 0;
    std::vector<Sample> held;
    bool reading_paused = false;  // the hold is full: the source is not read until the state has come
    // Calibrating without the prior while its read is still under way: the
    // samples calibrated so far (room reserved at the read's start), to
    // calibrate again from power-up if the state comes while they last.
    std::vector<Sample> since_power_up;
    bool since_power_up_whole = false;  // every sample calibrated is in it
    std::unique_ptr<Calibrator> cal;
    std::unique_ptr<CalibrationRecord> record;
    DeviceStats stats;

    // Liveness: data flowing, stopped (no-data) or ended (a replay finished).
    int64_t last_arrival_ns = 0;
    bool no_data = false, ended = false;
    uint64_t source_generation = 0;  // the source's reopen count, as last seen

    int64_t calibrated_at_ns = 0;           // when a calibration last finished this boot (CLOCK_MONOTONIC), 0 none
    bool state_op_pending = false;          // a forget or import is under way: no writes meanwhile
    int64_t state_reread_ns = 0;            // an unreadable state file is read again from then (0: none due)
    CalState last_state = CalState::Prior;  // for logging state changes
    LogRateLimit motion_log{10.0};          // moving <-> tracking changes at info: one line per 10 s
    uint64_t rejected_logged = 0;
    std::array<Sample, kBatch> batch{};
    // The virtual devices this one is a member of, and its place in each (set at setup and reload).
    std::vector<std::pair<VirtualDevice*, size_t>> arrays;

    // Starting: opens the source, or logs why not (once per reason) and sets
    // the next try on the backoff. True when it opened.
    bool start(int64_t now_ns);
    bool start_due(int64_t now_ns) const { return !started && source && now_ns >= next_start_ns; }
    // Not started again until a reload: a configuration matter (a duplicate device).
    void refuse_start(std::string why);
    // Closed: a start may follow. One that never calibrated reads its state again at its next first sample.
    void stopped();
    // Not started and waiting on the backoff: true once when its presence
    // path (a serial device, a recording) has just appeared; it then starts
    // at the next start_due() check instead of waiting out the backoff.
    bool appeared(int64_t now_ns);
    // Liveness. A batch arrived: true when data had stopped and flows again. A
    // reopened device may have been power-cycled, so it calibrates again.
    bool data_arrived(int64_t now_ns);
    // True once, when no sample came for timeout_s (a replay that ended is not that).
    bool lost_data(int64_t now_ns, double timeout_s);
    // A replay reached its end: true the first time (logged then).
    bool replay_ended(const std::string& why);
    // A read failed: counted, the first one logged.
    void read_failed(const std::string& why);
    // The first sample's state read: samples are held from now on, room for
    // `capacity` of them reserved now (the sample path then allocates nothing).
    void begin_state_load(uint64_t ticket, size_t capacity, size_t late_capacity, int64_t now_ns);
    // A sample calibrated while the read is late: kept while there is room.
    void keep_for_late_prior(const Sample& s) {
        if (!since_power_up_whole) return;
        if (since_power_up.size() < since_power_up.capacity())
            since_power_up.push_back(s);
        else
            since_power_up_whole = false;
    }
    void drop_late_prior_samples();
    bool state_loading() const { return state_load_ticket != 0; }
    // Samples wait (no calibrator yet, its state on its way).
    bool holding() const { return !cal && state_loading(); }
    // Whether a batch more fits in the hold.
    bool hold_has_room() const { return held.size() + kBatch <= held.capacity(); }
    void hold(const Sample& s) { held.push_back(s); }
    // Holding for longer than hold_s: calibrating without the stored state beats waiting on it.
    bool hold_overdue(int64_t now_ns, double hold_s) const {
        return holding() && double(now_ns - state_load_started_ns) * 1e-9 > hold_s;
    }
    // True when `ticket` is the read under way, which ends now.
    bool end_state_load(uint64_t ticket);

    // The state served: "no-data" until the first sample and while data has
    // stopped, else the calibrator's.
    std::string_view served_state() const;
    BiasEstimate estimate() const { return cal ? cal->estimate() : BiasEstimate{}; }
    // The source's health, or why it has not started.
    SourceHealth health() const;
    // This boot's calibration as the record wants it (calibrated devices only).
    BootCalibration boot_calibration(double unix_s) const;
    void set_id(const std::string& new_id);
    std::string frame() const { return source && !source->frame().empty() ? source->frame() : id; }
    // Since a calibration last finished: this boot's, else the stored history's newest (s); -1 never.
    double last_calibration_age_s(int64_t now_ns, double now_unix_s) const;
};

}  // namespace gyrod
