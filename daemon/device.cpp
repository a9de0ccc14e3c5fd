#include "daemon/device.h"

#include <cmath>

#include "daemon/protocol.h"

namespace gyrod {

bool DeviceStats::count(const Sample& s, double max_abs_rate_rad_s) {
    if (!s.gyro_rad_s.allFinite() || (s.has_accel && !s.accel_m_s2.allFinite())) {
        ++nonfinite_;  // rejected at the door
        return false;
    }
    if (s.gyro_rad_s.cwiseAbs().maxCoeff() > max_abs_rate_rad_s) {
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
    if (density == 0 && stored) density = stored->gyro_noise_density_rad_s_sqrt_hz;
    if (c.bias_instability_rad_s == 0) c.bias_instability_rad_s = sn.bias_instability_rad_s;
    if (c.rrw_rad_s_sqrt_s == 0) c.rrw_rad_s_sqrt_s = sn.rrw_rad_s_sqrt_s;
    if (c.stationarity.gyro_noise_rad_s == 0 && density > 0)
        c.stationarity.gyro_noise_rad_s = density * std::sqrt(rate_hz);
    return c;
}

Device::Device(int index_, std::string uri_, std::unique_ptr<Source> source_)
    : index(index_), uri(std::move(uri_)), source(std::move(source_)), log("daemon", "") {
    configured_id = source->device_id();
    set_id(configured_id);
}

void Device::set_id(const std::string& new_id) {
    id = new_id;
    id_json = json_quote(id);
    log.set_subject(id);
}

std::string_view Device::served_state() const { return no_data || !cal ? "no-data" : to_string(cal->estimate().state); }

SourceHealth Device::health() const {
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
    b.has_temp = stats.has_temp();
    b.temp_c = stats.last_temp_c();
    b.unix_s = unix_s;
    return b;
}

}  // namespace gyrod
