// Line parsers for what phone sensor-streaming apps send. Each takes one line
// (no newline) and yields a gyro sample, a line to skip (header, comment, an
// event without gyro), or a rejection with its reason. No allocation, no
// exceptions: they sit on the per-sample path and are fuzzed.
//
//   hyperimu      [ms,]x,y,z[,x,y,z...] per sensor in `sensors=` order; '@' lines and headers skipped
//   sensorstream  86523.41236, 3, ax,ay,az, 4, gx,gy,gz, 5, ...   (seconds since boot, then id groups)
//   phyphox       time s, gyro x, y, z (rad/s); ',' '\t' or ';' separated, '.' or ',' decimals
//   csv           t,gx,gy,gz[,ax,ay,az]; units=rad/s|deg/s, time=s|ms|ns
#pragma once
#include <array>
#include <cstdint>
#include <string_view>

#include "model/base/result.h"
#include "model/types.h"

namespace gyrod {

enum class PhoneFormat { HyperImu, SensorStream, Phyphox, Csv, Auto };
std::string_view to_string(PhoneFormat f);
Result<PhoneFormat> phone_format_from_string(std::string_view s);

enum class LineVerdict {
    Sample,      // gyro (and maybe accel and a phone time) parsed
    Skip,        // a header, comment, blank line or an event without gyro: not an error
    TooLong,     // longer than the framing limit (counted by the framer)
    Binary,      // control or non-ASCII bytes
    FieldCount,  // wrong number of fields (truncated lines land here)
    BadNumber,   // a field that is not a number
    NonFinite,   // NaN or Inf
    Absurd,      // |rate| beyond the limit (35 rad/s), or a time that goes nowhere
};
constexpr int kLineVerdicts = 8;
std::string_view to_string(LineVerdict v);

struct PhoneLineOptions {
    double gyro_unit_rad = 1.0;        // csv: rad per unit (deg/s = pi/180)
    double time_unit_s = 1.0;          // csv: seconds per time unit (ms = 1e-3)
    bool hyperimu_timestamp = true;    // hyperimu: the first field is Unix ms
    int hyperimu_sensors = 1;          // hyperimu: triples per line
    int hyperimu_gyro_index = 0;       // hyperimu: which triple is the gyro
    int hyperimu_accel_index = -1;     // hyperimu: which triple is the accelerometer (-1 none)
    double max_abs_rate_rad_s = 35.0;  // beyond this a line is absurd
};

struct PhoneSample {
    bool has_time = false;
    double phone_time_s = 0;  // the phone's clock, seconds (any epoch)
    Vec3 gyro_rad_s = Vec3::Zero();
    bool has_accel = false;
    Vec3 accel_m_s2 = Vec3::Zero();
};

LineVerdict parse_phone_line(PhoneFormat format, std::string_view line, const PhoneLineOptions& options,
                             PhoneSample& out);

// Picks a format from the first lines of a stream; Auto if it cannot tell yet.
PhoneFormat detect_phone_format(std::string_view line);

}  // namespace gyrod
