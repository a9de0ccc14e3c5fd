#include "drivers/phone_formats.h"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>

#include "model/base/text.h"

namespace gyrod {

namespace {
constexpr size_t kMaxFields = 64;

struct Fields {
    std::array<std::string_view, kMaxFields> f;
    size_t n = 0;
    bool overflow = false;
};

constexpr std::string_view kBlanks = " \t\"\r";  // and the quotes some apps put around fields

bool binary(std::string_view line) { return has_control_characters(line, "\t\r") || !is_ascii(line); }

void split(std::string_view line, char sep, Fields& out) {
    const size_t n = split_fields(line, sep, out.f.data(), kMaxFields, kBlanks);
    out.overflow = n > kMaxFields;
    out.n = out.overflow ? kMaxFields : n;
}

// A numeric field as a line verdict: Sample when it parsed.
LineVerdict number_field(std::string_view s, bool decimal_comma, double& out) {
    switch (parse_number(s, out, decimal_comma)) {
        case NumberVerdict::Bad: return LineVerdict::BadNumber;
        case NumberVerdict::NonFinite: return LineVerdict::NonFinite;
        case NumberVerdict::Ok: break;
    }
    return LineVerdict::Sample;
}

bool is_integer_token(std::string_view s) {
    if (s.empty() || s.size() > 3) return false;
    for (char ch : s)
        if (ch < '0' || ch > '9') return false;
    return true;
}

LineVerdict vec3(const Fields& f, size_t at, bool decimal_comma, double unit, Vec3& out) {
    for (int a = 0; a < 3; ++a) {
        double v = 0;
        if (auto r = number_field(f.f[at + size_t(a)], decimal_comma, v); r != LineVerdict::Sample) return r;
        out[a] = v * unit;
    }
    return LineVerdict::Sample;
}

LineVerdict check_rate(const Vec3& g, const PhoneLineOptions& o) {
    return g.cwiseAbs().maxCoeff() > o.max_abs_rate_rad_s ? LineVerdict::Absurd : LineVerdict::Sample;
}

bool looks_like_header(std::string_view first_field) {
    // Header lines start with a name, not a number.
    if (first_field.empty()) return false;
    const char c = first_field.front();
    return (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z' && c != 'n' && c != 'i');
}

LineVerdict parse_hyperimu(std::string_view line, const PhoneLineOptions& o, PhoneSample& out) {
    if (!line.empty() && line.front() == '@') return LineVerdict::Skip;  // HyperIMU's info lines
    Fields f;
    split(line, ',', f);
    if (f.overflow) return LineVerdict::FieldCount;
    if (looks_like_header(f.f[0])) return LineVerdict::Skip;
    const size_t want = size_t(o.hyperimu_timestamp) + 3 * size_t(o.hyperimu_sensors);
    if (f.n != want) return LineVerdict::FieldCount;
    size_t at = 0;
    if (o.hyperimu_timestamp) {
        double ms = 0;
        if (auto r = number_field(f.f[0], false, ms); r != LineVerdict::Sample) return r;
        if (ms < 0) return LineVerdict::Absurd;
        out.has_time = true;
        out.phone_time_s = ms * 1e-3;
        at = 1;
    }
    for (int s = 0; s < o.hyperimu_sensors; ++s) {  // every triple must parse, used or not
        Vec3 v;
        if (auto r = vec3(f, at + 3 * size_t(s), false, 1.0, v); r != LineVerdict::Sample) return r;
        if (s == o.hyperimu_gyro_index) out.gyro_rad_s = v;
        if (s == o.hyperimu_accel_index) {
            out.has_accel = true;
            out.accel_m_s2 = v;
        }
    }
    return check_rate(out.gyro_rad_s, o);
}

LineVerdict parse_sensorstream(std::string_view line, const PhoneLineOptions& o, PhoneSample& out) {
    Fields f;
    split(line, ',', f);
    if (f.overflow) return LineVerdict::FieldCount;
    if (f.n < 1 || (f.n == 1 && f.f[0].empty())) return LineVerdict::Skip;
    double t = 0;
    if (auto r = number_field(f.f[0], false, t); r != LineVerdict::Sample) return r;
    if (t < 0) return LineVerdict::Absurd;
    out.has_time = true;
    out.phone_time_s = t;
    bool have_gyro = false;
    size_t i = 1;
    while (i < f.n) {
        if (!is_integer_token(f.f[i])) return LineVerdict::BadNumber;  // lost the group structure
        int id = 0;
        std::from_chars(f.f[i].data(), f.f[i].data() + f.f[i].size(), id);
        ++i;
        // The app's documented sensors carry three values (1 GPS, 3 accel, 4 gyro, 5 mag,
        // 6 orientation, 7 linear acceleration, 8 gravity); for other ids the values
        // run until the next integer token (ids are printed without a decimal point).
        size_t end = i;
        if (id == 1 || (id >= 3 && id <= 8))
            end = std::min(f.n, i + 3);
        else
            while (end < f.n && !is_integer_token(f.f[end])) ++end;
        const size_t count = end - i;
        if (id == 3 || id == 4) {
            if (count != 3) return LineVerdict::FieldCount;
            Vec3 v;
            if (auto r = vec3(f, i, false, 1.0, v); r != LineVerdict::Sample) return r;
            if (id == 4) {
                out.gyro_rad_s = v;
                have_gyro = true;
            } else {
                out.has_accel = true;
                out.accel_m_s2 = v;
            }
        } else {
            for (size_t k = i; k < end; ++k) {  // other sensors: must still be numbers
                double v = 0;
                if (parse_number(f.f[k], v) == NumberVerdict::Bad) return LineVerdict::BadNumber;
            }
        }
        i = end;
    }
    if (!have_gyro) return LineVerdict::Skip;  // an event without the gyroscope
    return check_rate(out.gyro_rad_s, o);
}

LineVerdict parse_phyphox(std::string_view line, const PhoneLineOptions& o, PhoneSample& out) {
    // Separator: tab or ';' if present (then ',' may be the decimal mark), else ','.
    char sep = ',';
    if (line.find('\t') != std::string_view::npos)
        sep = '\t';
    else if (line.find(';') != std::string_view::npos)
        sep = ';';
    Fields f;
    split(line, sep, f);
    if (f.overflow) return LineVerdict::FieldCount;
    if (looks_like_header(f.f[0])) return LineVerdict::Skip;
    if (f.n != 4 && f.n != 5) return LineVerdict::FieldCount;  // time, x, y, z[, absolute]
    const bool decimal_comma = sep != ',';
    double t = 0;
    if (auto r = number_field(f.f[0], decimal_comma, t); r != LineVerdict::Sample) return r;
    out.has_time = true;
    out.phone_time_s = t;
    if (auto r = vec3(f, 1, decimal_comma, 1.0, out.gyro_rad_s); r != LineVerdict::Sample) return r;
    return check_rate(out.gyro_rad_s, o);
}

LineVerdict parse_csv(std::string_view line, const PhoneLineOptions& o, PhoneSample& out) {
    Fields f;
    split(line, ',', f);
    if (f.overflow) return LineVerdict::FieldCount;
    if (looks_like_header(f.f[0]) || (!f.f[0].empty() && f.f[0].front() == '#')) return LineVerdict::Skip;
    if (f.n != 4 && f.n != 7) return LineVerdict::FieldCount;
    double t = 0;
    if (auto r = number_field(f.f[0], false, t); r != LineVerdict::Sample) return r;
    out.has_time = true;
    out.phone_time_s = t * o.time_unit_s;
    if (auto r = vec3(f, 1, false, o.gyro_unit_rad, out.gyro_rad_s); r != LineVerdict::Sample) return r;
    if (f.n == 7) {
        if (auto r = vec3(f, 4, false, 1.0, out.accel_m_s2); r != LineVerdict::Sample) return r;
        out.has_accel = true;
    }
    return check_rate(out.gyro_rad_s, o);
}
}  // namespace

std::string_view to_string(PhoneFormat f) {
    switch (f) {
        case PhoneFormat::HyperImu: return "hyperimu";
        case PhoneFormat::SensorStream: return "sensorstream";
        case PhoneFormat::Phyphox: return "phyphox";
        case PhoneFormat::Csv: return "csv";
        case PhoneFormat::Auto: return "auto";
    }
    return "?";
}

Result<PhoneFormat> phone_format_from_string(std::string_view s) {
    for (PhoneFormat f :
         {PhoneFormat::HyperImu, PhoneFormat::SensorStream, PhoneFormat::Phyphox, PhoneFormat::Csv, PhoneFormat::Auto})
        if (s == to_string(f)) return f;
    return make_error(EINVAL, "unknown format '" + std::string(s) + "' (hyperimu, sensorstream, phyphox, csv, auto)");
}

std::string_view to_string(LineVerdict v) {
    switch (v) {
        case LineVerdict::Sample: return "sample";
        case LineVerdict::Skip: return "skipped";
        case LineVerdict::TooLong: return "too_long";
        case LineVerdict::Binary: return "binary";
        case LineVerdict::FieldCount: return "field_count";
        case LineVerdict::BadNumber: return "bad_number";
        case LineVerdict::NonFinite: return "non_finite";
        case LineVerdict::Absurd: return "absurd";
    }
    return "?";
}

LineVerdict parse_phone_line(PhoneFormat format, std::string_view line, const PhoneLineOptions& options,
                             PhoneSample& out) {
    out = PhoneSample{};
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    if (binary(line)) return LineVerdict::Binary;
    if (trim(line, kBlanks).empty()) return LineVerdict::Skip;
    switch (format) {
        case PhoneFormat::HyperImu: return parse_hyperimu(line, options, out);
        case PhoneFormat::SensorStream: return parse_sensorstream(line, options, out);
        case PhoneFormat::Phyphox: return parse_phyphox(line, options, out);
        case PhoneFormat::Csv: return parse_csv(line, options, out);
        case PhoneFormat::Auto: return LineVerdict::Skip;  // the caller detects first
    }
    return LineVerdict::Skip;
}

PhoneFormat detect_phone_format(std::string_view line) {
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    if (binary(line) || trim(line, kBlanks).empty()) return PhoneFormat::Auto;
    if (line.front() == '@') return PhoneFormat::HyperImu;
    if (line.find('\t') != std::string_view::npos || line.find(';') != std::string_view::npos)
        return PhoneFormat::Phyphox;
    Fields f;
    split(line, ',', f);
    if (f.overflow || f.n == 0) return PhoneFormat::Auto;
    if (looks_like_header(f.f[0])) {
        // phyphox headers name "Time (s)" and "Gyroscope x (rad/s)"; anything else is left undecided.
        return line.find("Gyroscope") != std::string_view::npos ? PhoneFormat::Phyphox : PhoneFormat::Auto;
    }
    // Sensorstream: a time, then an integer id (3, 4, 5...) followed by values.
    if (f.n >= 5 && is_integer_token(f.f[1]) && !is_integer_token(f.f[2])) return PhoneFormat::SensorStream;
    double t = 0;
    if (parse_number(f.f[0], t) != NumberVerdict::Ok) return PhoneFormat::Auto;
    // HyperIMU stamps Unix milliseconds (13 digits); csv and phyphox use seconds.
    if (t > 1e11 && (f.n - 1) % 3 == 0) return PhoneFormat::HyperImu;
    if (f.n == 4 || f.n == 7) return PhoneFormat::Csv;
    return PhoneFormat::Auto;
}

}  // namespace gyrod
