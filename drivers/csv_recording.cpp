#include "drivers/csv_recording.h"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "drivers/source.h"
#include "drivers/time_guard.h"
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
    bool xsens = false;
    bool has_accel() const { return accel[0] >= 0 && accel[1] >= 0 && accel[2] >= 0; }
    bool has_truth() const { return bias[0] >= 0 && bias[1] >= 0 && bias[2] >= 0; }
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

// Lines without their end, blank ones skipped, with the line number.
class LineReader {
public:
    explicit LineReader(std::string_view text) : text_(text) {}
    bool next(std::string_view& line) {
        while (pos_ < text_.size()) {
            size_t nl = text_.find('\n', pos_);
            if (nl == std::string_view::npos) nl = text_.size();
            line = text_.substr(pos_, nl - pos_);
            pos_ = nl + 1;
            ++line_no_;
            if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
            if (!trim(line, kBlanks).empty()) return true;
        }
        return false;
    }
    size_t line_no() const { return line_no_; }

private:
    std::string_view text_;
    size_t pos_ = 0, line_no_ = 0;
};

// The most frequent of tab, ';', ',' outside quotes in the header.
char detect_separator(std::string_view header) {
    size_t counts[3] = {0, 0, 0};
    bool quoted = false;
    for (char c : header) {
        if (c == '"') quoted = !quoted;
        if (quoted) continue;
        if (c == '\t') ++counts[0];
        if (c == ';') ++counts[1];
        if (c == ',') ++counts[2];
    }
    if (counts[0] >= counts[1] && counts[0] >= counts[2] && counts[0] > 0) return '\t';
    return counts[1] >= counts[2] && counts[1] > 0 ? ';' : ',';
}

void classify_column(const std::string& header_field, int idx, Columns& col) {
    std::string base, unit;
    split_unit(header_field, base, unit);
    const int ax = axis_of(base);
    if (col.time < 0 && (starts(base, "time") || base == "t" || base == "t_s" || base == "t_ns" || base == "t_ms")) {
        col.time = idx;
        if (unit == "ms" || base == "t_ms")
            col.time_scale = 1e-3;
        else if (unit == "ns" || base == "t_ns")
            col.time_scale = 1e-9;
        else if (unit == "us")
            col.time_scale = 1e-6;
    } else if (starts(base, "true_bias") && ax >= 0) {
        col.bias[ax] = idx;
    } else if (base == "moving") {
        col.moving = idx;
    } else if (ax >= 0 && (starts(base, "gyro") || starts(base, "w_") || starts(base, "omega") ||
                           starts(base, "angular") || base == "gx" || base == "gy" || base == "gz")) {
        col.gyro[ax] = idx;
        if (unit == "rad/s") {
            col.gyro_scale = 1.0;
            col.gyro_unit_known = true;
        }
        if (unit == "deg/s" || unit == "dps" || unit == "°/s") {
            col.gyro_scale = kDegToRad;
            col.gyro_unit_known = true;
        }
        if (starts(base, "w_")) col.xsens = true;
    } else if (ax >= 0 && (starts(base, "acc") || starts(base, "f_") || base == "ax" || base == "ay" || base == "az")) {
        col.accel[ax] = idx;
        if (unit == "g") col.accel_scale = kStandardGravity_m_s2;
    } else if (starts(base, "temp")) {
        col.temp = idx;
    }
}

Result<Columns> parse_header(std::string_view header, char sep, const CsvImportOptions& options, Recording& rec) {
    std::vector<std::string_view> fields;
    split_quoted(header, sep, fields);
    Columns col;
    for (size_t i = 0; i < fields.size(); ++i) classify_column(lower(fields[i]), int(i), col);
    for (int a = 0; a < 3; ++a)
        if (col.gyro[a] < 0)
            return make_error(EINVAL, "header (line 1) has no gyro " + std::string(1, char('x' + a)) +
                                          " column; expected e.g. \"Gyroscope x (rad/s)\", gyro_x or w_x");
    if (col.time < 0) return make_error(EINVAL, "header (line 1) has no time column (Time, t, t_s, t_ns)");
    const bool phyphox = lower(header).find("gyroscope x") != std::string::npos;
    rec.format = phyphox ? "phyphox" : col.xsens ? "xsens-dot" : "generic";
    if (options.gyro_unit_rad_per_unit)
        col.gyro_scale = *options.gyro_unit_rad_per_unit;
    else if (!col.gyro_unit_known && col.xsens)
        col.gyro_scale = kDegToRad;  // Xsens DOT exports w_* in deg/s
    else if (!col.gyro_unit_known)
        rec.report.warnings.push_back("no gyro unit in the header; assuming rad/s");
    return col;
}

