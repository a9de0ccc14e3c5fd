// Phone line parsers on fixtures shaped like what the apps document, bad
// lines by reason, and format detection.
#include <catch2/catch.hpp>
#include <cmath>

#include "drivers/phone_formats.h"

using namespace gyrod;

namespace {
LineVerdict parse(PhoneFormat f, std::string_view line, PhoneSample& s, PhoneLineOptions o = {}) {
    return parse_phone_line(f, line, o, s);
}
}  // namespace

TEST_CASE("hyperimu lines: Unix ms then triples in the configured order, info and header lines skipped", "[phone]") {
    PhoneSample s;
    CHECK(parse(PhoneFormat::HyperImu, "@ HyperIMU - sensors: gyroscope", s) == LineVerdict::Skip);
    CHECK(parse(PhoneFormat::HyperImu, "timestamp,gyro_x,gyro_y,gyro_z", s) == LineVerdict::Skip);
    REQUIRE(parse(PhoneFormat::HyperImu, "1700000000005,0.001,-0.002,0.003\r", s) == LineVerdict::Sample);
    CHECK(s.phone_time_s == Approx(1700000000.005));
    CHECK(s.gyro_rad_s.isApprox(Vec3(0.001, -0.002, 0.003)));
    PhoneLineOptions two;
    two.hyperimu_sensors = 2;
    two.hyperimu_gyro_index = 1;
    two.hyperimu_accel_index = 0;
    REQUIRE(parse(PhoneFormat::HyperImu, "1700000000010,0.1,0.2,9.8,0.01,0.02,0.03", s, two) == LineVerdict::Sample);
    CHECK(s.gyro_rad_s.isApprox(Vec3(0.01, 0.02, 0.03)));
    CHECK(s.has_accel);
    CHECK(s.accel_m_s2.z() == Approx(9.8));
    PhoneLineOptions no_ts;
    no_ts.hyperimu_timestamp = false;
    REQUIRE(parse(PhoneFormat::HyperImu, "0.1,0.2,0.3", s, no_ts) == LineVerdict::Sample);
    CHECK_FALSE(s.has_time);
    CHECK(parse(PhoneFormat::HyperImu, "1700000000005,0.001,-0.002", s) == LineVerdict::FieldCount);
    CHECK(parse(PhoneFormat::HyperImu, "1700000000005,0.001,x,0.003", s) == LineVerdict::BadNumber);
    CHECK(parse(PhoneFormat::HyperImu, "1700000000005,0.001,nan,0.003", s) == LineVerdict::NonFinite);
    CHECK(parse(PhoneFormat::HyperImu, "1700000000005,0.001,inf,0.003", s) == LineVerdict::NonFinite);
    CHECK(parse(PhoneFormat::HyperImu, "1700000000005,40,0,0", s) == LineVerdict::Absurd);
}

TEST_CASE("sensorstream datagrams are parsed by sensor id, not position", "[phone]") {
    PhoneSample s;
    REQUIRE(parse(PhoneFormat::SensorStream,
                  "86523.41236, 3, 0.059,0.098,9.826, 4, -0.001,0.002,0.000, 5, 12.1,-3.0,40.2",
                  s) == LineVerdict::Sample);
    CHECK(s.phone_time_s == Approx(86523.41236));
    CHECK(s.gyro_rad_s.isApprox(Vec3(-0.001, 0.002, 0.0)));
    CHECK(s.has_accel);
    CHECK(s.accel_m_s2.z() == Approx(9.826));
    // Gyro first, then an unknown sensor with four values: still fine.
    REQUIRE(parse(PhoneFormat::SensorStream, "10.5, 4, 0.1,0.2,0.3, 81, 1.0,2.0,3.0,4.0", s) == LineVerdict::Sample);
    CHECK(s.gyro_rad_s.x() == Approx(0.1));
    // No gyro group in this event: not an error.
    CHECK(parse(PhoneFormat::SensorStream, "10.6, 3, 0.1,0.2,9.8, 5, 1,2,3", s) == LineVerdict::Skip);
    CHECK(parse(PhoneFormat::SensorStream, "10.7, 4, 0.1,0.2", s) == LineVerdict::FieldCount);
    CHECK(parse(PhoneFormat::SensorStream, "10.7, 4, 0.1,zz,0.3", s) == LineVerdict::BadNumber);
    CHECK(parse(PhoneFormat::SensorStream, "abc, 4, 0.1,0.2,0.3", s) == LineVerdict::BadNumber);
}

