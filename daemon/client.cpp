#include "daemon/client.h"

#include <gyrod/binary_record.h>

#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>

#include <cerrno>
#include <cstring>
#include <nlohmann/json.hpp>

namespace gyrod::client {

using nlohmann::json;

std::string line_class(std::string_view line) {
    const json j = json::parse(line.begin(), line.end(), nullptr, false);
    if (j.is_discarded() || !j.is_object() || !j.contains("class") || !j["class"].is_string()) return {};
    return j["class"].get<std::string>();
}

std::optional<Rate> parse_binary_rate(const char* p, size_t size) {
    wire::BinaryRate b;
    if (!wire::decode_binary_rate(p, size, b)) return std::nullopt;
    Rate r;
    r.device = std::to_string(b.device_index);
    r.state = wire::state_name(b.state);
    r.seq = b.seq;
    r.t_ns = b.t_ns;
    for (int a = 0; a < 3; ++a) {
        r.gyro[a] = b.gyro[a];
        r.bias[a] = b.bias[a];
        r.bias_sigma[a] = b.bias_sigma[a];
    }
    r.drops = b.drops;
    return r;
}

std::optional<Rate> parse_rate(std::string_view line) {
    const json j = json::parse(line.begin(), line.end(), nullptr, false);
    if (j.is_discarded() || !j.is_object() || j.value("class", "") != "RATE") return std::nullopt;
    Rate r;
    auto vec = [&](const char* key, double* out) {
        if (!j.contains(key) || !j[key].is_array() || j[key].size() != 3) return false;
        for (size_t i = 0; i < 3; ++i) {
            if (!j[key][i].is_number()) return false;
            out[i] = j[key][i].get<double>();
        }
        return true;
    };
    if (!vec("gyro", r.gyro) || !vec("bias", r.bias) || !vec("bias_sigma", r.bias_sigma)) return std::nullopt;
    r.has_raw = vec("raw", r.raw);
    r.device = j.value("device", "");
    r.seq = j.value("seq", uint64_t(0));
    r.t_ns = j.value("t_ns", int64_t(0));
    r.state = j.value("state", "");
    r.drops = j.value("drops", uint64_t(0));
    return r;
}

Result<Connection> Connection::connect(const std::string& path) {
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    if (path.size() >= sizeof addr.sun_path) return make_error(ENAMETOOLONG, "socket path too long: " + path);
    std::memcpy(addr.sun_path, path.c_str(), path.size() + 1);
    UniqueFd fd(::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0));
    if (!fd.valid()) return make_error(errno, std::string("socket: ") + std::strerror(errno));
    if (::connect(fd.get(), reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0)
        return make_error(errno, path + ": " + std::strerror(errno));
    return Connection(std::move(fd));
}

Status Connection::send(std::string_view line) {
    std::string msg(line);
    if (msg.empty() || msg.back() != '\n') msg.push_back('\n');
    size_t off = 0;
    while (off < msg.size()) {
        const ssize_t n = ::send(fd_.get(), msg.data() + off, msg.size() - off, MSG_NOSIGNAL);
        if (n < 0) {
            if (errno == EINTR) continue;
            return make_error(errno, std::string("send: ") + std::strerror(errno));
        }
        off += size_t(n);
    }
    return Ok{};
}

// Waits up to timeout_ms for more bytes; false on timeout.
Result<bool> Connection::fill(int timeout_ms) {
    for (;;) {
        pollfd p{fd_.get(), POLLIN, 0};
        const int r = ::poll(&p, 1, timeout_ms);
        if (r < 0) {
            if (errno == EINTR) continue;
            return make_error(errno, std::string("poll: ") + std::strerror(errno));
        }
        if (r == 0) return false;
        char tmp[65536];
        const ssize_t got = ::recv(fd_.get(), tmp, sizeof tmp, 0);
        if (got == 0) return make_error(ECONNRESET, "connection closed by gyrod");
        if (got < 0) {
            if (errno == EINTR || errno == EAGAIN) continue;
            return make_error(errno, std::string("recv: ") + std::strerror(errno));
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

}  // namespace gyrod::client
