#include "daemon/calibration_record.h"

namespace gyrod {

void CalibrationRecord::restore(DeviceState stored) { stored_ = std::move(stored); }

BiasPrior CalibrationRecord::prior(const PriorOptions& options, double now_unix_s) const {
    if (!stored_) return {};
    BiasPrior p = prior_from_history(stored_->history, options, now_unix_s);
    p.allan = stored_->allan;
    return p;
}

void CalibrationRecord::on_update(const BiasEstimate& e, bool calibration_done) {
    if (e.state == CalState::Calibrated && !calibrated_this_boot_) {
        calibrated_this_boot_ = true;
        save_requested_ = true;
    }
    if (calibration_done) save_requested_ = true;
}

const char* CalibrationRecord::due(int64_t now_ns, double min_interval_s) const {
    if (save_requested_) return "calibrated";
    if (calibrated_this_boot_ && double(now_ns - last_save_ns_) * 1e-9 >= min_interval_s) return "periodic";
    return nullptr;
}

std::optional<DeviceState> CalibrationRecord::next_state(const BootCalibration& boot, int64_t now_ns) {
    save_requested_ = false;
    const BiasEstimate& e = boot.estimate;
    if (e.updates == 0 && !calibrated_this_boot_) return std::nullopt;  // nothing learned this boot
    DeviceState s = stored_.value_or(DeviceState{});
    s.device_id = device_id_;
    s.bias_rad_s = e.bias_rad_s;
    s.sigma_rad_s = boot.sigma_now_rad_s;
    s.unix_s = boot.unix_s;
    s.method = std::string(to_string(e.method));
    s.still_s = e.still_s;
    s.gyro_noise_density_rad_s_sqrt_hz = boot.noise_density_rad_s_sqrt_hz;
    s.allan = boot.allan;
    s.has_temp = boot.has_temp;
    s.temp_c = boot.temp_c;
    if (calibrated_this_boot_) {
        // This boot's entry: replace it if already written this boot, else append.
        // The boot's own measure of its bias and transient: the next boots
        // learn the device's spread from these, not from estimates the prior
        // already pulled in.
        BootRecord b = boot_record(e, s.still_s, s.unix_s, boot.has_temp, boot.temp_c);
        if (!e.has_own_bias) b.sigma_rad_s = s.sigma_rad_s;
        if (boot_entry_written_)
            s.history.back() = b;
        else
            s.history.push_back(b);
        while (int(s.history.size()) > history_boots_) s.history.erase(s.history.begin());
        boot_entry_written_ = true;
    }
    stored_ = s;
    last_save_ns_ = now_ns;
    saved_any_ = true;
    saved_updates_ = e.updates;
    saved_state_ = e.state;
    return s;
}

}  // namespace gyrod
