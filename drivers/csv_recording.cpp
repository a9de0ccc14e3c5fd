#include "drivers/csv_recording.h"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "model/base/file.h"
#include "model/base/text.h"

namespace gyrod {
namespace {

std::string lower(std::string_view s) {
    std::string o(s);
    for (char& c : o) c = char(std::tolower(static_cast<unsigned char>(c)));
    return o;
}

constexpr std::string_view kBlanks = " \"'\r";  // around CSV fields

void split_quoted(std::string_view line, char sep, std::vector<std::string_view>& out) {
    out.clear();
    size_t start = 0;
    bool quoted = false;
    for (size_t i = 0; i <= line.size(); ++i) {
        if (i < line.size() && line[i] == '"') quoted = !quoted;
        if (i == line.size() || (line[i] == sep && !quoted)) {
            out.push_back(trim(line.substr(start, i - start), kBlanks));
            start = i + 1;
        }
    }
}

struct Columns {
    int time = -1;
    double time_scale = 1.0;  // to seconds
    int gyro[3] = {-1, -1, -1};
    double gyro_scale = 1.0;  // to rad/s
    bool gyro_unit_known = false;
    int accel[3] = {-1, -1, -1};
    double accel_scale = 1.0;
    int temp = -1;
    int bias[3] = {-1, -1, -1};
    int moving = -1;
};

// "Gyroscope x (rad/s)" -> base "gyroscope x", unit "rad/s".
void split_unit(const std::string& h, std::string& base, std::string& unit) {
    const size_t open = h.find('(');
    const size_t close = h.find(')', open == std::string::npos ? 0 : open);
    if (open != std::string::npos && close != std::string::npos) {
        unit = h.substr(open + 1, close - open - 1);
        base = std::string(trim(h.substr(0, open), kBlanks));
    } else {
        unit.clear();
        base = h;
    }
}

int axis_of(const std::string& base) {
    if (base.empty()) return -1;
    const char c = base.back();
    return c == 'x' ? 0 : c == 'y' ? 1 : c == 'z' ? 2 : -1;
}

bool starts(const std::string& s, std::string_view p) { return s.rfind(p, 0) == 0; }

}  // namespace

Result<Recording> parse_csv_recording(std::string_view text, const CsvImportOptions& options) {
    Recording rec;
    size_t pos = 0, line_no = 0;
    auto next_line = [&](std::string_view& line) {
        while (pos < text.size()) {
            size_t nl = text.find('\n', pos);
            if (nl == std::string_view::npos) nl = text.size();
            line = text.substr(pos, nl - pos);
            pos = nl + 1;
            ++line_no;
            if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
            if (!trim(line, kBlanks).empty()) return true;
        }
        return false;
    };
    std::string_view header;
    if (!next_line(header)) return make_error(EINVAL, "empty recording: no header line");

    // Separator: the most frequent of tab, ';', ',' outside quotes in the header.
    size_t counts[3] = {0, 0, 0};
    bool quoted = false;
    for (char c : header) {
        if (c == '"') quoted = !quoted;
        if (quoted) continue;
        if (c == '\t') ++counts[0];
        if (c == ';') ++counts[1];
        if (c == ',') ++counts[2];
    }
    const char sep = counts[0] >= counts[1] && counts[0] >= counts[2] && counts[0] > 0 ? '\t'
                     : counts[1] >= counts[2] && counts[1] > 0                       ? ';'
                                                                                      : ',';
    std::vector<std::string_view> fields;
    split_quoted(header, sep, fields);
    Columns col;
    bool xsens = false;
    for (size_t i = 0; i < fields.size(); ++i) {
        const std::string h = lower(fields[i]);
        std::string base, unit;
        split_unit(h, base, unit);
        const int ax = axis_of(base);
        const int idx = int(i);
        if (col.time < 0 && (starts(base, "time") || base == "t" || base == "t_s" || base == "t_ns" || base == "t_ms")) {
            col.time = idx;
            if (unit == "ms" || base == "t_ms") col.time_scale = 1e-3;
            else if (unit == "ns" || base == "t_ns") col.time_scale = 1e-9;
            else if (unit == "us") col.time_scale = 1e-6;
        } else if (starts(base, "true_bias") && ax >= 0) {
            col.bias[ax] = idx;
        } else if (base == "moving") {
            col.moving = idx;
        } else if (ax >= 0 && (starts(base, "gyro") || starts(base, "w_") || starts(base, "omega") ||
                               starts(base, "angular") || base == "gx" || base == "gy" || base == "gz")) {
            col.gyro[ax] = idx;
            if (unit == "rad/s") { col.gyro_scale = 1.0; col.gyro_unit_known = true; }
            if (unit == "deg/s" || unit == "dps" || unit == "°/s") { col.gyro_scale = kDegToRad; col.gyro_unit_known = true; }
            if (starts(base, "w_")) xsens = true;
        } else if (ax >= 0 && (starts(base, "acc") || starts(base, "f_") || base == "ax" || base == "ay" || base == "az")) {
            col.accel[ax] = idx;
            if (unit == "g") col.accel_scale = kStandardGravity_m_s2;
        } else if (starts(base, "temp")) {
            col.temp = idx;
        }
    }
    for (int a = 0; a < 3; ++a)
        if (col.gyro[a] < 0)
            return make_error(EINVAL, "header (line 1) has no gyro " + std::string(1, char('x' + a)) +
                                          " column; expected e.g. \"Gyroscope x (rad/s)\", gyro_x or w_x");
    if (col.time < 0) return make_error(EINVAL, "header (line 1) has no time column (Time, t, t_s, t_ns)");
    const bool phyphox = lower(header).find("gyroscope x") != std::string::npos;
    rec.format = phyphox ? "phyphox" : xsens ? "xsens-dot" : "generic";
    if (options.gyro_unit_rad_per_unit) {
        col.gyro_scale = *options.gyro_unit_rad_per_unit;
    } else if (!col.gyro_unit_known) {
        if (xsens) {
            col.gyro_scale = kDegToRad;  // Xsens DOT exports w_* in deg/s
        } else {
            rec.report.warnings.push_back("no gyro unit in the header; assuming rad/s");
        }
    }
    bool has_accel = col.accel[0] >= 0 && col.accel[1] >= 0 && col.accel[2] >= 0;
    const bool has_truth = col.bias[0] >= 0 && col.bias[1] >= 0 && col.bias[2] >= 0;

    auto warn = [&](std::string msg) {
        if (rec.report.warnings.size() < 20) rec.report.warnings.push_back(std::move(msg));
    };
    std::string_view line;
    bool first_data = true;
    int decimal_comma = -1;  // decided on the first data row
    while (next_line(line)) {
        ++rec.report.data_rows;
        split_quoted(line, sep, fields);
        if (decimal_comma < 0) decimal_comma = (sep != ',' && line.find(',') != std::string_view::npos) ? 1 : 0;
        const int needed = std::max({col.time, col.gyro[0], col.gyro[1], col.gyro[2]});
        if (int(fields.size()) <= needed) {
            ++rec.report.skipped_malformed;
            warn("line " + std::to_string(line_no) + ": " + std::to_string(fields.size()) + " fields, too few");
            first_data = false;
            continue;
        }
        ImuSample s;
        double t = 0;
        NumberVerdict worst = NumberVerdict::Ok;
        auto get = [&](int idx, double& v) {
            if (idx < 0 || idx >= int(fields.size())) { worst = NumberVerdict::Bad; return; }
            const NumberVerdict r = parse_number(fields[size_t(idx)], v, decimal_comma == 1);
            if (r == NumberVerdict::Bad) worst = NumberVerdict::Bad;
            else if (r == NumberVerdict::NonFinite && worst == NumberVerdict::Ok) worst = NumberVerdict::NonFinite;
        };
        get(col.time, t);
        for (int a = 0; a < 3; ++a) get(col.gyro[a], s.gyro_rad_s[a]);
        if (has_accel)
            for (int a = 0; a < 3; ++a) get(col.accel[a], s.accel_m_s2[a]);
        Vec3 truth = Vec3::Zero();
        if (has_truth)
            for (int a = 0; a < 3; ++a) get(col.bias[a], truth[a]);
        double temp = 0, moving = 0;
        if (col.temp >= 0 && col.temp < int(fields.size()) && !fields[size_t(col.temp)].empty()) get(col.temp, temp);
        if (col.moving >= 0) get(col.moving, moving);
        if (worst == NumberVerdict::Bad) {
            ++rec.report.skipped_malformed;
            warn("line " + std::to_string(line_no) + ": unparsable number");
            first_data = false;
            continue;
        }
        if (worst == NumberVerdict::NonFinite) {
            ++rec.report.skipped_nonfinite;
            warn("line " + std::to_string(line_no) + ": non-finite value (NaN/Inf) skipped");
            first_data = false;
            continue;
        }
        if (first_data && s.gyro_rad_s.isZero(0) && (!has_accel || s.accel_m_s2.isZero(0))) {
            ++rec.report.skipped_zero_start;
            warn("line " + std::to_string(line_no) + ": all-zero first row (start-up artefact) skipped");
            first_data = false;
            continue;
        }
        first_data = false;
        s.t_ns = int64_t(std::llround(t * col.time_scale * 1e9));
        s.gyro_rad_s *= col.gyro_scale;
        s.has_accel = has_accel;
        s.accel_m_s2 *= col.accel_scale;
        s.has_temp = col.temp >= 0;
        s.temp_c = temp;
        rec.samples.push_back(s);
        if (has_truth) {
            rec.true_bias_rad_s.push_back(truth);
            rec.true_moving.push_back(moving != 0 ? 1 : 0);
        }
    }
    rec.report.kept = rec.samples.size();
    if (rec.samples.size() < 2) return make_error(EINVAL, "recording has fewer than two usable samples");
    std::vector<int64_t> dt;
    dt.reserve(rec.samples.size());
    for (size_t i = 1; i < rec.samples.size(); ++i) dt.push_back(rec.samples[i].t_ns - rec.samples[i - 1].t_ns);
    std::nth_element(dt.begin(), dt.begin() + long(dt.size() / 2), dt.end());
    const int64_t med = dt[dt.size() / 2];
    if (med <= 0) return make_error(EINVAL, "recording time column does not increase");
    rec.rate_hz = 1e9 / double(med);
    return rec;
}

Result<Recording> read_csv_recording(const std::string& path, const CsvImportOptions& options) {
    auto text = read_file(path, kMaxRecordingBytes, "recording");
    if (!text.ok()) return text.error();
    auto r = parse_csv_recording(*text, options);
    if (!r.ok()) return with_context(r.error(), path + ": ");
    return r;
}

Status write_csv_recording(const std::string& path, const std::vector<ImuSample>& samples,
                           const std::vector<Vec3>* true_bias, const std::vector<unsigned char>* moving) {
    FILE* f = std::fopen(path.c_str(), "w");
    if (!f) return make_error(errno, path + ": " + std::strerror(errno));
    std::fprintf(f, "t_s,gyro_x (rad/s),gyro_y (rad/s),gyro_z (rad/s),accel_x (m/s^2),accel_y (m/s^2),"
                    "accel_z (m/s^2),temp (degC)");
    if (true_bias) std::fprintf(f, ",true_bias_x (rad/s),true_bias_y (rad/s),true_bias_z (rad/s),moving");
    std::fprintf(f, "\n");
    for (size_t i = 0; i < samples.size(); ++i) {
        const ImuSample& s = samples[i];
        std::fprintf(f, "%.9f,%.9g,%.9g,%.9g,%.7g,%.7g,%.7g,%.4f", double(s.t_ns) * 1e-9, s.gyro_rad_s.x(),
                     s.gyro_rad_s.y(), s.gyro_rad_s.z(), s.accel_m_s2.x(), s.accel_m_s2.y(), s.accel_m_s2.z(),
                     s.temp_c);
        if (true_bias) {
            const Vec3& b = (*true_bias)[i];
            std::fprintf(f, ",%.9g,%.9g,%.9g,%d", b.x(), b.y(), b.z(), moving ? int((*moving)[i]) : 0);
        }
        std::fprintf(f, "\n");
    }
    if (std::fclose(f) != 0) return make_error(errno, path + ": " + std::strerror(errno));
    return Ok{};
}

}  // namespace gyrod