TEST_CASE("phyphox lines in each separator and decimal variant", "[phone]") {
    PhoneSample s;
    CHECK(parse(PhoneFormat::Phyphox,
                "\"Time (s)\",\"Gyroscope x (rad/s)\",\"Gyroscope y (rad/s)\",\"Gyroscope z (rad/s)\"",
                s) == LineVerdict::Skip);
    for (const char* line :
         {"1.250,0.01,-0.02,0.03", "1.250\t0.01\t-0.02\t0.03", "1,250;0,01;-0,02;0,03", "1,250\t0,01\t-0,02\t0,03",
          "1.250;0.01;-0.02;0.03", "\"1.250\",\"0.01\",\"-0.02\",\"0.03\""}) {
        INFO(line);
        REQUIRE(parse(PhoneFormat::Phyphox, line, s) == LineVerdict::Sample);
        CHECK(s.phone_time_s == Approx(1.25));
        CHECK(s.gyro_rad_s.isApprox(Vec3(0.01, -0.02, 0.03)));
    }
    CHECK(parse(PhoneFormat::Phyphox, "1.25,0.01,-0.02", s) == LineVerdict::FieldCount);
}

TEST_CASE("csv lines with units and time scales", "[phone]") {
    PhoneSample s;
    PhoneLineOptions deg_ms;
    deg_ms.gyro_unit_rad = M_PI / 180;
    deg_ms.time_unit_s = 1e-3;
    REQUIRE(parse(PhoneFormat::Csv, "1500,90,0,-180", s, deg_ms) == LineVerdict::Sample);
    CHECK(s.phone_time_s == Approx(1.5));
    CHECK(s.gyro_rad_s.x() == Approx(M_PI / 2));
    REQUIRE(parse(PhoneFormat::Csv, "0.5,0.1,0.2,0.3,0,0,9.81", s) == LineVerdict::Sample);
    CHECK(s.has_accel);
    CHECK(parse(PhoneFormat::Csv, "# comment", s) == LineVerdict::Skip);
    CHECK(parse(PhoneFormat::Csv, "", s) == LineVerdict::Skip);
    CHECK(parse(PhoneFormat::Csv, "0.5,0.1,0.2,0.3,0", s) == LineVerdict::FieldCount);
    CHECK(parse(PhoneFormat::Csv, std::string("0.5,0.1,\x01\xff,0.3"), s) == LineVerdict::Binary);
    CHECK(parse(PhoneFormat::Csv, std::string(100, ','), s) == LineVerdict::FieldCount);
}

TEST_CASE("the format is detected from the first lines", "[phone]") {
    CHECK(detect_phone_format("@ HyperIMU") == PhoneFormat::HyperImu);
    CHECK(detect_phone_format("1700000000005,0.001,-0.002,0.003") == PhoneFormat::HyperImu);
    CHECK(detect_phone_format("86523.41236, 3, 0.059,0.098,9.826, 4, -0.001,0.002,0.000") == PhoneFormat::SensorStream);
    CHECK(detect_phone_format("\"Time (s)\";\"Gyroscope x (rad/s)\"") == PhoneFormat::Phyphox);
    CHECK(detect_phone_format("1,25;0,01;0,02;0,03") == PhoneFormat::Phyphox);
    CHECK(detect_phone_format("0.005,0.01,0.02,0.03") == PhoneFormat::Csv);
    CHECK(detect_phone_format("timestamp,gyro_x,gyro_y,gyro_z") == PhoneFormat::Auto);  // a header alone cannot tell
    CHECK(detect_phone_format("") == PhoneFormat::Auto);
    CHECK(phone_format_from_string("sensorstream").ok());
    CHECK_FALSE(phone_format_from_string("morse").ok());
}
