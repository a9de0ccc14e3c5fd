// IIO scan elements: the type strings the kernel prints in scan_elements/*_type,
// how a scan is laid out, and decoding (and, for the fake device, encoding)
// of one element. Pure functions, no I/O; unit-tested over every form.
//
//   [be|le]:[s|u]BITS/STORAGE[XREPEAT]>>SHIFT      e.g. le:s16/16>>0, be:u12/16>>4, le:s16/16X4>>0
#pragma once
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "model/base/result.h"
#include "model/types.h"

namespace gyrod {

struct ScanType {
    bool big_endian = false;
    bool is_signed = true;
    unsigned bits = 16;          // significant bits
    unsigned storage_bits = 16;  // 8, 16, 32 or 64
    unsigned shift = 0;          // right shift before masking
    unsigned repeat = 1;         // elements of this channel per scan

    size_t element_bytes() const { return storage_bits / 8; }
    size_t bytes() const { return element_bytes() * repeat; }  // also the channel's alignment
    bool operator==(const ScanType&) const = default;
};

// Strict: anything the kernel would not print is an error naming the text.
Result<ScanType> parse_scan_type(std::string_view text);
std::string format_scan_type(const ScanType& t);  // as the kernel prints it (without newline)

// Byte offsets of enabled channels in scan-index order, each aligned to its own
// size, and the scan size padded to the largest (the kernel's and libiio's rule).
struct ScanLayout {
    std::vector<size_t> offsets;
    size_t scan_bytes = 0;
};
ScanLayout compute_scan_layout(std::span<const ScanType> channels_in_index_order);

// Element `k` (< repeat) of a channel starting at `p`: shifted, masked and
// sign-extended. Never allocates.
int64_t decode_scan_element(const uint8_t* p, const ScanType& t, unsigned k = 0);
// The inverse, for the fake device: writes `value` (clamped to the type's range)
// into element k, leaving bits outside the field zero.
void encode_scan_element(uint8_t* p, const ScanType& t, int64_t value, unsigned k = 0);
// One channel of a scan as a physical value: (raw + offset) * scale, where an
// oversampled channel (repeat > 1) contributes the mean of its repeats.
struct ChannelConversion {
    ScanType type;
    size_t offset_bytes = 0;  // within the scan
    double scale = 1;         // SI unit per LSB
    double offset_lsb = 0;
};
inline double convert_channel(const uint8_t* scan, const ChannelConversion& c) {
    if (c.type.repeat == 1)
        return (double(decode_scan_element(scan + c.offset_bytes, c.type)) + c.offset_lsb) * c.scale;
    double sum = 0;
    for (unsigned k = 0; k < c.type.repeat; ++k) sum += double(decode_scan_element(scan + c.offset_bytes, c.type, k));
    return (sum / c.type.repeat + c.offset_lsb) * c.scale;
}

// The representable range of the type.
int64_t scan_type_min(const ScanType& t);
int64_t scan_type_max(const ScanType& t);

// "a, b, c; d, e, f; g, h, i" (the kernel's mount_matrix format), rows of the
// rotation taking sensor axes to the body frame. Rejects anything else, and
// matrices that are not orthonormal within `tolerance`.
Result<Mat3> parse_mount_matrix(std::string_view text, double tolerance = 1e-3);
std::string format_mount_matrix(const Mat3& m);

// The rate a driver with this sampling_frequency_available would apply for
// wanted_hz: the nearest listed value ("12.5 25 50 100"), or the nearest step
// of a range ("[min step max]"). Rejects text that is neither.
Result<double> nearest_available_rate(std::string_view available, double wanted_hz);

}  // namespace gyrod
