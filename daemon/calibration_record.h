// A device's calibration as gyrod keeps it across boots, apart from the
// estimator (as PX4 keeps calibration a value object): the stored state
// (bias, sigma, noise density, boot history) and this boot's part in it.
//
// The policy: nothing is written before this boot has learned something; the
// first calibration of a boot appends one history entry, and later writes of
// the same boot (refining finished, periodic, shutdown) replace that entry;
// the history keeps the newest `history_boots`.
#pragma once
#include <cstdint>
#include <optional>
#include <string>

#include "daemon/state_store.h"
#include "model/calibrator.h"
#include "model/prior.h"

namespace gyrod {

// What this boot knows, as the calibrator and the sample stream say it.
struct BootCalibration {
    BiasEstimate estimate;
    Vec3 sigma_now_rad_s = Vec3::Zero();  // sigma at the latest sample (process noise included)
    double noise_density_rad_s_sqrt_hz = 0;
    AllanSums allan;  // this boot's and the earlier ones' (the calibrator carries them on)
    bool has_temp = false;
    double temp_c = 0;
    double unix_s = 0;  // wall time now
};

class CalibrationRecord {
public:
    CalibrationRecord(std::string device_id, int history_boots)
        : device_id_(std::move(device_id)), history_boots_(history_boots) {}

    // The state file read at start, if any.
    void restore(DeviceState stored);
    const std::optional<DeviceState>& stored() const { return stored_; }
    // The prior for this boot from the stored history (invalid without one).
    BiasPrior prior(const PriorOptions& options, double now_unix_s) const;

    // After each estimate update: a first calibration or a finished one asks for a write.
    void on_update(const BiasEstimate& e, bool calibration_done);
    void request_save() { save_requested_ = true; }
    // Whether the estimate moved on since the last write (new still blocks, a new state).
    bool changed_since_save(const BiasEstimate& e) const {
        return !saved_any_ || e.updates != saved_updates_ || e.state != saved_state_;
    }
    // Why a write is due now ("calibrated", "periodic"), or nullptr.
    const char* due(int64_t now_ns, double min_interval_s) const;
    // The state to write, with this boot's history entry; nullopt when this
    // boot has learned nothing. Marks the write as done at now_ns.
    std::optional<DeviceState> next_state(const BootCalibration& boot, int64_t now_ns);

private:
    std::string device_id_;
    int history_boots_;
    std::optional<DeviceState> stored_;
    bool save_requested_ = false, calibrated_this_boot_ = false, boot_entry_written_ = false;
    int64_t last_save_ns_ = 0;
    bool saved_any_ = false;
    uint64_t saved_updates_ = 0;
    CalState saved_state_ = CalState::Prior;
};

}  // namespace gyrod
