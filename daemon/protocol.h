// Protocol v1: newline-delimited JSON (docs/protocol.md). Formatting of the
// per-sample RATE record is snprintf into a caller buffer: no allocation.
#pragma once
#include <cstddef>
#include <optional>
#include <string>
#include <string_view>

#include "model/calibrator.h"

namespace gyrod {

constexpr int kProtocolVersion = 1;
constexpr const char* kRelease = "0.1.0";

struct RateRecord {
    std::string_view device_json;  // device id, already JSON-escaped and quoted
    uint64_t seq = 0;
    int64_t t_ns = 0;
    Vec3 gyro_rad_s;               // corrected
    Vec3 raw_rad_s;                // uncorrected (sent with raw=true)
    Vec3 bias_rad_s, sigma_rad_s;
    std::string_view state;
    uint8_t state_code = 0;        // CalState as an integer, for the binary record
};

// The binary RATE record: 96 bytes, little-endian, no padding (docs/protocol.md).
//   0 u32 magic 0x31525947 ("GYR1")   4 u16 size (96)     6 u16 flags (0)
//   8 u32 device index               12 u32 state code   16 u64 seq
//  24 i64 t_ns                       32 f64 gyro[3]      56 f64 bias[3]
//  80 f32 bias_sigma[3]              92 u32 drops (saturating)
constexpr size_t kBinaryRecordBytes = 96;
constexpr uint32_t kBinaryMagic = 0x31525947u;
void format_binary(char* out, const RateRecord& r, uint32_t device_index, uint64_t drops);

// The record of one sample as served: corrected = raw - bias.
RateRecord make_rate_record(std::string_view device_json, uint64_t seq, int64_t t_ns, const Vec3& raw_rad_s,
                            const BiasEstimate& estimate);

// Writes the RATE line without its closing "}\n" (the server appends per-client
// fields). Returns the length, or 0 if it did not fit.
size_t format_rate_prefix(char* buf, size_t cap, const RateRecord& r, bool raw);

std::string json_quote(std::string_view s);

enum class Command { Watch, Unwatch, Status, Devices, Recalibrate, Version };

struct Request {
    Command cmd = Command::Status;
    // watch options
    double rate_hz = 0;            // 0 = every sample; else decimate by averaging
    bool raw = false;
    std::string device;            // "" = all devices
    std::string format = "json";  // or "binary"
};

// Parses one request line; the error text goes into an ERROR reply.
std::optional<Request> parse_request(std::string_view line, std::string& error);

std::string error_line(std::string_view message);

}  // namespace gyrod
