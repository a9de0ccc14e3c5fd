#include <gyrod/binary_record.h>
#include <gyrod/client.h>
#include <gyrod/version.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <limits>
#include <nlohmann/json.hpp>
#include <thread>

namespace gyrod::client {

using nlohmann::json;

namespace {
Error sys_error(Errc code, const std::string& what, int e) { return Error{code, e, what + ": " + std::strerror(e)}; }

json parse_json(std::string_view line) { return json::parse(line.begin(), line.end(), nullptr, false); }
// Never throws: a device name that is not UTF-8 goes out with U+FFFD, as gyrod sends it.
std::string text(const json& j) { return j.dump(-1, ' ', false, json::error_handler_t::replace); }

std::string str(const json& j, const char* key) {
    return j.contains(key) && j[key].is_string() ? j[key].get<std::string>() : std::string();
}
double num(const json& j, const char* key) {
    return j.contains(key) && j[key].is_number() ? j[key].get<double>() : 0.0;
}
uint64_t count(const json& j, const char* key) {
    return j.contains(key) && j[key].is_number_unsigned() ? j[key].get<uint64_t>() : 0;
}
bool vec3(const json& j, const char* key, double* out) {
    if (!j.contains(key) || !j[key].is_array() || j[key].size() != 3) return false;
    for (size_t i = 0; i < 3; ++i) {
        if (!j[key][i].is_number()) return false;
        out[i] = j[key][i].get<double>();
    }
    return true;
}
}  // namespace

const char* to_string(Errc code) {
    switch (code) {
        case Errc::connect_failed: return "connect_failed";
        case Errc::closed: return "closed";
        case Errc::timeout: return "timeout";
        case Errc::protocol: return "protocol";
        case Errc::version_mismatch: return "version_mismatch";
        case Errc::refused: return "refused";
        case Errc::io: return "io";
        case Errc::invalid_argument: return "invalid_argument";
    }
    return "?";
}

const char* library_version() { return GYROD_VERSION_FULL; }

bool is_calibrated_state(std::string_view s) { return s == "calibrated" || s == "moving" || s == "tracking"; }

// --- Lines ------------------------------------------------------------------

std::string line_class(std::string_view line) {
    const json j = parse_json(line);
    if (j.is_discarded() || !j.is_object()) return {};
    return str(j, "class");
}

std::optional<Rate> parse_binary_rate(const char* p, size_t size) {
    wire::BinaryRateV2 b;
    if (!wire::decode_binary_rate_any(p, size, b)) return std::nullopt;
    Rate r;
    r.device = std::to_string(b.device_index);
    r.state = wire::state_name(b.state);
    r.seq = b.seq;
    r.t_ns = b.t_ns;
    const bool v2 = wire::binary_record_size(p, size) == wire::kBinaryRecordV2Bytes;
    r.has_raw = r.has_gyro_sigma = v2;
    r.has_accel = b.has_accel;
    r.has_temp = b.has_temp;
    r.temp_c = b.has_temp ? b.temp_c : 0;
    for (int a = 0; a < 3; ++a) {
        r.gyro[a] = b.gyro[a];
        r.bias[a] = b.bias[a];
        r.bias_sigma[a] = b.bias_sigma[a];
        if (v2) {
            r.raw[a] = b.raw[a];
            r.gyro_sigma[a] = b.gyro_sigma[a];
        }
        if (b.has_accel) r.accel[a] = b.accel[a];
    }
    r.drops = b.drops;
    return r;
}

std::optional<Rate> parse_rate(std::string_view line) {
    const json j = parse_json(line);
    if (j.is_discarded() || !j.is_object() || str(j, "class") != "RATE") return std::nullopt;
    Rate r;
    if (!vec3(j, "gyro", r.gyro) || !vec3(j, "bias", r.bias) || !vec3(j, "bias_sigma", r.bias_sigma))
        return std::nullopt;
    r.has_raw = vec3(j, "raw", r.raw);
    r.has_gyro_sigma = vec3(j, "gyro_sigma", r.gyro_sigma);
    r.has_accel = vec3(j, "accel", r.accel);
    r.has_temp = j.contains("temp_c") && j["temp_c"].is_number();
    if (r.has_temp) r.temp_c = j["temp_c"].get<double>();
    r.frame = str(j, "frame");
    r.device = str(j, "device");
    r.seq = count(j, "seq");
    r.t_ns = j.contains("t_ns") && j["t_ns"].is_number_integer() ? j["t_ns"].get<int64_t>() : 0;
    r.state = str(j, "state");
    r.drops = count(j, "drops");
    return r;
}

std::optional<ClockOffsets> parse_clock(std::string_view line) {
    const json j = parse_json(line);
    if (j.is_discarded() || !j.is_object() || !j.contains("clock") || !j["clock"].is_object()) return std::nullopt;
    const std::string cls = str(j, "class");
    if (cls != "CLOCK" && cls != "WATCH") return std::nullopt;
    const json& c = j["clock"];
    auto i64 = [&](const char* key) {
        return c.contains(key) && c[key].is_number_integer() ? c[key].get<int64_t>() : int64_t(0);
    };
    ClockOffsets o;
    o.realtime_offset_ns = i64("realtime_offset_ns");
    o.boottime_offset_ns = i64("boottime_offset_ns");
    o.measured_t_ns = i64("measured_t_ns");
    o.uncertainty_ns = i64("uncertainty_ns");
    o.known = c.contains("realtime_offset_ns");
    return o;
}

// --- Connection -------------------------------------------------------------

Result<Connection> Connection::connect(const std::string& path) {
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    if (path.size() >= sizeof addr.sun_path)
        return Error{Errc::connect_failed, ENAMETOOLONG, "socket path too long: " + path};
    std::memcpy(addr.sun_path, path.c_str(), path.size() + 1);
    const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (fd < 0) return sys_error(Errc::connect_failed, "socket", errno);
    if (::connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
        const int e = errno;
        ::close(fd);
        return sys_error(Errc::connect_failed, path, e);
    }
    return Connection(fd);
}

Connection::Connection(Connection&& o) noexcept
    : fd_(std::exchange(o.fd_, -1)), buf_(std::move(o.buf_)), scan_(o.scan_) {}

Connection& Connection::operator=(Connection&& o) noexcept {
    if (this != &o) {
        if (fd_ >= 0) ::close(fd_);
        fd_ = std::exchange(o.fd_, -1);
        buf_ = std::move(o.buf_);
        scan_ = o.scan_;
    }
    return *this;
}

Connection::~Connection() {
    if (fd_ >= 0) ::close(fd_);
}

Status Connection::send(std::string_view line) {
    std::string msg(line);
    if (msg.empty() || msg.back() != '\n') msg.push_back('\n');
    for (size_t off = 0; off < msg.size();) {
        const ssize_t n = ::send(fd_, msg.data() + off, msg.size() - off, MSG_NOSIGNAL);
        if (n < 0) {
            if (errno == EINTR) continue;
            return sys_error(errno == EPIPE ? Errc::closed : Errc::io, "send", errno);
        }
        off += size_t(n);
    }
    return Ok{};
}

// Waits up to timeout_ms for more bytes; false on timeout.
Result<bool> Connection::fill(int timeout_ms) {
    for (;;) {
        pollfd p{fd_, POLLIN, 0};
        const int r = ::poll(&p, 1, timeout_ms);
        if (r < 0) {
            if (errno == EINTR) continue;
            return sys_error(Errc::io, "poll", errno);
        }
        if (r == 0) return false;
        char tmp[65536];
        const ssize_t got = ::recv(fd_, tmp, sizeof tmp, 0);
        if (got == 0) return Error{Errc::closed, ECONNRESET, "connection closed by gyrod"};
        if (got < 0) {
            if (errno == EINTR || errno == EAGAIN) continue;
            return sys_error(Errc::io, "recv", errno);
        }
        buf_.append(tmp, size_t(got));
        return true;
    }
}

Result<std::optional<std::string>> Connection::read_bytes(size_t n, int timeout_ms) {
    while (buf_.size() < n) {
        auto got = fill(timeout_ms);
        if (!got.ok()) return got.error();
        if (!*got) return std::optional<std::string>();
    }
    std::string out = buf_.substr(0, n);
    buf_.erase(0, n);
    scan_ = 0;
    return std::optional<std::string>(std::move(out));
}

Result<std::optional<std::string>> Connection::read_record(int timeout_ms) {
    while (buf_.size() < 6) {
        auto got = fill(timeout_ms);
        if (!got.ok()) return got.error();
        if (!*got) return std::optional<std::string>();
    }
    const size_t n = wire::binary_record_size(buf_.data(), buf_.size());
    if (n == 0) return Error{Errc::protocol, 0, "not a binary record: the stream is out of step"};
    return read_bytes(n, timeout_ms);
}

Result<std::optional<std::string>> Connection::read_line(int timeout_ms) {
    for (;;) {
        const size_t nl = buf_.find('\n', scan_);
        if (nl != std::string::npos) {
            std::string line = buf_.substr(0, nl);
            buf_.erase(0, nl + 1);
            scan_ = 0;
            return std::optional<std::string>(std::move(line));
        }
        scan_ = buf_.size();
        auto got = fill(timeout_ms);
        if (!got.ok()) return got.error();
        if (!*got) return std::optional<std::string>();
    }
}

Result<std::optional<char>> Connection::peek(int timeout_ms) {
    if (buf_.empty()) {
        auto got = fill(timeout_ms);
        if (!got.ok()) return got.error();
        if (!*got) return std::optional<char>();
    }
    return std::optional<char>(buf_.front());
}

// --- Client -----------------------------------------------------------------

Result<Client> Client::connect(const std::string& socket_path, int timeout_ms) {
    auto conn = Connection::connect(socket_path);
    if (!conn.ok()) return conn.error();
    Client c(std::move(*conn));
    auto line = c.conn_.read_line(timeout_ms);
    if (!line.ok()) return line.error();
    if (!*line) return Error{Errc::timeout, 0, socket_path + ": no VERSION from gyrod"};
    const json j = parse_json(**line);
    if (j.is_discarded() || !j.is_object() || str(j, "class") != "VERSION")
        return Error{Errc::protocol, 0, socket_path + ": not a gyrod VERSION line: " + **line};
    c.version_.release = str(j, "release");
    c.version_.proto = int(num(j, "proto"));
    if (c.version_.proto != kProtocolVersion)
        return Error{Errc::version_mismatch, 0,
                     "gyrod speaks protocol " + std::to_string(c.version_.proto) + ", this library " +
                         std::to_string(kProtocolVersion)};
    return c;
}

namespace {
// {"cmd":CMD} with "device" when one is named ("" = every device).
json device_request(const char* cmd, const std::string& device) {
    json req{{"cmd", cmd}};
    if (!device.empty()) req["device"] = device;
    return req;
}
}  // namespace

Result<std::string> Client::request(const std::string& line, const std::string& reply_class, int timeout_ms) {
    if (auto st = conn_.send(line); !st.ok()) return st.error();
    const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
    while (std::chrono::steady_clock::now() < until) {
        // Binary records may come before the reply: set them aside.
        auto first = conn_.peek(50);
        if (!first.ok()) return first.error();
        if (!*first) continue;
        if (**first != '{') {
            auto rec = conn_.read_record(1000);
            if (!rec.ok()) return rec.error();
            if (*rec) pending_.push_back(std::move(**rec));
            continue;
        }
        auto got = conn_.read_line(1000);
        if (!got.ok()) return got.error();
        if (!*got) continue;
        const std::string cls = line_class(**got);
        if (auto clock = parse_clock(**got)) clock_ = *clock;
        if (cls == reply_class) return std::move(**got);
        if (cls == "ERROR") return Error{Errc::refused, 0, str(parse_json(**got), "message")};
        if (cls == "RATE" || cls == "DEVICE") pending_.push_back(std::move(**got));  // for next()
    }
    return Error{Errc::timeout, 0, "no " + reply_class + " reply to " + line};
}

namespace {
DeviceStatus device_status_of(const json& d) {
    DeviceStatus s;
    s.id = str(d, "device");
    s.source = str(d, "source");
    s.state = str(d, "state");
    s.method = str(d, "method");
    s.rate_hz = num(d, "rate_hz");
    s.rate_measured_hz = num(d, "rate_measured_hz");
    // null before any data: no estimate, so an unknown bias and an infinite sigma.
    if (!vec3(d, "bias", s.bias)) s.bias[0] = s.bias[1] = s.bias[2] = std::numeric_limits<double>::quiet_NaN();
    if (!vec3(d, "bias_sigma", s.bias_sigma))
        s.bias_sigma[0] = s.bias_sigma[1] = s.bias_sigma[2] = std::numeric_limits<double>::infinity();
    s.still = d.contains("still") && d["still"].is_boolean() && d["still"].get<bool>();
    s.still_s = num(d, "still_s");
    s.calib_window_s = num(d, "calib_window_s");
    s.samples = count(d, "samples");
    s.gaps = count(d, "gaps");
    s.nonfinite = count(d, "nonfinite");
    s.rejected = count(d, "rejected");
    if (d.contains("source_health") && d["source_health"].is_object()) {
        const json& h = d["source_health"];
        s.connected = h.contains("connected") && h["connected"].is_boolean() && h["connected"].get<bool>();
        s.last_error = str(h, "last_error");
    }
    return s;
}
}  // namespace

Result<DaemonStatus> Client::status(const std::string& device, int timeout_ms) {
    const json req = device_request("status", device);
    auto line = request(text(req), "STATUS", timeout_ms);
    if (!line.ok()) return line.error();
    const json j = parse_json(*line);
    if (j.is_discarded() || !j.is_object()) return Error{Errc::protocol, 0, "malformed STATUS line"};
    DaemonStatus s;
    s.json = *line;
    s.uptime_s = num(j, "uptime_s");
    s.clients = count(j, "clients");
    s.drops = count(j, "drops");
    s.state_writes = count(j, "state_writes");
    s.state_write_errors = count(j, "state_write_errors");
    s.state_unsaved_devices = count(j, "state_unsaved_devices");
    if (j.contains("devices") && j["devices"].is_array())
        for (const json& d : j["devices"])
            if (d.is_object()) s.devices.push_back(device_status_of(d));
    return s;
}

Result<std::vector<DeviceInfo>> Client::devices(int timeout_ms) {
    auto line = request(R"({"cmd":"devices"})", "DEVICES", timeout_ms);
    if (!line.ok()) return line.error();
    const json j = parse_json(*line);
    std::vector<DeviceInfo> out;
    if (j.is_object() && j.contains("devices") && j["devices"].is_array())
        for (const json& d : j["devices"])
            if (d.is_object())
                out.push_back(
                    {str(d, "device"), str(d, "source"), num(d, "rate_hz"), int(num(d, "index")), str(d, "frame")});
    return out;
}

Result<std::vector<std::string>> Client::recalibrate(const std::string& device, int timeout_ms) {
    const json req = device_request("recalibrate", device);
    auto line = request(text(req), "RECALIBRATE", timeout_ms);
    if (!line.ok()) return line.error();
    const json j = parse_json(*line);
    std::vector<std::string> out;
    if (j.is_object() && j.contains("devices") && j["devices"].is_array())
        for (const json& d : j["devices"])
            if (d.is_string()) out.push_back(d.get<std::string>());
    return out;
}

Result<std::string> Client::reload(int timeout_ms) { return request(R"({"cmd":"reload"})", "RELOAD", timeout_ms); }

namespace {
StoredCalibration stored_of(const json& d) {
    StoredCalibration s{str(d, "device"), str(d, "file"), "", str(d, "message")};
    if (d.contains("state") && d["state"].is_object()) s.state_json = text(d["state"]);
    return s;
}
}  // namespace

Result<std::vector<StoredCalibration>> Client::stored_calibrations(const std::string& device, int timeout_ms) {
    const json req = device_request("state", device);
    auto line = request(text(req), "STATE", timeout_ms);
    if (!line.ok()) return line.error();
    const json j = parse_json(*line);
    std::vector<StoredCalibration> out;
    if (j.is_object() && j.contains("devices") && j["devices"].is_array())
        for (const json& d : j["devices"])
            if (d.is_object()) out.push_back(stored_of(d));
    return out;
}

Result<std::vector<std::string>> Client::forget(const std::string& device, int timeout_ms) {
    const json req = device_request("forget", device);
    auto line = request(text(req), "FORGET", timeout_ms);
    if (!line.ok()) return line.error();
    const json j = parse_json(*line);
    std::vector<std::string> out;
    if (j.is_object() && j.contains("devices") && j["devices"].is_array())
        for (const json& d : j["devices"])
            if (d.is_object()) out.push_back(str(d, "device"));
    return out;
}

Result<StoredCalibration> Client::import_calibration(const std::string& state_json, const std::string& device,
                                                     int timeout_ms) {
    json state = parse_json(state_json);
    if (!state.is_object()) return Error{Errc::invalid_argument, 0, "the state to import is not a JSON object"};
    json req{{"cmd", "import"}, {"state", std::move(state)}};
    if (!device.empty()) req["device"] = device;
    auto line = request(text(req), "IMPORT", timeout_ms);
    if (!line.ok()) return line.error();
    return stored_of(parse_json(*line));
}

Status Client::watch(const WatchOptions& o, int timeout_ms) {
    json req{{"cmd", "watch"}};
    if (!o.device.empty()) req["device"] = o.device;
    if (o.rate_hz > 0) req["rate"] = o.rate_hz;
    if (o.raw) req["raw"] = true;
    if (o.binary) req["format"] = "binary";
    if (o.binary && o.binary_version != 1) req["version"] = o.binary_version;
    auto line = request(text(req), "WATCH", timeout_ms);
    if (!line.ok()) return line.error();
    binary_ = o.binary;
    return Ok{};
}

Status Client::unwatch(int timeout_ms) {
    auto line = request(R"({"cmd":"unwatch"})", "WATCH", timeout_ms);
    if (!line.ok()) return line.error();
    binary_ = false;
    pending_.clear();
    return Ok{};
}

namespace {
std::optional<WatchItem> item_of(const std::string& text) {
    if (!text.empty() && text.front() != '{') {
        if (auto r = parse_binary_rate(text.data(), text.size())) return WatchItem(std::move(*r));
        return std::nullopt;
    }
    if (auto r = parse_rate(text)) return WatchItem(std::move(*r));
    const json j = parse_json(text);
    if (j.is_object() && str(j, "class") == "DEVICE")
        return WatchItem(DeviceEvent{str(j, "device"), str(j, "state"), str(j, "message")});
    return std::nullopt;
}
}  // namespace

WatchItem Client::stamped(WatchItem item) const {
    if (auto* r = std::get_if<Rate>(&item); r && clock_.known) {
        r->realtime_ns = r->t_ns + clock_.realtime_offset_ns;
        r->boottime_ns = r->t_ns + clock_.boottime_offset_ns;
    }
    return item;
}

Result<std::optional<WatchItem>> Client::next(int timeout_ms) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
    while (!pending_.empty()) {
        auto item = item_of(pending_.front());
        pending_.erase(pending_.begin());
        if (item) return std::optional<WatchItem>(stamped(std::move(*item)));
    }
    for (;;) {
        const int left = int(
            std::chrono::duration_cast<std::chrono::milliseconds>(until - std::chrono::steady_clock::now()).count());
        if (left <= 0) return std::optional<WatchItem>();
        auto first = conn_.peek(left);
        if (!first.ok()) return first.error();
        if (!*first) return std::optional<WatchItem>();
        auto text = binary_ && **first != '{' ? conn_.read_record(left) : conn_.read_line(left);
        if (!text.ok()) return text.error();
        if (!*text) return std::optional<WatchItem>();
        if (auto clock = parse_clock(**text)) clock_ = *clock;
        if (auto item = item_of(**text))
            return std::optional<WatchItem>(stamped(std::move(*item)));  // other replies (late ones) are not records
    }
}

Status Client::wait_for_state(const std::string& device, const std::string& state, double timeout_s) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
    const bool calibrated = state == "calibrated";
    for (;;) {
        auto s = status(device);
        if (!s.ok()) return s.error();
        bool reached = !s->devices.empty();
        for (const auto& d : s->devices) {
            const bool there = calibrated ? is_calibrated_state(d.state) : d.state == state;
            // A replay that finished serves nothing more: it cannot get there.
            if (!there && d.state == "ended")
                return Error{Errc::refused, 0, d.id + " has ended (its recording is over); it will not be " + state};
            reached = reached && there;
        }
        if (reached) return Ok{};
        if (std::chrono::steady_clock::now() >= until) {
            char msg[256];
            std::snprintf(msg, sizeof msg, "timed out after %g s waiting for %s to be %s", timeout_s,
                          device.empty() ? "every device" : device.c_str(), state.c_str());
            return Error{Errc::timeout, ETIMEDOUT, msg};
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(200));
    }
}

Status Client::wait_calibrated(const std::string& device, double timeout_s) {
    return wait_for_state(device, "calibrated", timeout_s);
}

}  // namespace gyrod::client