// One data row's numbers; the worst verdict of the fields it needs.
struct Row {
    ImuSample sample;
    double t_s = 0;
    Vec3 truth = Vec3::Zero();
    double moving = 0;
    NumberVerdict worst = NumberVerdict::Ok;
};

void parse_row(const std::vector<std::string_view>& fields, const Columns& col, bool decimal_comma, Row& row) {
    auto get = [&](int idx, double& v) {
        if (idx < 0 || idx >= int(fields.size())) {
            row.worst = NumberVerdict::Bad;
            return;
        }
        const NumberVerdict r = parse_number(fields[size_t(idx)], v, decimal_comma);
        if (r == NumberVerdict::Bad)
            row.worst = NumberVerdict::Bad;
        else if (r == NumberVerdict::NonFinite && row.worst == NumberVerdict::Ok)
            row.worst = NumberVerdict::NonFinite;
    };
    auto empty = [&](int idx) { return idx >= 0 && idx < int(fields.size()) && fields[size_t(idx)].empty(); };
    get(col.time, row.t_s);
    for (int a = 0; a < 3; ++a) get(col.gyro[a], row.sample.gyro_rad_s[a]);
    // Empty accel fields: this row has no accel reading (a recording of a
    // separate accel device that was not current), never a zero one.
    const bool accel_here = col.has_accel() && !(empty(col.accel[0]) && empty(col.accel[1]) && empty(col.accel[2]));
    if (accel_here)
        for (int a = 0; a < 3; ++a) get(col.accel[a], row.sample.accel_m_s2[a]);
    if (col.has_truth())
        for (int a = 0; a < 3; ++a) get(col.bias[a], row.truth[a]);
    double temp = 0;
    if (col.temp >= 0 && col.temp < int(fields.size()) && !fields[size_t(col.temp)].empty()) get(col.temp, temp);
    if (col.moving >= 0) get(col.moving, row.moving);
    ImuSample& s = row.sample;
    // Beyond int64 nanoseconds (about 292 years) a time is malformed.
    const double t_s = row.t_s * col.time_scale;
    if (!(std::fabs(t_s) < 9e9)) row.worst = NumberVerdict::Bad;
    s.t_ns = std::fabs(t_s) < 9e9 ? int64_t(std::llround(t_s * 1e9)) : 0;
    s.has_accel = accel_here;
    // An empty or missing field is no reading, not 0 degC.
    s.has_temp = col.temp >= 0 && col.temp < int(fields.size()) && !empty(col.temp);
    s.temp_c = temp;
}

// The time policy on one row: false to skip it; t_ns is shifted in place.
bool follow_time(TimeGuard& guard, int64_t& t_ns, Recording& rec, int64_t& shift_ns, int64_t& last_step_ns) {
    const TimeGuard::Verdict v = guard.check(t_ns, TimeGuard::kNoArrival);
    if (v == TimeGuard::Verdict::TimeError) return false;
    const int64_t prev = rec.samples.empty() ? 0 : rec.samples.back().t_ns;
    if (v == TimeGuard::Verdict::NewBase) {
        shift_ns = prev + std::max<int64_t>(last_step_ns, 1) - t_ns;
        if (rec.report.warnings.size() < 20)
            rec.report.warnings.push_back("row " + std::to_string(rec.report.data_rows) +
                                          ": a new time base; later rows follow on from the last one kept");
    }
    t_ns += shift_ns;
    if (!rec.samples.empty()) last_step_ns = t_ns - prev;
    return true;
}

