#include "daemon/device.h"

#include <unistd.h>

#include <cinttypes>
#include <climits>
#include <cmath>
#include <cstdio>

#include "daemon/protocol.h"
#include "model/base/clock.h"
#include "model/base/rng.h"
#include "model/base/text.h"

namespace gyrod {

bool DeviceStats::count(const Sample& s, double max_abs_rate_rad_s) {
    if (!s.gyro_rad_s.allFinite() || (s.has_accel && !s.accel_m_s2.allFinite()) ||
        (s.has_temp && !std::isfinite(s.temp_c))) {
        ++nonfinite_;  // rejected at the door
        return false;
    }
    // A temperature no sensor works at would steer the prior's temperature model anywhere.
    if (s.gyro_rad_s.cwiseAbs().maxCoeff() > max_abs_rate_rad_s ||
        (s.has_temp && (s.temp_c < kMinTempC || s.temp_c > kMaxTempC))) {
        ++absurd_;  // beyond any gyro's range: a broken source, not a rotation
        return false;
    }
    if (have_seq_ && s.t_ns <= last_t_ns_) {
        ++out_of_time_;  // the sources' time policy should have caught it
        return false;
    }
    if (have_seq_ && s.seq != last_seq_ + 1) gaps_ += s.seq > last_seq_ ? s.seq - last_seq_ - 1 : 1;
    if (have_seq_ && s.t_ns > last_t_ns_ && s.seq == last_seq_ + 1) {
        // Average the period, not 1/period: bunched arrivals would inflate the rate.
        const double dt_s = double(s.t_ns - last_t_ns_) * 1e-9;
        period_ema_s_ = period_ema_s_ == 0 ? dt_s : period_ema_s_ + 0.01 * (dt_s - period_ema_s_);
        rate_measured_hz_ = 1.0 / period_ema_s_;
    }
    last_seq_ = s.seq;
    last_t_ns_ = s.t_ns;
    if (s.has_temp) {
        last_temp_c_ = s.temp_c;
        has_temp_ = true;
    }
    have_seq_ = true;
    ++samples_;
    return true;
}

CalibratorOptions calibrator_options_for(const DaemonOptions& opt, const SourceNoise& sn, double rate_hz,
                                         const DeviceState* stored) {
    CalibratorOptions c = opt.calibrator;
    double density = opt.gyro_noise_density_rad_s_sqrt_hz > 0 ? opt.gyro_noise_density_rad_s_sqrt_hz
                                                              : sn.gyro_noise_density_rad_s_sqrt_hz;
    bool remembered = false;
    if (density == 0 && stored) {
        density = stored->gyro_noise_density_rad_s_sqrt_hz;
        remembered = density > 0;
    }
    if (c.bias_instability_rad_s == 0) c.bias_instability_rad_s = sn.bias_instability_rad_s;
    if (c.rrw_rad_s_sqrt_s == 0) c.rrw_rad_s_sqrt_s = sn.rrw_rad_s_sqrt_s;
    if (c.stationarity.gyro_noise_rad_s == 0 && density > 0) {
        c.stationarity.gyro_noise_rad_s = density * std::sqrt(rate_hz);
        c.stationarity.gyro_noise_remembered = remembered;
    }
    return c;
}

std::string normalize_device_id(std::string_view raw) {
    std::string id = valid_utf8(raw);
    if (json_quote(id).size() <= kMaxDeviceIdJsonBytes) return id;
    // A hash of the whole id, then as much of its start as fits beside it.
    char suffix[24];
    std::snprintf(suffix, sizeof suffix, "~%016" PRIx64, hash_name(raw));
    std::string head = id;
    while (!head.empty() && json_quote(head + suffix).size() > kMaxDeviceIdJsonBytes) {
        head.pop_back();
        while (!head.empty() && (static_cast<unsigned char>(head.back()) & 0xC0) == 0x80)
            head.pop_back();  // whole characters
        if (!head.empty() && static_cast<unsigned char>(head.back()) >= 0xC0) head.pop_back();
    }
    return head + suffix;
}

Device::Device(int index_, std::string uri_, std::unique_ptr<Source> source_)
    : index(index_), uri(std::move(uri_)), source(std::move(source_)), log("daemon", "") {
    configured_id = normalize_device_id(source->device_id());
    set_id(configured_id);
}

void Device::set_id(const std::string& new_id) {
    id = normalize_device_id(new_id);
    id_json = json_quote(id);
    frame_json = json_quote(frame());
    log.set_subject(id);
}

double Device::last_calibration_age_s(int64_t now_ns, double now_unix_s) const {
    if (calibrated_at_ns != 0) return double(now_ns - calibrated_at_ns) * 1e-9;
    if (record && record->stored() && !record->stored()->history.empty())
        return std::max(0.0, now_unix_s - record->stored()->history.back().unix_s);
    return -1;
}

bool Device::start(int64_t now_ns) {
    if (auto st = source->open(); !st.ok()) {
        const double wait_s = start_backoff.next_s();
        if (st.error().message != start_error)
            log.warn("cannot start %s: %s; trying again in %.0f s, serving on", uri.c_str(), st.error().message.c_str(),
                     wait_s);
        start_error = st.error().message;
        next_start_ns = now_ns + s_to_ns(wait_s);
        const std::string path = source->presence_path();
        presence_absent = !path.empty() && ::access(path.c_str(), F_OK) != 0;
        return false;
    }
    started = true;
    start_error.clear();
    start_backoff.reset();
    log.info("opened %s", uri.c_str());
    return true;
}

void Device::refuse_start(std::string why) {
    start_error = std::move(why);
    next_start_ns = INT64_MAX;
}

void Device::stopped() {
    started = false;
    reading_paused = false;
    source.reset();
    if (!cal) {
        state_load_ticket = 0;
        held.clear();
        drop_late_prior_samples();
    }
}

void Device::begin_state_load(uint64_t ticket, size_t capacity, size_t late_capacity, int64_t now_ns) {
    held.clear();
    held.reserve(capacity + kBatch);
    since_power_up.clear();
    since_power_up.reserve(late_capacity);
    since_power_up_whole = late_capacity > 0;
    state_load_ticket = ticket;
    state_load_started_ns = now_ns;
}

void Device::drop_late_prior_samples() {
    since_power_up_whole = false;
    std::vector<Sample>().swap(since_power_up);  // off the sample path: its memory goes back
}

bool Device::end_state_load(uint64_t ticket) {
    if (ticket == 0 || ticket != state_load_ticket) return false;
    state_load_ticket = 0;
    return true;
}

bool Device::appeared(int64_t now_ns) {
    if (started || !source || next_start_ns == INT64_MAX) return false;
    const std::string path = source->presence_path();
    if (path.empty()) return false;
    const bool absent = ::access(path.c_str(), F_OK) != 0;
    const bool came = presence_absent && !absent;
    presence_absent = absent;
    if (came) {
        log.info("%s appeared; starting it now", path.c_str());
        start_backoff.reset();  // udev may still be setting it up: the next tries come quickly
        next_start_ns = now_ns;
    }
    return came;
}

bool Device::data_arrived(int64_t now_ns) {
    last_arrival_ns = now_ns;
    if (const uint64_t gen = source->generation(); gen != source_generation) {
        // Keep serving the bias we have and calibrate again at the next stillness.
        source_generation = gen;
        log.notice("device reopened; recalibrating from the current bias");
        if (cal) cal->recalibrate();
    }
    if (!no_data) return false;
    log.notice("data flowing again");
    no_data = false;
    return true;
}

bool Device::replay_ended(const std::string& why) {
    if (ended) return false;
    ended = true;
    log.notice("%s", why.c_str());
    return true;
}

void Device::read_failed(const std::string& why) {
    stats.count_read_error();
    if (stats.read_errors() == 1) log.warn("read: %s", why.c_str());
}

bool Device::lost_data(int64_t now_ns, double timeout_s) {
    if (!cal || ended || no_data || last_arrival_ns == 0 || double(now_ns - last_arrival_ns) * 1e-9 <= timeout_s)
        return false;
    no_data = true;
    log.warn("no data for %.1f s", timeout_s);
    return true;
}

std::string_view Device::served_state() const {
    if (ended) return "ended";
    return no_data || !cal ? "no-data" : to_string(cal->estimate().state);
}

SourceHealth Device::health() const {
    if (started && ended) {  // a replay that finished: no longer connected, and why
        SourceHealth h = source->health();
        h.connected = false;
        h.last_error = "the recording ended";
        return h;
    }
    if (started) return source->health();
    SourceHealth h;
    h.connected = false;
    h.last_error = start_error;
    return h;
}

BootCalibration Device::boot_calibration(double unix_s) const {
    BootCalibration b;
    b.estimate = cal->estimate();
    b.sigma_now_rad_s = cal->sigma_at(stats.last_t_ns());
    b.noise_density_rad_s_sqrt_hz = cal->detector().gyro_noise_density_rad_s_sqrt_hz();
    b.allan = cal->allan_sums();
    b.has_temp = stats.has_temp();
    b.temp_c = stats.last_temp_c();
    b.unix_s = unix_s;
    return b;
}

}  // namespace gyrod
