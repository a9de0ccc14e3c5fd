#include "daemon/protocol.h"

#include <cinttypes>
#include <cstdio>
#include <cstring>
#include <nlohmann/json.hpp>

namespace gyrod {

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
                          r.sigma_rad_s.x(), r.sigma_rad_s.y(), r.sigma_rad_s.z(), int(r.state.size()),
                          r.state.data());
    if (n < 0 || size_t(n) >= cap) return 0;
    if (raw) {
        const int m = std::snprintf(buf + n, cap - size_t(n), ",\"raw\":[%.9g,%.9g,%.9g]", r.raw_rad_s.x(),
                                    r.raw_rad_s.y(), r.raw_rad_s.z());
        if (m < 0 || size_t(n + m) >= cap) return 0;
        n += m;
    }
    return size_t(n);
}

namespace {
// Little-endian stores, independent of the host's byte order.
void put_u(char* p, uint64_t v, int bytes) {
    for (int i = 0; i < bytes; ++i) p[i] = char((v >> (8 * i)) & 0xFF);
}
void put_f64(char* p, double v) {
    uint64_t u;
    std::memcpy(&u, &v, 8);
    put_u(p, u, 8);
}
void put_f32(char* p, float v) {
    uint32_t u;
    std::memcpy(&u, &v, 4);
    put_u(p, u, 4);
}
}  // namespace

void format_binary(char* o, const RateRecord& r, uint32_t device_index, uint64_t drops) {
    put_u(o + 0, kBinaryMagic, 4);
    put_u(o + 4, kBinaryRecordBytes, 2);
    put_u(o + 6, 0, 2);
    put_u(o + 8, device_index, 4);
    put_u(o + 12, r.state_code, 4);
    put_u(o + 16, r.seq, 8);
    put_u(o + 24, uint64_t(r.t_ns), 8);
    for (int a = 0; a < 3; ++a) {
        put_f64(o + 32 + 8 * a, r.gyro_rad_s[a]);
        put_f64(o + 56 + 8 * a, r.bias_rad_s[a]);
        put_f32(o + 80 + 4 * a, float(r.sigma_rad_s[a]));
    }
    put_u(o + 92, drops > 0xFFFFFFFFull ? 0xFFFFFFFFull : drops, 4);
}

std::string json_quote(std::string_view s) { return nlohmann::json(std::string(s)).dump(); }

std::string error_line(std::string_view message) {
    return nlohmann::json{{"class", "ERROR"}, {"message", std::string(message)}}.dump() + "\n";
}

std::optional<Request> parse_request(std::string_view line, std::string& error) {
    const auto j = nlohmann::json::parse(line.begin(), line.end(), nullptr, /*allow_exceptions=*/false);
    if (j.is_discarded()) {
        error = "malformed JSON request";
        return std::nullopt;
    }
    if (!j.is_object() || !j.contains("cmd") || !j["cmd"].is_string()) {
        error = "request must be an object with a string \"cmd\"";
        return std::nullopt;
    }
    Request r;
    const std::string cmd = j["cmd"].get<std::string>();
    if (cmd == "watch") r.cmd = Command::Watch;
    else if (cmd == "unwatch") r.cmd = Command::Unwatch;
    else if (cmd == "status") r.cmd = Command::Status;
    else if (cmd == "devices") r.cmd = Command::Devices;
    else if (cmd == "recalibrate") r.cmd = Command::Recalibrate;
    else if (cmd == "version") r.cmd = Command::Version;
    else {
        error = "unknown command \"" + cmd + "\" (watch, unwatch, status, devices, recalibrate, version)";
        return std::nullopt;
    }
    for (const auto& [key, value] : j.items()) {
        if (key == "cmd") continue;
        if (key == "device" && (r.cmd == Command::Watch || r.cmd == Command::Recalibrate || r.cmd == Command::Status)) {
            if (!value.is_string()) { error = "\"device\" must be a string"; return std::nullopt; }
            r.device = value.get<std::string>();
        } else if (key == "rate" && r.cmd == Command::Watch) {
            if (!value.is_number() || value.get<double>() < 0 || value.get<double>() > 100000) {
                error = "\"rate\" must be a number of Hz in 0..100000";
                return std::nullopt;
            }
            r.rate_hz = value.get<double>();
        } else if (key == "raw" && r.cmd == Command::Watch) {
            if (!value.is_boolean()) { error = "\"raw\" must be true or false"; return std::nullopt; }
            r.raw = value.get<bool>();
        } else if (key == "format" && r.cmd == Command::Watch) {
            if (!value.is_string() || (value.get<std::string>() != "json" && value.get<std::string>() != "binary")) {
                error = "\"format\" must be \"json\" or \"binary\"";
                return std::nullopt;
            }
            r.format = value.get<std::string>();
        } else {
            error = "unknown option \"" + key + "\" for " + cmd;
            return std::nullopt;
        }
    }
    return r;
}

}  // namespace gyrod
