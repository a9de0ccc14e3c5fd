#include "daemon/protocol.h"

#include <gyrod/binary_record.h>

#include <algorithm>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>

#include "model/base/json.h"

#include <gyrod/version.h>

namespace gyrod {

const char* const kRelease = GYROD_VERSION_FULL;

using nlohmann::json;

// --- Requests ---------------------------------------------------------------

const CommandSpec& spec_of(Command cmd) {
    for (const CommandSpec& c : kCommands)
        if (c.cmd == cmd) return c;
    return kCommands[0];  // unreachable: every Command is in the table (a unit test checks)
}

std::string command_names() {
    std::string out;
    for (const CommandSpec& c : kCommands) out += (out.empty() ? "" : ", ") + std::string(c.name);
    return out;
}

namespace {
Result<Command> parse_command(const std::string& cmd) {
    for (const CommandSpec& c : kCommands)
        if (c.name == cmd) return c.cmd;
    return make_error(EINVAL, "unknown command \"" + cmd + "\" (" + command_names() + ")");
}

// One option of a request into r; the error names the option.
Status parse_option(const std::string& key, const json& value, const std::string& cmd, Request& r) {
    const bool watch = r.cmd == Command::Watch;
    if (key == "device" && spec_of(r.cmd).takes_device) {
        if (!value.is_string()) return make_error(EINVAL, "\"device\" must be a string");
        r.device = value.get<std::string>();
    } else if (key == "rate" && watch) {
        // 0 is the source's own rate; below kMinWatchRateHz the decimation
        // period would not fit its integer nanoseconds.
        if (!value.is_number() || !(value.get<double>() == 0 ||
                                    (value.get<double>() >= kMinWatchRateHz && value.get<double>() <= kMaxWatchRateHz)))
            return make_error(EINVAL, "\"rate\" must be 0 (the source's rate) or a number of Hz in 0.01..100000");
        r.rate_hz = value.get<double>();
    } else if (key == "raw" && watch) {
        if (!value.is_boolean()) return make_error(EINVAL, "\"raw\" must be true or false");
        r.raw = value.get<bool>();
    } else if (key == "format" && watch) {
        if (!value.is_string() || (value.get<std::string>() != "json" && value.get<std::string>() != "binary"))
            return make_error(EINVAL, "\"format\" must be \"json\" or \"binary\"");
        r.format = value.get<std::string>() == "binary" ? WatchFormat::Binary : WatchFormat::Json;
    } else if (key == "samples" && watch) {
        if (!value.is_boolean()) return make_error(EINVAL, "\"samples\" must be true or false");
        r.samples = value.get<bool>();
    } else if (key == "version" && watch) {
        if (!value.is_number_integer() || (value.get<int64_t>() != 1 && value.get<int64_t>() != 2))
            return make_error(EINVAL, "\"version\" must be 1 (96-byte binary records) or 2 (160 bytes, the whole IMU)");
        r.binary_version = int(value.get<int64_t>());
    } else if (key == "state" && r.cmd == Command::Import) {
        if (!value.is_object()) return make_error(EINVAL, "\"state\" must be an object (gyroctl state export)");
        r.state_json = json_text(value);
    } else {
        return make_error(EINVAL, "unknown option \"" + key + "\" for " + cmd);
    }
    return Ok{};
}
}  // namespace

Result<Request> parse_request(std::string_view line) {
    // A key given twice, at any depth, is an error, not "the last one wins".
    auto parsed = parse_json_strict(line);
    if (!parsed.ok())
        return make_error(
            EINVAL, parsed.error().message == "malformed JSON" ? "malformed JSON request" : parsed.error().message);
    const json& j = *parsed;
    if (!j.is_object() || !j.contains("cmd") || !j["cmd"].is_string())
        return make_error(EINVAL, "request must be an object with a string \"cmd\"");
    const std::string cmd = j["cmd"].get<std::string>();
    auto c = parse_command(cmd);
    if (!c.ok()) return c.error();
    Request r;
    r.cmd = *c;
    for (const auto& [key, value] : j.items()) {
        if (key == "cmd") continue;
        if (auto st = parse_option(key, value, cmd, r); !st.ok()) return st.error();
    }
    if (r.cmd == Command::Import && r.state_json.empty()) return make_error(EINVAL, "import needs a \"state\" object");
    if (r.samples && (r.format != WatchFormat::Json || r.rate_hz != 0 || r.raw))
        return make_error(EINVAL, "\"samples\" streams every sample as JSON: no \"rate\", \"raw\" or binary");
    if (r.cmd == Command::Watch && j.contains("version") && r.format != WatchFormat::Binary)
        return make_error(EINVAL, "\"version\" is the binary record's: JSON lines always carry every field");
    return r;
}

// --- Replies ----------------------------------------------------------------

namespace {
std::string json_line(const json& j) { return json_text(j) + "\n"; }
}  // namespace

std::string error_line(std::string_view message) {
    return json_line(json{{"class", "ERROR"}, {"message", std::string(message)}});
}

std::string version_line() {
    return "{\"class\":\"VERSION\",\"release\":\"" + std::string(kRelease) +
           "\",\"proto\":" + std::to_string(kProtocolVersion) + "}\n";
}

namespace {
std::string clock_fields(const ClockOffsets& c) {
    return "\"clock\":{\"realtime_offset_ns\":" + std::to_string(c.realtime_offset_ns) +
           ",\"boottime_offset_ns\":" + std::to_string(c.boottime_offset_ns) +
           ",\"measured_t_ns\":" + std::to_string(c.measured_t_ns) +
           ",\"uncertainty_ns\":" + std::to_string(c.uncertainty_ns) + "}";
}
}  // namespace

std::string watch_line(const Request& r, const ClockOffsets& clock) {
    const bool binary = r.format == WatchFormat::Binary;
    return "{\"class\":\"WATCH\",\"enable\":true,\"device\":" +
           (r.device.empty() ? std::string("null") : json_quote(r.device)) + ",\"rate\":" + std::to_string(r.rate_hz) +
           ",\"raw\":" + (r.raw ? "true" : "false") + ",\"format\":\"" + (binary ? "binary" : "json") + "\"" +
           (binary ? ",\"version\":" + std::to_string(r.binary_version) : std::string()) + "," + clock_fields(clock) +
           "}\n";
}

std::string clock_line(const ClockOffsets& clock) { return "{\"class\":\"CLOCK\"," + clock_fields(clock) + "}\n"; }

std::string unwatch_line() { return "{\"class\":\"WATCH\",\"enable\":false}\n"; }

std::string devices_line(std::span<const DeviceSummary> devices) {
    json devs = json::array();
    for (const auto& d : devices)
        devs.push_back({{"device", d.id},
                        {"source", d.source_uri},
                        {"rate_hz", d.rate_hz},
                        {"index", d.index},
                        {"frame", d.frame.empty() ? d.id : d.frame}});
    return json_line(json{{"class", "DEVICES"}, {"devices", devs}});
}

namespace {
json stored_json(const StoredState& s) {
    json j{{"device", s.device_id}, {"file", s.file}};
    j["state"] = s.state_json.empty() ? json(nullptr) : json::parse(s.state_json, nullptr, false);
    if (!s.message.empty()) j["message"] = s.message;
    return j;
}
}  // namespace

std::string state_line(std::span<const StoredState> states) {
    json devs = json::array();
    for (const auto& s : states) devs.push_back(stored_json(s));
    return json_line(json{{"class", "STATE"}, {"devices", devs}});
}

std::string forget_line(std::span<const StoredState> forgotten) {
    json devs = json::array();
    for (const auto& s : forgotten) devs.push_back({{"device", s.device_id}, {"moved_to", s.file}});
    return json_line(json{{"class", "FORGET"}, {"devices", devs}});
}

std::string import_line(const StoredState& imported) {
    json j = stored_json(imported);
    j["class"] = "IMPORT";
    return json_line(j);
}

std::string recalibrate_line(std::span<const std::string> device_ids) {
    return json_line(
        json{{"class", "RECALIBRATE"}, {"devices", std::vector<std::string>(device_ids.begin(), device_ids.end())}});
}

std::string reload_line(const ReloadReport& r) {
    return json_line(json{{"class", "RELOAD"},
                          {"added", r.added},
                          {"removed", r.removed},
                          {"restarted", r.restarted},
                          {"unchanged", r.unchanged},
                          {"needs_restart", r.needs_restart}});
}

std::string device_line(std::string_view device_id, std::string_view state, std::string_view message) {
    return json_line(json{{"class", "DEVICE"},
                          {"device", std::string(device_id)},
                          {"state", std::string(state)},
                          {"message", std::string(message)}});
}

namespace {
json vec_json(const Vec3& v) { return {v.x(), v.y(), v.z()}; }

json health_json(const SourceHealth& h) {
    json j{{"connected", h.connected}, {"reconnects", h.reconnects},   {"stalls", h.stalls},
           {"overruns", h.overruns},   {"time_errors", h.time_errors}, {"last_error", h.last_error}};
    for (const auto& [k, v] : h.extra) j[k] = v;
    return j;
}

json device_status_json(const DeviceStatus& d) {
    const BiasEstimate& e = d.estimate;
    json j = {{"device", d.summary.id},
              {"source", d.summary.source_uri},
              {"rate_hz", d.summary.rate_hz},
              {"rate_measured_hz", d.rate_measured_hz},
              {"state", std::string(d.state)},
              {"method", std::string(to_string(e.method))},
              // Before data there is no estimate: a sigma of 0 would read as perfectly known.
              {"bias", d.has_estimate ? vec_json(e.bias_rad_s) : json(nullptr)},
              {"bias_sigma", d.has_estimate ? vec_json(e.sigma_rad_s) : json(nullptr)},
              {"still", e.still},
              {"still_s", e.still_s},
              {"calib_window_s", e.calib_window_s},
              {"samples", d.samples},
              {"gaps", d.gaps},
              {"source_health", health_json(d.health)},
              {"nonfinite", d.nonfinite},
              {"absurd", d.absurd},
              {"out_of_time", d.out_of_time},
              {"read_errors", d.read_errors},
              {"rejected", e.rejected},
              {"frame", d.summary.frame.empty() ? d.summary.id : d.summary.frame},
              {"noise_density_rad_s_sqrt_hz",
               d.noise_density_rad_s_sqrt_hz > 0 ? json(d.noise_density_rad_s_sqrt_hz) : json(nullptr)},
              {"last_calibration_age_s", d.last_calibration_age_s < 0 ? json(nullptr) : json(d.last_calibration_age_s)},
              {"bias_instability_rad_s", d.has_estimate ? json(d.bias_instability_rad_s) : json(nullptr)},
              {"bias_instability_from", d.has_estimate ? json(d.bias_instability_from) : json(nullptr)},
              {"rrw_rad_s_sqrt_s", d.has_estimate ? json(d.rrw_rad_s_sqrt_s) : json(nullptr)},
              {"rrw_axes_rad_s_sqrt_s", d.has_estimate ? vec_json(d.rrw_axes_rad_s_sqrt_s) : json(nullptr)},
              {"rrw_from", d.has_estimate ? json(d.rrw_from) : json(nullptr)}};
    const auto& st = d.settling;
    j["settling"] = d.has_estimate
                        ? json{{"settle_s", st.settle_s},
                               {"transient_sigma_rad_s", vec_json(st.transient_sigma_rad_s)},
                               {"early_offset_probability", st.early_offset_probability},
                               {"offset_in_progress_probability", st.offset_in_progress_probability},
                               {"boots", st.boots},
                               {"shape", st.shape},
                               {"profiles", st.profiles},
                               {"shape_sigmas", std::isfinite(st.shape_sigmas) ? json(st.shape_sigmas) : json(nullptr)},
                               {"shape_possible", st.shape_possible}}
                        : json(nullptr);
    if (d.has_temp) j["temp_c"] = d.temp_c;
    if (!d.members.empty()) {
        json members = json::array();
        for (const auto& m : d.members)
            members.push_back({{"device", m.device},
                               {"health", std::string(m.health)},
                               {"weight", m.weight},
                               {"noise_rad_s", m.noise_rad_s},
                               {"disagreement_sigmas", m.disagreement_sigmas},
                               {"exclusions", m.exclusions},
                               {"excluded_at_s", m.excluded_at_s < 0 ? json(nullptr) : json(m.excluded_at_s)}});
        j["members"] = members;
    }
    return j;
}
}  // namespace

std::string status_line(const DaemonStatus& s) {
    json devs = json::array();
    for (const auto& d : s.devices) devs.push_back(device_status_json(d));
    return json_line(json{{"class", "STATUS"},
                          {"uptime_s", s.uptime_s},
                          {"clients", s.clients},
                          {"drops", s.drops},
                          {"state_writes", s.state_writes},
                          {"state_write_errors", s.state_write_errors},
                          {"state_unsaved_devices", s.state_unsaved_devices},
                          {"reloads", s.reloads},
                          {"reloads_refused", s.reloads_refused},
                          {"devices", devs}});
}

// --- The per-sample record --------------------------------------------------

Vec3 measurement_sigma(const Vec3& bias_sigma_rad_s, double noise_rad_s) {
    return (bias_sigma_rad_s.array().square() + noise_rad_s * noise_rad_s).sqrt().matrix();
}

RateRecord make_rate_record(const RateInput& in, const Vec3& bias_rad_s, const Vec3& sigma_rad_s, CalState state) {
    RateRecord rec;
    rec.device_json = in.device_json;
    rec.frame_json = in.frame_json;
    rec.seq = in.seq;
    rec.t_ns = in.t_ns;
    rec.raw_rad_s = in.raw_rad_s;
    rec.gyro_rad_s = in.raw_rad_s - bias_rad_s;
    rec.bias_rad_s = bias_rad_s;
    rec.sigma_rad_s = sigma_rad_s;
    rec.noise_rad_s = in.noise_rad_s;
    rec.gyro_sigma_rad_s = measurement_sigma(sigma_rad_s, in.noise_rad_s);
    rec.has_accel = in.has_accel;
    rec.accel_m_s2 = in.accel_m_s2;
    rec.has_temp = in.has_temp;
    rec.temp_c = in.temp_c;
    rec.state = to_string(state);
    rec.state_code = uint8_t(state);
    return rec;
}

namespace {
// Appends to buf at n; false when it did not fit.
template <class... Args>
bool append(char* buf, size_t cap, int& n, const char* format, Args... args) {
    const int m = std::snprintf(buf + n, cap - size_t(n), format, args...);
    if (m < 0 || size_t(n + m) >= cap) return false;
    n += m;
    return true;
}
bool append(char* buf, size_t cap, int& n, const char* text) { return append(buf, cap, n, "%s", text); }
}  // namespace

size_t format_rate_prefix(char* buf, size_t cap, const RateRecord& r, bool raw) {
    int n = 0;
    const Vec3 &g = r.gyro_rad_s, &b = r.bias_rad_s, &bs = r.sigma_rad_s, &gs = r.gyro_sigma_rad_s;
    if (!append(buf, cap, n,
                "{\"class\":\"RATE\",\"device\":%.*s,\"seq\":%" PRIu64 ",\"t_ns\":%" PRId64
                ",\"gyro\":[%.9g,%.9g,%.9g],\"bias\":[%.9g,%.9g,%.9g],\"bias_sigma\":[%.4g,%.4g,%.4g],"
                "\"state\":\"%.*s\",\"gyro_sigma\":[%.4g,%.4g,%.4g]",
                int(r.device_json.size()), r.device_json.data(), r.seq, r.t_ns, g.x(), g.y(), g.z(), b.x(), b.y(),
                b.z(), bs.x(), bs.y(), bs.z(), int(r.state.size()), r.state.data(), gs.x(), gs.y(), gs.z()))
        return 0;
    const Vec3& a = r.accel_m_s2;
    if (r.has_accel && !append(buf, cap, n, ",\"accel\":[%.7g,%.7g,%.7g]", a.x(), a.y(), a.z())) return 0;
    if (r.has_temp && !append(buf, cap, n, ",\"temp_c\":%.5g", r.temp_c)) return 0;
    if (!r.frame_json.empty() && !append(buf, cap, n, ",\"frame\":%.*s", int(r.frame_json.size()), r.frame_json.data()))
        return 0;
    const Vec3& w = r.raw_rad_s;
    if (raw && !append(buf, cap, n, ",\"raw\":[%.9g,%.9g,%.9g]", w.x(), w.y(), w.z())) return 0;
    return size_t(n);
}

size_t format_sample_prefix(char* buf, size_t cap, std::string_view device_json, const Sample& s) {
    int n = 0;
    // Every digit, so that a replay gives back the same doubles; JSON has no NaN.
    auto number = [&](double v) {
        return std::isfinite(v) ? append(buf, cap, n, "%.17g", v) : append(buf, cap, n, "null");
    };
    auto vec = [&](const char* key, const Vec3& v) {
        return append(buf, cap, n, ",\"%s\":[", key) && number(v.x()) && append(buf, cap, n, ",") && number(v.y()) &&
               append(buf, cap, n, ",") && number(v.z()) && append(buf, cap, n, "]");
    };
    if (!append(buf, cap, n, "{\"class\":\"SAMPLE\",\"device\":%.*s,\"seq\":%" PRIu64 ",\"t_ns\":%" PRId64,
                int(device_json.size()), device_json.data(), s.seq, s.t_ns) ||
        !vec("gyro", s.gyro_rad_s))
        return 0;
    if (s.has_accel && s.accel_current && !vec("accel", s.accel_m_s2)) return 0;
    if (s.has_temp && !(append(buf, cap, n, ",\"temp_c\":") && number(s.temp_c))) return 0;
    return size_t(n);
}

size_t finish_rate_line(char* buf, size_t n, size_t cap, bool with_drops, uint64_t drops) {
    if (with_drops) return n + size_t(std::snprintf(buf + n, cap - n, ",\"drops\":%" PRIu64 "}\n", drops));
    buf[n++] = '}';
    buf[n++] = '\n';
    return n;
}

size_t format_binary(char* out, const RateRecord& r, uint32_t device_index, uint64_t drops, int version) {
    static_assert(int(CalState::Tracking) + 1 == int(wire::kStateCount), "wire state codes follow CalState");
    wire::BinaryRateV2 b;
    b.device_index = device_index;
    b.state = r.state_code;
    b.seq = r.seq;
    b.t_ns = r.t_ns;
    for (int a = 0; a < 3; ++a) {
        b.gyro[a] = r.gyro_rad_s[a];
        b.bias[a] = r.bias_rad_s[a];
        b.bias_sigma[a] = float(r.sigma_rad_s[a]);
        b.gyro_sigma[a] = float(r.gyro_sigma_rad_s[a]);
        b.accel[a] = r.accel_m_s2[a];
        b.raw[a] = r.raw_rad_s[a];
    }
    b.drops = drops > 0xFFFFFFFFull ? 0xFFFFFFFFu : uint32_t(drops);
    if (version < 2) {
        wire::encode_binary_rate(b, out);
        return wire::kBinaryRecordBytes;
    }
    b.has_accel = r.has_accel;
    b.has_temp = r.has_temp;
    b.temp_c = float(r.temp_c);
    wire::encode_binary_rate_v2(b, out);
    return wire::kBinaryRecordV2Bytes;
}

}  // namespace gyrod
