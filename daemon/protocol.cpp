#include "daemon/protocol.h"

#include <gyrod/binary_record.h>

#include <algorithm>
#include <cinttypes>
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

std::string watch_line(const Request& r) {
    return "{\"class\":\"WATCH\",\"enable\":true,\"device\":" +
           (r.device.empty() ? std::string("null") : json_quote(r.device)) + ",\"rate\":" + std::to_string(r.rate_hz) +
           ",\"raw\":" + (r.raw ? "true" : "false") + ",\"format\":\"" +
           (r.format == WatchFormat::Binary ? "binary" : "json") + "\"}\n";
}

std::string unwatch_line() { return "{\"class\":\"WATCH\",\"enable\":false}\n"; }

std::string devices_line(std::span<const DeviceSummary> devices) {
    json devs = json::array();
    for (const auto& d : devices)
        devs.push_back({{"device", d.id}, {"source", d.source_uri}, {"rate_hz", d.rate_hz}, {"index", d.index}});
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
              {"bias", vec_json(e.bias_rad_s)},
              {"bias_sigma", vec_json(e.sigma_rad_s)},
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
              {"rejected", e.rejected}};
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
                          {"devices", devs}});
}

// --- The per-sample record --------------------------------------------------

RateRecord make_rate_record(std::string_view device_json, uint64_t seq, int64_t t_ns, const Vec3& raw_rad_s,
                            const BiasEstimate& e) {
    RateRecord rec;
    rec.device_json = device_json;
    rec.seq = seq;
    rec.t_ns = t_ns;
    rec.raw_rad_s = raw_rad_s;
    rec.gyro_rad_s = raw_rad_s - e.bias_rad_s;
    rec.bias_rad_s = e.bias_rad_s;
    rec.sigma_rad_s = e.sigma_rad_s;
    rec.state = to_string(e.state);
    rec.state_code = uint8_t(e.state);
    return rec;
}

size_t format_rate_prefix(char* buf, size_t cap, const RateRecord& r, bool raw) {
    int n = std::snprintf(buf, cap,
                          "{\"class\":\"RATE\",\"device\":%.*s,\"seq\":%" PRIu64 ",\"t_ns\":%" PRId64
                          ",\"gyro\":[%.9g,%.9g,%.9g],\"bias\":[%.9g,%.9g,%.9g],\"bias_sigma\":[%.4g,%.4g,%.4g],"
                          "\"state\":\"%.*s\"",
                          int(r.device_json.size()), r.device_json.data(), r.seq, r.t_ns, r.gyro_rad_s.x(),
                          r.gyro_rad_s.y(), r.gyro_rad_s.z(), r.bias_rad_s.x(), r.bias_rad_s.y(), r.bias_rad_s.z(),
                          r.sigma_rad_s.x(), r.sigma_rad_s.y(), r.sigma_rad_s.z(), int(r.state.size()), r.state.data());
    if (n < 0 || size_t(n) >= cap) return 0;
    if (raw) {
        const int m = std::snprintf(buf + n, cap - size_t(n), ",\"raw\":[%.9g,%.9g,%.9g]", r.raw_rad_s.x(),
                                    r.raw_rad_s.y(), r.raw_rad_s.z());
        if (m < 0 || size_t(n + m) >= cap) return 0;
        n += m;
    }
    return size_t(n);
}

size_t finish_rate_line(char* buf, size_t n, size_t cap, bool with_drops, uint64_t drops) {
    if (with_drops) return n + size_t(std::snprintf(buf + n, cap - n, ",\"drops\":%" PRIu64 "}\n", drops));
    buf[n++] = '}';
    buf[n++] = '\n';
    return n;
}

void format_binary(char* out, const RateRecord& r, uint32_t device_index, uint64_t drops) {
    static_assert(int(CalState::Tracking) + 1 == int(wire::kStateCount), "wire state codes follow CalState");
    wire::BinaryRate b;
    b.device_index = device_index;
    b.state = r.state_code;
    b.seq = r.seq;
    b.t_ns = r.t_ns;
    for (int a = 0; a < 3; ++a) {
        b.gyro[a] = r.gyro_rad_s[a];
        b.bias[a] = r.bias_rad_s[a];
        b.bias_sigma[a] = float(r.sigma_rad_s[a]);
    }
    b.drops = drops > 0xFFFFFFFFull ? 0xFFFFFFFFu : uint32_t(drops);
    wire::encode_binary_rate(b, out);
}

}  // namespace gyrod
