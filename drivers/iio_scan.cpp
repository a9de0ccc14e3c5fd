#include "drivers/iio_scan.h"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <vector>

#include "drivers/source_uri.h"

namespace gyrod {

namespace {
bool take_uint(std::string_view& s, unsigned& out) {
    const char* b = s.data();
    const char* e = s.data() + s.size();
    auto [p, ec] = std::from_chars(b, e, out);
    if (ec != std::errc{} || p == b) return false;
    s.remove_prefix(size_t(p - b));
    return true;
}
bool take(std::string_view& s, std::string_view lit) {
    if (s.substr(0, lit.size()) != lit) return false;
    s.remove_prefix(lit.size());
    return true;
}
}  // namespace

Result<ScanType> parse_scan_type(std::string_view text) {
    std::string_view s = text;
    while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.remove_suffix(1);
    auto bad = [&](const char* why) {
        std::string m = "scan type '";  // appended, not chained: GCC 12 -Wrestrict false positive
        m.append(text).append("': ").append(why);
        return make_error(EINVAL, m);
    };
    ScanType t;
    if (take(s, "le:"))
        t.big_endian = false;
    else if (take(s, "be:"))
        t.big_endian = true;
    else
        return bad("wants le: or be:");
    if (take(s, "s"))
        t.is_signed = true;
    else if (take(s, "u"))
        t.is_signed = false;
    else
        return bad("wants s or u after the endianness");
    if (!take_uint(s, t.bits) || !take(s, "/") || !take_uint(s, t.storage_bits)) return bad("wants BITS/STORAGE");
    if (take(s, "X")) {
        if (!take_uint(s, t.repeat) || t.repeat < 1) return bad("wants a repeat count >= 1 after X");
    }
    if (!take(s, ">>") || !take_uint(s, t.shift)) return bad("wants >>SHIFT");
    if (!s.empty()) return bad("trailing characters");
    if (t.storage_bits != 8 && t.storage_bits != 16 && t.storage_bits != 32 && t.storage_bits != 64)
        return bad("storage must be 8, 16, 32 or 64 bits");
    if (t.bits < 1 || t.bits + t.shift > t.storage_bits) return bad("bits + shift exceed the storage");
    if (t.repeat > 1024) return bad("repeat count is absurd");
    return t;
}

std::string format_scan_type(const ScanType& t) {
    char buf[48];
    if (t.repeat > 1)
        std::snprintf(buf, sizeof buf, "%s:%c%u/%uX%u>>%u", t.big_endian ? "be" : "le", t.is_signed ? 's' : 'u', t.bits,
                      t.storage_bits, t.repeat, t.shift);
    else
        std::snprintf(buf, sizeof buf, "%s:%c%u/%u>>%u", t.big_endian ? "be" : "le", t.is_signed ? 's' : 'u', t.bits,
                      t.storage_bits, t.shift);
    return buf;
}

ScanLayout compute_scan_layout(std::span<const ScanType> channels) {
    ScanLayout l;
    size_t largest = 1;
    for (const ScanType& t : channels) {
        const size_t len = t.bytes();
        if (l.scan_bytes % len) l.scan_bytes += len - l.scan_bytes % len;
        l.offsets.push_back(l.scan_bytes);
        l.scan_bytes += len;
        largest = std::max(largest, len);
    }
    if (l.scan_bytes % largest) l.scan_bytes += largest - l.scan_bytes % largest;
    return l;
}

int64_t decode_scan_element(const uint8_t* p, const ScanType& t, unsigned k) {
    const size_t n = t.element_bytes();
    p += size_t(k) * n;
    uint64_t v = 0;
    if (t.big_endian)
        for (size_t i = 0; i < n; ++i) v = (v << 8) | p[i];
    else
        for (size_t i = n; i-- > 0;) v = (v << 8) | p[i];
    v >>= t.shift;
    if (t.bits < 64) {
        v &= (uint64_t(1) << t.bits) - 1;
        if (t.is_signed && (v >> (t.bits - 1)) & 1) v |= ~((uint64_t(1) << t.bits) - 1);  // sign-extend
    }
    return int64_t(v);
}

int64_t scan_type_min(const ScanType& t) {
    if (!t.is_signed) return 0;
    return t.bits >= 64 ? INT64_MIN : -(int64_t(1) << (t.bits - 1));
}

int64_t scan_type_max(const ScanType& t) {
    if (t.is_signed) return t.bits >= 64 ? INT64_MAX : (int64_t(1) << (t.bits - 1)) - 1;
    return t.bits >= 63 ? INT64_MAX : (int64_t(1) << t.bits) - 1;
}

void encode_scan_element(uint8_t* p, const ScanType& t, int64_t value, unsigned k) {
    value = std::clamp(value, scan_type_min(t), scan_type_max(t));
    uint64_t v = uint64_t(value);
    if (t.bits < 64) v &= (uint64_t(1) << t.bits) - 1;
    v <<= t.shift;
    const size_t n = t.element_bytes();
    p += size_t(k) * n;
    for (size_t i = 0; i < n; ++i) {
        const uint8_t byte = uint8_t(v >> (8 * i));
        p[t.big_endian ? n - 1 - i : i] = byte;
    }
}

Result<Mat3> parse_mount_matrix(std::string_view text, double tolerance) {
    std::string_view s = text;
    while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.remove_suffix(1);
    auto bad = [&](const std::string& why) {
        std::string m = "mount matrix '";
        m.append(text).append("': ").append(why);
        return make_error(EINVAL, m);
    };
    Mat3 m;
    for (int r = 0; r < 3; ++r) {
        const size_t semi = s.find(';');
        if ((r < 2) != (semi != std::string_view::npos)) return bad("wants three rows separated by ';'");
        std::string_view row = s.substr(0, semi);
        s = semi == std::string_view::npos ? std::string_view{} : s.substr(semi + 1);
        for (int c = 0; c < 3; ++c) {
            const size_t comma = row.find(',');
            if ((c < 2) != (comma != std::string_view::npos))
                return bad("wants three numbers per row separated by ','");
            std::string_view cell = row.substr(0, comma);
            while (!cell.empty() && cell.front() == ' ') cell.remove_prefix(1);
            while (!cell.empty() && cell.back() == ' ') cell.remove_suffix(1);
            double v = 0;
            if (!parse_double(cell, v) || !std::isfinite(v)) {
                std::string why(1, '\'');
                why.append(cell).append("' is not a number");
                return bad(why);
            }
            m(r, c) = v;
            row = comma == std::string_view::npos ? std::string_view{} : row.substr(comma + 1);
        }
    }
    const double err = (m * m.transpose() - Mat3::Identity()).cwiseAbs().maxCoeff();
    if (err > tolerance) return bad("not a rotation (rows are not orthonormal)");
    return m;
}

std::string format_mount_matrix(const Mat3& m) {
    std::string out;
    char buf[32];
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) {
            std::snprintf(buf, sizeof buf, "%.6g", m(r, c));
            out += buf;
            out += c < 2 ? ", " : (r < 2 ? "; " : "");
        }
    return out;
}

