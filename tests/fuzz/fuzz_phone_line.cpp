// Every phone line parser, and format detection, on arbitrary bytes. The
// first byte picks the parser options so one corpus covers all formats.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include "drivers/phone_formats.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    if (size == 0) return 0;
    gyrod::PhoneLineOptions o;
    o.hyperimu_timestamp = data[0] & 1;
    o.hyperimu_sensors = 1 + (data[0] >> 1) % 3;
    o.hyperimu_gyro_index = (data[0] >> 3) % o.hyperimu_sensors;
    const std::string_view line(reinterpret_cast<const char*>(data + 1), size - 1);
    (void)gyrod::detect_phone_format(line);
    for (auto f : {gyrod::PhoneFormat::HyperImu, gyrod::PhoneFormat::SensorStream, gyrod::PhoneFormat::Phyphox,
                   gyrod::PhoneFormat::Csv}) {
        gyrod::PhoneSample s;
        if (gyrod::parse_phone_line(f, line, o, s) == gyrod::LineVerdict::Sample) {
            // A sample is always finite and within the limit.
            if (!s.gyro_rad_s.allFinite() || s.gyro_rad_s.cwiseAbs().maxCoeff() > o.max_abs_rate_rad_s) std::abort();
            if (s.has_time && !std::isfinite(s.phone_time_s)) std::abort();
        }
    }
    return 0;
}
