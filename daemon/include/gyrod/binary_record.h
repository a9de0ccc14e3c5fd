// The binary RATE records (docs/protocol.md): little-endian, no padding, the
// same on every host. gyrod encodes them and clients decode them with these
// functions; this header stands alone.
//
// Version 1, 96 bytes (a watch with "format":"binary"):
//   0 u32 magic 0x31525947 ("GYR1")   4 u16 size (96)     6 u16 flags (0)
//   8 u32 device index               12 u32 state code   16 u64 seq
//  24 i64 t_ns                       32 f64 gyro[3]      56 f64 bias[3]
//  80 f32 bias_sigma[3]              92 u32 drops (saturating)
//
// Version 2, 160 bytes ("format":"binary","version":2): version 1's fields at
// the same offsets, under magic 0x32525947 ("GYR2"), then
//  96 f32 gyro_sigma[3]             108 f32 temp_c       112 f64 accel[3]
// 136 f64 raw[3]
// with flags bit 0 = accel present, bit 1 = temp_c present. An absent field
// is NaN on the wire and false in the flags, never a zero that looks real.
#pragma once
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>

namespace gyrod::wire {

constexpr uint32_t kBinaryMagic = 0x31525947u;
constexpr size_t kBinaryRecordBytes = 96;
constexpr uint32_t kBinaryMagicV2 = 0x32525947u;
constexpr size_t kBinaryRecordV2Bytes = 160;
constexpr uint16_t kFlagAccel = 1, kFlagTemp = 2;

// State codes, in the order of the protocol's state names.
constexpr const char* kStateNames[] = {"prior", "waiting-still", "calibrating", "calibrated", "moving", "tracking"};
constexpr uint32_t kStateCount = 6;
inline const char* state_name(uint32_t code) { return code < kStateCount ? kStateNames[code] : "unknown"; }

struct BinaryRate {
    uint32_t device_index = 0;  // order of the DEVICES reply
    uint32_t state = 0;         // index into kStateNames
    uint64_t seq = 0;
    int64_t t_ns = 0;                 // CLOCK_MONOTONIC, ns
    double gyro[3] = {0, 0, 0};       // corrected rate, rad/s
    double bias[3] = {0, 0, 0};       // rad/s
    float bias_sigma[3] = {0, 0, 0};  // rad/s
    uint32_t drops = 0;               // this client's drops so far, saturating
};

// Version 2: version 1's fields, and the rest of the IMU.
struct BinaryRateV2 : BinaryRate {
    float gyro_sigma[3] = {0, 0, 0};  // 1-sigma of gyro as a measurement, rad/s
    bool has_temp = false, has_accel = false;
    float temp_c = 0;             // sensor temperature, degC
    double accel[3] = {0, 0, 0};  // specific force, body frame, m/s^2
    double raw[3] = {0, 0, 0};    // uncorrected rate, rad/s
};

namespace detail {
inline void put(char* p, uint64_t v, int bytes) {
    for (int i = 0; i < bytes; ++i) p[i] = char((v >> (8 * i)) & 0xFF);
}
inline uint64_t get(const char* p, int bytes) {
    uint64_t v = 0;
    for (int i = 0; i < bytes; ++i) v |= uint64_t(static_cast<unsigned char>(p[i])) << (8 * i);
    return v;
}
template <class To, class From>
inline To bits(From v) {
    static_assert(sizeof(To) == sizeof(From));
    To out;
    std::memcpy(&out, &v, sizeof out);
    return out;
}

inline void put_v1_fields(const BinaryRate& r, char* out) {
    put(out + 8, r.device_index, 4);
    put(out + 12, r.state, 4);
    put(out + 16, r.seq, 8);
    put(out + 24, uint64_t(r.t_ns), 8);
    for (int a = 0; a < 3; ++a) {
        put(out + 32 + 8 * a, bits<uint64_t>(r.gyro[a]), 8);
        put(out + 56 + 8 * a, bits<uint64_t>(r.bias[a]), 8);
        put(out + 80 + 4 * a, bits<uint32_t>(r.bias_sigma[a]), 4);
    }
    put(out + 92, r.drops, 4);
}
inline void get_v1_fields(const char* p, BinaryRate& r) {
    r.device_index = uint32_t(get(p + 8, 4));
    r.state = uint32_t(get(p + 12, 4));
    r.seq = get(p + 16, 8);
    r.t_ns = int64_t(get(p + 24, 8));
    for (int a = 0; a < 3; ++a) {
        r.gyro[a] = bits<double>(get(p + 32 + 8 * a, 8));
        r.bias[a] = bits<double>(get(p + 56 + 8 * a, 8));
        r.bias_sigma[a] = bits<float>(uint32_t(get(p + 80 + 4 * a, 4)));
    }
    r.drops = uint32_t(get(p + 92, 4));
}
}  // namespace detail

// Writes kBinaryRecordBytes to `out`; allocates nothing.
inline void encode_binary_rate(const BinaryRate& r, char* out) {
    using detail::put;
    put(out + 0, kBinaryMagic, 4);
    put(out + 4, kBinaryRecordBytes, 2);
    put(out + 6, 0, 2);
    detail::put_v1_fields(r, out);
}

// Writes kBinaryRecordV2Bytes to `out`; allocates nothing.
inline void encode_binary_rate_v2(const BinaryRateV2& r, char* out) {
    using detail::bits;
    using detail::put;
    constexpr double kNan = std::numeric_limits<double>::quiet_NaN();
    put(out + 0, kBinaryMagicV2, 4);
    put(out + 4, kBinaryRecordV2Bytes, 2);
    put(out + 6, (r.has_accel ? kFlagAccel : 0) | (r.has_temp ? kFlagTemp : 0), 2);
    detail::put_v1_fields(r, out);
    for (int a = 0; a < 3; ++a) {
        put(out + 96 + 4 * a, bits<uint32_t>(r.gyro_sigma[a]), 4);
        put(out + 112 + 8 * a, bits<uint64_t>(r.has_accel ? r.accel[a] : kNan), 8);
        put(out + 136 + 8 * a, bits<uint64_t>(r.raw[a]), 8);
    }
    put(out + 108, bits<uint32_t>(r.has_temp ? r.temp_c : float(kNan)), 4);
}

// The size of the record starting at p (kBinaryRecordBytes or
// kBinaryRecordV2Bytes), from its first 6 bytes; 0 when they are not a record's.
inline size_t binary_record_size(const char* p, size_t available) {
    if (available < 6) return 0;
    const uint64_t magic = detail::get(p, 4), size = detail::get(p + 4, 2);
    if (magic == kBinaryMagic && size == kBinaryRecordBytes) return kBinaryRecordBytes;
    if (magic == kBinaryMagicV2 && size == kBinaryRecordV2Bytes) return kBinaryRecordV2Bytes;
    return 0;
}

// Either version into a BinaryRateV2 (a version 1 record leaves the new
// fields absent: no accel, no temp, gyro_sigma and raw NaN). False when
// `size` is short or the magic or size field is wrong.
inline bool decode_binary_rate_any(const char* p, size_t size, BinaryRateV2& r) {
    using detail::bits;
    using detail::get;
    const size_t n = binary_record_size(p, size);
    if (n == 0 || size < n) return false;
    r = BinaryRateV2{};
    detail::get_v1_fields(p, r);
    if (n == kBinaryRecordBytes) {
        for (int a = 0; a < 3; ++a) {
            r.gyro_sigma[a] = std::numeric_limits<float>::quiet_NaN();
            r.raw[a] = std::numeric_limits<double>::quiet_NaN();
        }
        return true;
    }
    const uint64_t flags = get(p + 6, 2);
    r.has_accel = (flags & kFlagAccel) != 0;
    r.has_temp = (flags & kFlagTemp) != 0;
    for (int a = 0; a < 3; ++a) {
        r.gyro_sigma[a] = bits<float>(uint32_t(get(p + 96 + 4 * a, 4)));
        r.accel[a] = bits<double>(get(p + 112 + 8 * a, 8));
        r.raw[a] = bits<double>(get(p + 136 + 8 * a, 8));
    }
    r.temp_c = bits<float>(uint32_t(get(p + 108, 4)));
    return true;
}

// False when `size` is short or the magic or size field is wrong.
inline bool decode_binary_rate(const char* p, size_t size, BinaryRate& r) {
    using detail::get;
    if (size < kBinaryRecordBytes || get(p, 4) != kBinaryMagic || get(p + 4, 2) != kBinaryRecordBytes) return false;
    detail::get_v1_fields(p, r);
    return true;
}

}  // namespace gyrod::wire
