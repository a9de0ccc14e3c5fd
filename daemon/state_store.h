// One state file per device id: JSON with a schema version and a CRC-32.
// Writes go to a temp file, fsync, rename, then fsync of the directory, so a
// crash at any moment leaves either the old or the new state. A file that
// does not parse or check is moved aside as *.corrupt and never crashes us.
#pragma once
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "model/base/result.h"
#include "model/base/unique_fd.h"
#include "model/prior.h"

namespace gyrod {

constexpr int kStateSchema = 1;
// A state file is a few kB (32 boots of history); anything near this is not one.
constexpr size_t kMaxStateFileBytes = size_t(1) << 20;

struct DeviceState {
    std::string device_id;
    Vec3 bias_rad_s = Vec3::Zero();
    Vec3 sigma_rad_s = Vec3::Zero();
    double temp_c = 0;
    bool has_temp = false;
    double unix_s = 0;
    std::string method;
    double still_s = 0;
    std::vector<BootRecord> history;  // oldest first
    double gyro_noise_density_rad_s_sqrt_hz = 0;
    AllanSums allan;  // the still data's Allan sums over the device's boots, for its bias instability
};

struct LoadResult {
    std::optional<DeviceState> state;  // empty: new device, or the file was bad
    bool corrupt = false;              // the file was moved aside
    // The file is there but could not be read (EIO, EMFILE, ...): it must
    // not be written over until a later read gets it.
    bool unreadable = false;
    std::string message;  // what happened, for the log
};

// The state file's name for a device id: one name per id, whatever its bytes
// (docs/architecture.md, "Device identity").
std::string state_file_name(const std::string& device_id);

class StateStore {
public:
    explicit StateStore(std::string dir) : dir_(std::move(dir)) {}
    // The directory must be ours (or root's) and not writable by group or
    // others, who could plant or swap state files: else nothing is read from
    // or written to it, and this says why. Call once at startup.
    Status check_dir();
    std::string path_for(const std::string& device_id) const;
    LoadResult load(const std::string& device_id) const;
    // The state a device had under an older id: loaded, written under the new
    // id, and the old file kept aside as *.migrated. Empty when there is none.
    LoadResult migrate(const std::string& old_id, const std::string& new_id);
    Status save(const DeviceState& state);
    // An operator's "forget": the state file is moved aside as *.forgotten
    // (the one before is replaced). Returns that path, or "" when there was none.
    Result<std::string> forget(const std::string& device_id);
    uint64_t writes() const { return writes_; }
    uint64_t write_errors() const { return write_errors_; }
    const std::string& dir() const { return dir_; }

private:
    void adopt_legacy_file(const std::string& device_id) const;
    std::string dir_;
    std::string unsafe_;  // why the directory is not used, "" when it is
    std::atomic<uint64_t> writes_{0}, write_errors_{0};
};

// Writes state files on its own thread so that fsync never stalls the event
// loop. submit() hands over the newest state of a device (an older pending one
// is replaced: only the latest matters). A failed write is kept and retried
// every retry interval until it succeeds or a newer state replaces it, so an
// unwritable directory that comes back loses nothing. flush() tries every
// pending and failed state once more (one whose write was under way and
// fails, too) and waits for those attempts.
class StateWriter {
public:
    explicit StateWriter(StateStore& store, double retry_interval_s = 5.0);
    ~StateWriter();  // flushes, then joins
    void submit(DeviceState state);
    void flush();
    // Forgets what is pending for a device, and waits for a write under way.
    void drop(const std::string& device_id);
    // Runs `job` on the writer thread once the states pending now are
    // written: the disk work of a request (state, forget, import), so that
    // no request waits on the disk on the event loop.
    void post(std::function<void()> job);
    // From a job: forgets what is pending or failed for a device (no write
    // of it is under way while a job runs).
    void discard(const std::string& device_id);
    size_t failing() const;  // devices whose newest state is not on disk

private:
    void run();
    StateStore& store_;
    const std::chrono::nanoseconds retry_interval_;
    mutable std::mutex mu_;
    std::condition_variable cv_, idle_cv_;
    std::map<std::string, DeviceState> pending_, failed_;
    std::map<std::string, uint64_t> failures_;  // consecutive failures per device, for quiet logging
    std::deque<std::function<void()>> jobs_;
    std::chrono::steady_clock::time_point retry_at_{};
    bool busy_ = false, stop_ = false;
    bool retry_in_flight_ = false;  // flush() came while a write was under way
    std::thread thread_;
};

// The exclusive lock on dir/gyrod.lock (flock), with our pid in it. Fails
// when another process holds it, naming that process's pid.
Result<UniqueFd> lock_state_dir(const std::string& dir);

std::string serialize_state(const DeviceState& s);  // with checksum, newline-terminated
Result<DeviceState> parse_state(std::string_view text);
// One state object as `gyroctl state export` prints it (compact, with its checksum).
std::string state_object_json(const DeviceState& state);
// A state an operator imports: the export's form; "crc32" is checked when
// present, and "device" and "schema" may be left out (factory provisioning).
// Bias and sigma must be plausible.
Result<DeviceState> parse_state_import(std::string_view text, double max_abs_bias_rad_s);

}  // namespace gyrod
