// Client side of protocol v1: connect, send requests, read lines, parse RATE.
// Used by gyroctl, gyro-bench and the system tests.
#pragma once
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

#include "model/base/result.h"
#include "model/base/unique_fd.h"

namespace gyrod::client {

struct Rate {
    std::string device;
    uint64_t seq = 0;
    int64_t t_ns = 0;
    double gyro[3] = {0, 0, 0};        // corrected rate (rad/s)
    double bias[3] = {0, 0, 0};        // (rad/s)
    double bias_sigma[3] = {0, 0, 0};  // (rad/s)
    bool has_raw = false;
    double raw[3] = {0, 0, 0};  // uncorrected (rad/s)
    std::string state;
    uint64_t drops = 0;
};

// Parses one 96-byte binary RATE record (docs/protocol.md); nullopt if the magic or size is wrong.
std::optional<Rate> parse_binary_rate(const char* record, size_t size);

// Parses a RATE line; nullopt for any other class or a malformed line.
std::optional<Rate> parse_rate(std::string_view line);
// The "class" of a line, or "" if it is not a JSON object with one.
std::string line_class(std::string_view line);

class Connection {
public:
    static Result<Connection> connect(const std::string& socket_path);
    Status send(std::string_view request_line);  // appends '\n' if missing
    // One line without its '\n'; nullopt on timeout; ECONNRESET error at EOF.
    Result<std::optional<std::string>> read_line(int timeout_ms);
    // Exactly n bytes (binary records); nullopt on timeout.
    Result<std::optional<std::string>> read_bytes(size_t n, int timeout_ms);
    int fd() const { return fd_.get(); }

private:
    explicit Connection(UniqueFd fd) : fd_(std::move(fd)) {}
    Result<bool> fill(int timeout_ms);
    UniqueFd fd_;
    std::string buf_;
    size_t scan_ = 0;
};

}  // namespace gyrod::client
