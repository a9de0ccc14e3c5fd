// The binary RATE record of protocol v1 (docs/protocol.md): 96 bytes,
// little-endian, no padding, the same on every host. gyrod encodes it and
// clients decode it with these functions; this header stands alone.
//
//   0 u32 magic 0x31525947 ("GYR1")   4 u16 size (96)     6 u16 flags (0)
//   8 u32 device index               12 u32 state code   16 u64 seq
//  24 i64 t_ns                       32 f64 gyro[3]      56 f64 bias[3]
//  80 f32 bias_sigma[3]              92 u32 drops (saturating)
#pragma once
#include <cstddef>
#include <cstdint>
#include <cstring>

namespace gyrod::wire {

constexpr uint32_t kBinaryMagic = 0x31525947u;
constexpr size_t kBinaryRecordBytes = 96;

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
}  // namespace detail

// Writes kBinaryRecordBytes to `out`; allocates nothing.
inline void encode_binary_rate(const BinaryRate& r, char* out) {
    using detail::bits;
    using detail::put;
    put(out + 0, kBinaryMagic, 4);
    put(out + 4, kBinaryRecordBytes, 2);
    put(out + 6, 0, 2);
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

// False when `size` is short or the magic or size field is wrong.
inline bool decode_binary_rate(const char* p, size_t size, BinaryRate& r) {
    using detail::bits;
    using detail::get;
    if (size < kBinaryRecordBytes || get(p, 4) != kBinaryMagic || get(p + 4, 2) != kBinaryRecordBytes) return false;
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
    return true;
}

}  // namespace gyrod::wire
