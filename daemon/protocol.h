// Protocol v1 (docs/protocol.md), in one place: every request is parsed here
// and every line gyrod sends is encoded here, as gpsd keeps its JSON in one
// file. The per-sample RATE record is snprintf into a caller buffer, or the
// fixed binary record of <gyrod/binary_record.h>: neither allocates.
#pragma once
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "daemon/clock_offsets.h"
#include "drivers/source.h"
#include "model/base/json.h"
#include "model/base/result.h"
#include "model/calibrator.h"

namespace gyrod {

constexpr int kProtocolVersion = 1;
constexpr double kMinWatchRateHz = 0.01;    // watch "rate" range, 0 aside (Hz)
constexpr double kMaxWatchRateHz = 100000;  // (Hz)
extern const char* const kRelease;          // the project's version (CMake project(VERSION)), e.g. "0.1.0"

// --- Requests ---------------------------------------------------------------

enum class Command { Watch, Unwatch, Status, Devices, Recalibrate, Version, Reload, State, Forget, Import };
enum class WatchFormat { Json, Binary };

// Every request, in one table: the parser, the error that lists the valid
// commands, the server's and the daemon's dispatch, and the docs test read it.
struct CommandSpec {
    Command cmd;
    std::string_view name;
    bool takes_device;       // "device" selects one device ("" = all)
    bool virtual_device_ok;  // a virtual device's id is accepted (it keeps no state of its own)
    bool server_handles;     // answered by the server itself, not the daemon's handler
};
inline constexpr CommandSpec kCommands[] = {
    {Command::Watch, "watch", true, true, true},
    {Command::Unwatch, "unwatch", false, true, true},
    {Command::Status, "status", true, true, false},
    {Command::Devices, "devices", false, true, false},
    {Command::Recalibrate, "recalibrate", true, true, false},
    {Command::Reload, "reload", false, true, false},
    {Command::Version, "version", false, true, true},
    {Command::State, "state", true, false, false},
    {Command::Forget, "forget", true, false, false},
    {Command::Import, "import", true, false, false},
};
const CommandSpec& spec_of(Command cmd);
// "watch, unwatch, ...": the valid commands, as an error lists them.
std::string command_names();

struct Request {
    Command cmd = Command::Status;
    std::string device;                      // "" = all devices (watch, status, recalibrate, state, forget)
    double rate_hz = 0;                      // watch: 0 = every sample; else decimate by averaging (Hz)
    bool raw = false;                        // watch: also send the uncorrected rate
    WatchFormat format = WatchFormat::Json;  // watch: JSON lines or binary records
    int binary_version = 1;                  // watch: the binary record's version (1: 96 bytes, 2: 160)
    bool samples = false;                    // watch: SAMPLE lines, what the source delivered (gyroctl record)
    std::string state_json;                  // import: the "state" object, as JSON text
};

// One request line; the error's message goes into an ERROR reply.
Result<Request> parse_request(std::string_view line);

// --- Replies ----------------------------------------------------------------

std::string error_line(std::string_view message);
std::string version_line();
// WATCH enable=true, echoing the options, with the clock offsets now.
std::string watch_line(const Request& watch, const ClockOffsets& clock);
// A CLOCK line: the offsets moved (a wall-clock step, NTP slewing, a resume).
std::string clock_line(const ClockOffsets& clock);
std::string unwatch_line();

struct DeviceSummary {
    std::string id, source_uri;
    double rate_hz = 0;
    int index = 0;      // stable while gyrod runs: the binary record's device index
    std::string frame;  // the body frame's name ("" = the id)
};
std::string devices_line(std::span<const DeviceSummary> devices);
std::string recalibrate_line(std::span<const std::string> device_ids);
// What a reload did, by device id; and the settings that wait for a restart.
struct ReloadReport {
    std::vector<std::string> added, removed, restarted, unchanged, needs_restart;
};
std::string reload_line(const ReloadReport& report);

// The calibration state gyrod keeps (state, forget, import).
struct StoredState {
    std::string device_id, file;
    std::string state_json;  // the state object (state_object_json), "" when none is stored
    std::string message;     // why there is none, when it is not simply new
};
std::string state_line(std::span<const StoredState> states);
// Each device forgotten, with the path its old file was moved aside to ("" if it had none).
std::string forget_line(std::span<const StoredState> forgotten);
std::string import_line(const StoredState& imported);

// A DEVICE event: data stopped or flows again.
std::string device_line(std::string_view device_id, std::string_view state, std::string_view message);

// A member of a virtual device, as STATUS shows it.
struct ArrayMemberStatus {
    std::string device;
    std::string_view health;  // healthy, disagrees, no-data
    double weight = 0, noise_rad_s = 0, disagreement_sigmas = 0;
    uint64_t exclusions = 0;
    double excluded_at_s = -1;  // sample time of the newest exclusion since the array's start (s); -1 never
};

struct DeviceStatus {
    DeviceSummary summary;
    std::vector<ArrayMemberStatus> members;  // a virtual device's; empty for the others
    double rate_measured_hz = 0;
    std::string_view state;  // the served state, "no-data" included
    BiasEstimate estimate;
    bool has_estimate = true;  // false before any data: bias and bias_sigma go out as null
    uint64_t samples = 0, gaps = 0, nonfinite = 0, absurd = 0, out_of_time = 0, read_errors = 0;
    SourceHealth health;
    bool has_temp = false;
    double temp_c = 0;                                   // the latest sample's (degC)
    double noise_density_rad_s_sqrt_hz = 0;              // the white noise gyro_sigma uses (0 = not yet known)
    double bias_instability_rad_s = 0;                   // B the sigma floor uses (rad/s)
    std::string_view bias_instability_from = "assumed";  // told, learned or assumed
    double rrw_rad_s_sqrt_s = 0;                         // K the process noise uses, largest axis (rad/s/sqrt(s))
    Vec3 rrw_axes_rad_s_sqrt_s = Vec3::Zero();           // the same per axis (rad/s/sqrt(s))
    std::string_view rrw_from = "none";                  // told, learned or none (0)
    double last_calibration_age_s = -1;  // since a calibration last finished, this boot or stored; -1 never
    // What this device's boots taught of its settling (docs/protocol.md, STATUS).
    struct Settling {
        double settle_s = 0;                        // still data later than this after power-up are settled (s)
        Vec3 transient_sigma_rad_s = Vec3::Zero();  // the transient's amplitude expected, 1 sigma (rad/s)
        double early_offset_probability = 0;        // that the early data carry more (-)
        double offset_in_progress_probability = 0;  // that an offset is still on before settle_s (-)
        int boots = 0;                              // earlier boots that taught the two
        std::string_view shape = "exponential";     // the transient's shape: exponential or learned
        int profiles = 0;                           // earlier boots' settling profiles it was weighed on
        double shape_sigmas = NAN;                  // how far they stood beyond the exponential (-); NaN: not weighed
        double shape_possible = 0;                  // share of a shape not learned the sigma takes (-)
    } settling;
};
struct DaemonStatus {
    double uptime_s = 0;
    size_t clients = 0;
    uint64_t drops = 0, state_writes = 0, state_write_errors = 0;
    size_t state_unsaved_devices = 0;
    uint64_t reloads = 0, reloads_refused = 0;  // configuration reloads applied, and refused
    std::vector<DeviceStatus> devices;
};
std::string status_line(const DaemonStatus& status);

// --- The per-sample record --------------------------------------------------

struct RateRecord {
    std::string_view device_json;  // device id, already JSON-escaped and quoted
    std::string_view frame_json;   // the body frame's name, likewise ("" = not sent)
    uint64_t seq = 0;
    int64_t t_ns = 0;
    Vec3 gyro_rad_s;  // corrected
    Vec3 raw_rad_s;   // uncorrected (sent with raw=true)
    Vec3 bias_rad_s, sigma_rad_s;
    // The corrected rate's 1-sigma as a measurement: the bias sigma and the
    // white noise of one served sample (noise_rad_s) in quadrature.
    Vec3 gyro_sigma_rad_s;
    double noise_rad_s = 0;  // white noise of one sample at the source rate, rad/s
    Vec3 accel_m_s2;         // body frame (valid if has_accel)
    double temp_c = 0;       // (valid if has_temp)
    bool has_accel = false, has_temp = false;
    std::string_view state;
    uint8_t state_code = 0;  // CalState as an integer, for the binary record
};

// What a served record says of one sample besides the estimate.
struct RateInput {
    std::string_view device_json, frame_json;
    uint64_t seq = 0;
    int64_t t_ns = 0;
    Vec3 raw_rad_s = Vec3::Zero();
    double noise_rad_s = 0;  // white noise of one sample, rad/s (0 = unknown: gyro_sigma is the bias sigma)
    bool has_accel = false, has_temp = false;
    Vec3 accel_m_s2 = Vec3::Zero();
    double temp_c = 0;
};

// The record of one sample as served: corrected = raw - bias.
RateRecord make_rate_record(const RateInput& in, const Vec3& bias_rad_s, const Vec3& sigma_rad_s, CalState state);
inline RateRecord make_rate_record(const RateInput& in, const BiasEstimate& e) {
    return make_rate_record(in, e.bias_rad_s, e.sigma_rad_s, e.state);
}
// sqrt(sigma^2 + noise^2) per axis.
Vec3 measurement_sigma(const Vec3& bias_sigma_rad_s, double noise_rad_s);

// Writes the RATE line without its closing "}\n" (the server appends per-client
// fields). Returns the length, or 0 if it did not fit.
size_t format_rate_prefix(char* buf, size_t cap, const RateRecord& r, bool raw);
// Closes a RATE line at buf + n: ",\"drops\":N}\n" when with_drops, else "}\n". Returns the new length.
size_t finish_rate_line(char* buf, size_t n, size_t cap, bool with_drops, uint64_t drops);

// A SAMPLE line without its closing "}\n": one sample as the source delivered
// it, before any check, with every digit of each double (%.17g; non-finite as
// null). Returns the length, or 0 if it did not fit.
size_t format_sample_prefix(char* buf, size_t cap, std::string_view device_json, const Sample& s);

// The binary RATE record, kBinaryRecordBytes long (version 1) or
// kBinaryRecordV2Bytes (version 2). Returns the length written.
size_t format_binary(char* out, const RateRecord& r, uint32_t device_index, uint64_t drops, int version);

}  // namespace gyrod
