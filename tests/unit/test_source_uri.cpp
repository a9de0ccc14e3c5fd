// Source URIs: how they split, and errors that name the offending part.
#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>

#include "drivers/phone_source.h"
#include "drivers/sim_source.h"
#include "drivers/source.h"
#include "drivers/source_uri.h"
#include "support/test_support.h"

using namespace gyrod;

TEST_CASE("source URI splits scheme, path, positionals and options", "[uri]") {
    auto u = SourceUri::parse("serial:/dev/ttyACM0,115200,format=hyperimu");
    REQUIRE(u.ok());
    CHECK(u->scheme() == "serial");
    CHECK(u->path() == "/dev/ttyACM0");
    REQUIRE(u->positional().size() == 1);
    CHECK(u->positional()[0] == "115200");
    CHECK(u->has("format"));
    auto s = SourceUri::parse("sim:seed=7,rate=400");
    REQUIRE(s.ok());
    CHECK(s->path().empty());
    CHECK(*s->get_double("rate", 200, 10, 8000) == 400.0);
}

TEST_CASE("source URI errors name the offending part", "[uri]") {
    auto bad_scheme = make_source("nope:foo");
    REQUIRE_FALSE(bad_scheme.ok());
    CHECK(bad_scheme.error().message.find("unknown scheme 'nope:'") != std::string::npos);

    auto bad_key = make_source("sim:seed=3,colour=red");
    REQUIRE_FALSE(bad_key.ok());
    CHECK(bad_key.error().message.find("unknown key 'colour'") != std::string::npos);
    CHECK(bad_key.error().message.find("seed") != std::string::npos);  // lists the known keys

    auto bad_num = make_source("sim:rate=fast");
    REQUIRE_FALSE(bad_num.ok());
    CHECK(bad_num.error().message.find("rate='fast'") != std::string::npos);

    auto out_of_range = make_source("sim:rate=9000");
    REQUIRE_FALSE(out_of_range.ok());
    CHECK(out_of_range.error().message.find("outside") != std::string::npos);

    auto dup = SourceUri::parse("sim:seed=1,seed=2");
    REQUIRE_FALSE(dup.ok());
    CHECK(dup.error().message.find("twice") != std::string::npos);

    CHECK_FALSE(SourceUri::parse("no-colon").ok());
    CHECK_FALSE(make_source("sim:scenario=dance").ok());
    CHECK_FALSE(make_source("file:").ok());
}

TEST_CASE("sim URIs name stable device ids", "[uri]") {
    auto a = make_source("sim:seed=7,boot=1");
    auto b = make_source("sim:seed=7,boot=2");
    auto c = make_source("sim:seed=8");
    REQUIRE((a.ok() && b.ok() && c.ok()));
    CHECK((*a)->device_id() == (*b)->device_id());  // same device, other boot
    CHECK((*a)->device_id() != (*c)->device_id());
}

TEST_CASE("sim scenario scripts parse and reject nonsense", "[uri][sim]") {
    auto sc = parse_scenario("still:3+rotate:2:0.5:z+tap:0.05:3:x+vib:2:0.2:15:y+slow:5:0.002:z");
    REQUIRE(sc.ok());
    CHECK(sc->segments.size() == 5);
    CHECK(sc->total_s() == Approx(12.05));
    CHECK_FALSE(parse_scenario("still:-1").ok());
    CHECK_FALSE(parse_scenario("rotate:2:0.5").ok());
    CHECK_FALSE(parse_scenario("rotate:2:0.5:w").ok());
    CHECK_FALSE(parse_scenario("vib:2:0.2:0:x").ok());
    CHECK(parse_scenario("mixed").ok());
}

TEST_CASE("a serial phone is named by its udev by-id link, else its by-path link, not by its tty number",
          "[uri][phone]") {
    test::TempDir dir;
    const std::string tty = dir / "ttyACM3", other = dir / "ttyACM4";
    std::ofstream(tty) << "";
    std::ofstream(other) << "";
    std::filesystem::create_directories(dir / "by-id");
    std::filesystem::create_directories(dir / "by-path");
    std::filesystem::create_symlink(other, dir / "by-id/usb-Other_Phone_99-if00");
    std::filesystem::create_symlink(tty, dir / "by-path/pci-0000:00:14.0-usb-0:2:1.0");
    const std::vector<std::string> dirs = {dir / "by-id", dir / "by-path"};
    CHECK(serial_device_id(tty, dirs) == "phone-serial-path-pci-0000:00:14.0-usb-0:2:1.0");
    std::filesystem::create_symlink(tty, dir / "by-id/usb-Google_Pixel_7_1A2B3C-if00");
    CHECK(serial_device_id(tty, dirs) == "phone-serial-usb-Google_Pixel_7_1A2B3C-if00");
    // The link itself given as the path resolves to the same tty.
    CHECK(serial_device_id(dir / "by-id/usb-Google_Pixel_7_1A2B3C-if00", dirs) ==
          "phone-serial-usb-Google_Pixel_7_1A2B3C-if00");
    CHECK(serial_device_id(dir / "ttyUSB9", dirs).empty());
    CHECK(serial_device_id(other, {dir / "none"}).empty());
}

TEST_CASE("mount= turns every source type into the body frame", "[uri][mount]") {
    // 90 degrees about z: sensor x is body y, sensor y is body -x.
    const std::string rot = ",mount=0:-1:0;1:0:0;0:0:1";
    auto plain = make_source("sim:seed=5,speed=0");
    auto turned = make_source("sim:seed=5,speed=0" + rot);
    REQUIRE((plain.ok() && turned.ok()));
    CHECK((*turned)->device_id() == (*plain)->device_id());
    REQUIRE((*plain)->open().ok());
    REQUIRE((*turned)->open().ok());
    std::vector<Sample> a(16), b(16);
    auto na = (*plain)->read(a);
    auto nb = (*turned)->read(b);
    REQUIRE((na.ok() && nb.ok()));
    REQUIRE(*na == *nb);
    REQUIRE(*na > 0);
    for (size_t i = 0; i < *na; ++i) {
        CHECK(b[i].gyro_rad_s.x() == Approx(-a[i].gyro_rad_s.y()));
        CHECK(b[i].gyro_rad_s.y() == Approx(a[i].gyro_rad_s.x()));
        CHECK(b[i].gyro_rad_s.z() == Approx(a[i].gyro_rad_s.z()));
        CHECK(b[i].accel_m_s2.x() == Approx(-a[i].accel_m_s2.y()));
    }
    // Every scheme takes it; a matrix that is not a rotation is refused, naming mount=.
    CHECK(make_source("file:/nonexistent.csv" + rot).ok());
    CHECK(make_source("udp:127.0.0.1:5555,format=hyperimu,rate=200" + rot).ok());
    CHECK(make_source("serial:/dev/ttyNONE,format=hyperimu,rate=200" + rot).ok());
    auto skew = make_source("sim:mount=1:0:0;0:2:0;0:0:1");
    REQUIRE_FALSE(skew.ok());
    CHECK(skew.error().message.find("mount=") != std::string::npos);
}