Result<double> nearest_available_rate(std::string_view available, double wanted_hz) {
    std::vector<double> values;
    const bool range = available.find('[') != std::string_view::npos;
    auto bad = [&] {
        return make_error(
            EINVAL, "cannot parse '" + std::string(available) + "' as rates (a list of numbers, or [min step max])");
    };
    size_t i = 0;
    auto separator = [range](char c) {
        return c == ' ' || c == '\t' || c == '\n' || c == ',' || (range && (c == '[' || c == ']'));
    };
    auto skip = [&] {
        while (i < available.size() && separator(available[i])) ++i;
    };
    for (skip(); i < available.size(); skip()) {
        double v = 0;
        const auto [end, ec] = std::from_chars(available.data() + i, available.data() + available.size(), v);
        if (ec != std::errc() || !std::isfinite(v) || v <= 0) return bad();
        values.push_back(v);
        i = size_t(end - available.data());
        if (values.size() > 256) return bad();
    }
    if (values.empty()) return bad();
    if (range) {
        if (values.size() != 3 || values[0] > values[2]) return bad();
        const double lo = values[0], step = values[1], hi = values[2];
        const double clamped = std::clamp(wanted_hz, lo, hi);
        const double k = std::round((clamped - lo) / step);
        return std::min(hi, lo + k * step);
    }
    double best = values.front();
    for (double v : values)
        if (std::abs(v - wanted_hz) < std::abs(best - wanted_hz)) best = v;
    return best;
}

}  // namespace gyrod