// The rate from the median time step; the samples must move forward in time.
Status set_rate(Recording& rec) {
    if (rec.samples.size() < 2) return make_error(EINVAL, "recording has fewer than two usable samples");
    std::vector<int64_t> dt;
    dt.reserve(rec.samples.size());
    for (size_t i = 1; i < rec.samples.size(); ++i) dt.push_back(rec.samples[i].t_ns - rec.samples[i - 1].t_ns);
    std::nth_element(dt.begin(), dt.begin() + long(dt.size() / 2), dt.end());
    const int64_t med = dt[dt.size() / 2];
    if (med <= 0) return make_error(EINVAL, "recording time column does not increase");
    rec.rate_hz = 1e9 / double(med);
    if (rec.rate_hz < kMinSourceRateHz || rec.rate_hz > kMaxSourceRateHz) {
        char why[128];
        std::snprintf(why, sizeof why, "recording rate %.6g Hz is outside %g..%g Hz", rec.rate_hz, kMinSourceRateHz,
                      kMaxSourceRateHz);
        return make_error(EINVAL, why);
    }
    return Ok{};
}

}  // namespace

Result<Recording> parse_csv_recording(std::string_view text, const CsvImportOptions& options) {
    Recording rec;
    LineReader lines(text);
    std::string_view line;
    if (!lines.next(line)) return make_error(EINVAL, "empty recording: no header line");
    const char sep = detect_separator(line);
    auto col = parse_header(line, sep, options, rec);
    if (!col.ok()) return col.error();
    auto skip = [&](size_t& counter, const std::string& why) {
        ++counter;
        if (rec.report.warnings.size() < 20)
            rec.report.warnings.push_back("line " + std::to_string(lines.line_no()) + ": " + why);
    };
    std::vector<std::string_view> fields;
    // The shared time policy: rows back in time or jumping ahead are
    // skipped; a new time base (a spliced file) is adopted after a few rows,
    // and shifted to follow on from the last row kept.
    TimeGuard time_guard;
    int64_t shift_ns = 0, last_step_ns = 0;
    bool first_data = true;
    int decimal_comma = -1;  // decided on the first data row
    const int needed = std::max({col->time, col->gyro[0], col->gyro[1], col->gyro[2]});
    for (; lines.next(line); first_data = false) {
        if (++rec.report.data_rows > kMaxRecordingRows)
            return make_error(EFBIG, "recording has more than " + std::to_string(kMaxRecordingRows) + " rows");
        split_quoted(line, sep, fields);
        if (decimal_comma < 0) decimal_comma = (sep != ',' && line.find(',') != std::string_view::npos) ? 1 : 0;
        if (int(fields.size()) <= needed) {
            skip(rec.report.skipped_malformed, std::to_string(fields.size()) + " fields, too few");
            continue;
        }
        Row row;
        parse_row(fields, *col, decimal_comma == 1, row);
        ImuSample& s = row.sample;
        if (row.worst == NumberVerdict::Bad) {
            skip(rec.report.skipped_malformed, "unparsable number");
        } else if (row.worst == NumberVerdict::NonFinite) {
            skip(rec.report.skipped_nonfinite, "non-finite value (NaN/Inf) skipped");
        } else if (first_data && s.gyro_rad_s.isZero(0) && (!s.has_accel || s.accel_m_s2.isZero(0))) {
            skip(rec.report.skipped_zero_start, "all-zero first row (start-up artefact) skipped");
        } else if (!follow_time(time_guard, s.t_ns, rec, shift_ns, last_step_ns)) {
            skip(rec.report.skipped_time, "time goes back or jumps ahead: row skipped");
        } else {
            s.gyro_rad_s *= col->gyro_scale;
            s.accel_m_s2 *= col->accel_scale;
            rec.samples.push_back(s);
            if (col->has_truth()) {
                rec.true_bias_rad_s.push_back(row.truth);
                rec.true_moving.push_back(row.moving != 0 ? 1 : 0);
            }
        }
    }
    rec.report.kept = rec.samples.size();
    if (auto st = set_rate(rec); !st.ok()) return st.error();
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
    std::fprintf(f,
                 "t_s,gyro_x (rad/s),gyro_y (rad/s),gyro_z (rad/s),accel_x (m/s^2),accel_y (m/s^2),"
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
