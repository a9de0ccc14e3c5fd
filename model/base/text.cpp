#include "model/base/text.h"

#include <charconv>
#include <cmath>
#include <cstring>

namespace gyrod {

std::string_view trim(std::string_view s, std::string_view chars) {
    const size_t a = s.find_first_not_of(chars);
    if (a == std::string_view::npos) return {};
    const size_t b = s.find_last_not_of(chars);
    return s.substr(a, b - a + 1);
}

namespace {
bool equals_ignore_case(std::string_view a, std::string_view b) {
    if (a.size() != b.size()) return false;
    for (size_t i = 0; i < a.size(); ++i) {
        char c = a[i];
        if (c >= 'A' && c <= 'Z') c = char(c - 'A' + 'a');
        if (c != b[i]) return false;
    }
    return true;
}
}  // namespace

NumberVerdict parse_number(std::string_view s, double& out, bool decimal_comma) {
    char buf[64];
    if (s.empty() || s.size() >= sizeof buf) return NumberVerdict::Bad;
    std::memcpy(buf, s.data(), s.size());
    if (decimal_comma)
        for (size_t i = 0; i < s.size(); ++i)
            if (buf[i] == ',') buf[i] = '.';
    std::string_view v(buf, s.size());
    if (v.front() == '+') v.remove_prefix(1);
    if (v.empty()) return NumberVerdict::Bad;
    std::string_view word = v.front() == '-' ? v.substr(1) : v;
    if (equals_ignore_case(word, "nan") || equals_ignore_case(word, "inf") || equals_ignore_case(word, "infinity"))
        return NumberVerdict::NonFinite;
    double d = 0;
    auto [p, ec] = std::from_chars(v.data(), v.data() + v.size(), d);
    if (p != v.data() + v.size()) return NumberVerdict::Bad;
    if (ec == std::errc::result_out_of_range) return NumberVerdict::NonFinite;
    if (ec != std::errc()) return NumberVerdict::Bad;
    if (!std::isfinite(d)) return NumberVerdict::NonFinite;
    out = d;
    return NumberVerdict::Ok;
}

bool parse_double(std::string_view s, double& out) { return parse_number(trim(s, " \t"), out) == NumberVerdict::Ok; }

bool parse_int(std::string_view s, long long& out) {
    if (!s.empty() && s.front() == '+') s.remove_prefix(1);
    if (s.empty()) return false;
    long long v = 0;
    auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
    if (ec != std::errc() || p != s.data() + s.size()) return false;
    out = v;
    return true;
}

bool parse_uint(std::string_view s, unsigned& out) {
    if (s.empty() || s.front() < '0' || s.front() > '9') return false;
    unsigned v = 0;
    auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
    if (ec != std::errc() || p != s.data() + s.size()) return false;
    out = v;
    return true;
}

size_t split_fields(std::string_view line, char sep, std::string_view* fields, size_t max_fields,
                    std::string_view blanks) {
    size_t n = 0, start = 0;
    for (size_t i = 0; i <= line.size(); ++i) {
        if (i < line.size() && line[i] != sep) continue;
        if (n == max_fields) return max_fields + 1;
        fields[n++] = trim(line.substr(start, i - start), blanks);
        start = i + 1;
    }
    return n;
}

std::vector<std::string_view> split(std::string_view s, char sep) {
    std::vector<std::string_view> out;
    size_t start = 0;
    for (size_t i = 0; i <= s.size(); ++i) {
        if (i == s.size() || s[i] == sep) {
            out.push_back(s.substr(start, i - start));
            start = i + 1;
        }
    }
    return out;
}

bool has_control_characters(std::string_view s, std::string_view allowed) {
    for (unsigned char c : s)
        if ((c < 0x20 && allowed.find(char(c)) == std::string_view::npos) || c == 0x7f) return true;
    return false;
}

bool is_ascii(std::string_view s) {
    for (unsigned char c : s)
        if (c >= 0x80) return false;
    return true;
}

namespace {
// Length of the well-formed UTF-8 sequence at s[i], or 0 (Unicode 15, table 3-7).
size_t utf8_sequence_length(std::string_view s, size_t i) {
    const auto byte = [&](size_t k) { return k < s.size() ? static_cast<unsigned char>(s[k]) : 0u; };
    const unsigned c = byte(i);
    if (c < 0x80) return 1;
    const auto cont = [&](size_t k, unsigned lo = 0x80, unsigned hi = 0xBF) {
        const unsigned b = byte(k);
        return k < s.size() && b >= lo && b <= hi;
    };
    if (c >= 0xC2 && c <= 0xDF) return cont(i + 1) ? 2 : 0;
    if (c >= 0xE0 && c <= 0xEF) {
        const unsigned lo = c == 0xE0 ? 0xA0 : 0x80, hi = c == 0xED ? 0x9F : 0xBF;
        return cont(i + 1, lo, hi) && cont(i + 2) ? 3 : 0;
    }
    if (c >= 0xF0 && c <= 0xF4) {
        const unsigned lo = c == 0xF0 ? 0x90 : 0x80, hi = c == 0xF4 ? 0x8F : 0xBF;
        return cont(i + 1, lo, hi) && cont(i + 2) && cont(i + 3) ? 4 : 0;
    }
    return 0;
}
}  // namespace

bool is_valid_utf8(std::string_view s) {
    for (size_t i = 0; i < s.size();) {
        const size_t n = utf8_sequence_length(s, i);
        if (n == 0) return false;
        i += n;
    }
    return true;
}

std::string valid_utf8(std::string_view s) {
    std::string out;
    out.reserve(s.size());
    for (size_t i = 0; i < s.size();) {
        const size_t n = utf8_sequence_length(s, i);
        if (n == 0) {
            out += "\xEF\xBF\xBD";  // U+FFFD
            ++i;
        } else {
            out.append(s.substr(i, n));
            i += n;
        }
    }
    return out;
}

}  // namespace gyrod
