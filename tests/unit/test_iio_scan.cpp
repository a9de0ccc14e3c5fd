// The IIO scan-type parser, layout and element decoder, over every form the
// kernel prints (iio_show_fixed_type), and the mount-matrix parser.
#include <catch2/catch.hpp>
#include <cstring>

#include "drivers/iio_scan.h"
#include "model/base/rng.h"

using namespace gyrod;

TEST_CASE("every scan type the kernel can print parses and formats back identically", "[iio][scan]") {
    int n = 0;
    for (const char* endian : {"le", "be"})
        for (const char sign : {'s', 'u'})
            for (unsigned storage : {8u, 16u, 32u, 64u})
                for (unsigned bits = 1; bits <= storage; ++bits)
                    for (unsigned shift = 0; bits + shift <= storage; shift += (storage > 16 ? 7 : 1))
                        for (unsigned repeat : {1u, 2u, 4u}) {
                            char text[64];
                            if (repeat > 1)
                                std::snprintf(text, sizeof text, "%s:%c%u/%uX%u>>%u", endian, sign, bits, storage,
                                              repeat, shift);
                            else
                                std::snprintf(text, sizeof text, "%s:%c%u/%u>>%u", endian, sign, bits, storage, shift);
                            auto t = parse_scan_type(text);
                            INFO(text);
                            REQUIRE(t.ok());
                            CHECK(t->big_endian == (endian[0] == 'b'));
                            CHECK(t->is_signed == (sign == 's'));
                            CHECK(t->bits == bits);
                            CHECK(t->storage_bits == storage);
                            CHECK(t->shift == shift);
                            CHECK(t->repeat == repeat);
                            CHECK(format_scan_type(*t) == text);
                            // sysfs reads end in a newline
                            CHECK(parse_scan_type(std::string(text) + "\n").ok());
                            ++n;
                        }
    CHECK(n > 3000);
}

TEST_CASE("malformed scan types are rejected with a message naming the text", "[iio][scan]") {
    for (const char* bad : {"",
                            "le",
                            "le:",
                            "xe:s16/16>>0",
                            "LE:s16/16>>0",
                            "le:x16/16>>0",
                            "le:S16/16>>0",
                            "le:s16/16",
                            "le:s16>>0",
                            "le:s/16>>0",
                            "le:s17/16>>0",
                            "le:s16/24>>0",
                            "le:s0/16>>0",
                            "le:s16/16>>1",
                            "le:s12/16>>5",
                            "le:s16/16X0>>0",
                            "le:s16/16X>>0",
                            "le:s16/16>>0junk",
                            "le:s-1/16>>0",
                            " le:s16/16>>0",
                            "le:s16/16>>-1",
                            "le:s16/16>0",
                            "le:s99999999999/16>>0",
                            "le:s16/16X2000>>0"}) {
        INFO("'" << bad << "'");
        auto t = parse_scan_type(bad);
        REQUIRE_FALSE(t.ok());
        CHECK(t.error().message.find("scan type '" + std::string(bad) + "'") != std::string::npos);
    }
}

TEST_CASE("elements decode with endianness, sign, shift, mask and repeat", "[iio][scan]") {
    auto T = [](const char* s) { return *parse_scan_type(s); };
    const uint8_t le_max[] = {0xff, 0x7f};
    CHECK(decode_scan_element(le_max, T("le:s16/16>>0")) == 32767);
    const uint8_t be_min[] = {0x80, 0x00};
    CHECK(decode_scan_element(be_min, T("be:s16/16>>0")) == -32768);
    CHECK(decode_scan_element(be_min, T("be:u16/16>>0")) == 32768);
    // 12 significant bits in the top of 16: 0xfff0 >> 4 = 0xfff = -1 signed, 4095 unsigned
    const uint8_t top12[] = {0xf0, 0xff};
    CHECK(decode_scan_element(top12, T("le:s12/16>>4")) == -1);
    CHECK(decode_scan_element(top12, T("le:u12/16>>4")) == 4095);
    // Bits outside the field are ignored (status bits in the low nibble).
    const uint8_t noisy[] = {0x1f, 0x80};  // 0x801f >> 4 = 0x801 -> 12-bit signed -2047
    CHECK(decode_scan_element(noisy, T("le:s12/16>>4")) == -2047);
    const uint8_t s24[] = {0x00, 0xff, 0xff, 0xff};  // be, 24 valid bits in the low part of 32
    CHECK(decode_scan_element(s24, T("be:s24/32>>0")) == -1);
    const uint8_t ts[] = {0x01, 0, 0, 0, 0, 0, 0, 0x80};
    CHECK(decode_scan_element(ts, T("le:s64/64>>0")) == int64_t(0x8000000000000001ull));
    const uint8_t rep[] = {0x01, 0x00, 0x02, 0x00, 0xff, 0xff};
    CHECK(decode_scan_element(rep, T("le:s16/16X3>>0"), 0) == 1);
    CHECK(decode_scan_element(rep, T("le:s16/16X3>>0"), 1) == 2);
    CHECK(decode_scan_element(rep, T("le:s16/16X3>>0"), 2) == -1);
    ChannelConversion c{T("le:s16/16X3>>0"), 0, 0.5, 1.0};
    CHECK(convert_channel(rep, c) == Approx(((1 + 2 - 1) / 3.0 + 1.0) * 0.5));
}

TEST_CASE("encode and decode are inverse over every type, clamping out-of-range values", "[iio][scan]") {
    Rng rng(5);
    for (const char* endian : {"le", "be"})
        for (const char sign : {'s', 'u'})
            for (unsigned storage : {8u, 16u, 32u, 64u})
                for (unsigned bits : {1u, 3u, 8u, 12u, 16u, 24u, 32u, 63u, 64u})
                    for (unsigned shift : {0u, 1u, 4u}) {
                        if (bits + shift > storage) continue;
                        char text[48];
                        std::snprintf(text, sizeof text, "%s:%c%u/%uX2>>%u", endian, sign, bits, storage, shift);
                        const ScanType t = *parse_scan_type(text);
                        INFO(text);
                        uint8_t buf[16];
                        for (int i = 0; i < 50; ++i) {
                            const double u = rng.uniform();
                            const int64_t lo = scan_type_min(t), hi = scan_type_max(t);
                            const int64_t v = i == 0   ? lo
                                              : i == 1 ? hi
                                                       : int64_t(double(lo) + u * (double(hi) - double(lo)));
                            std::memset(buf, 0xa5, sizeof buf);
                            encode_scan_element(buf, t, v, 1);
                            CHECK(decode_scan_element(buf, t, 1) == std::clamp(v, lo, hi));
                            CHECK(buf[0] == 0xa5);  // element 0 untouched
                        }
                        std::memset(buf, 0, sizeof buf);
                        if (bits < 63) {
                            encode_scan_element(buf, t, scan_type_max(t) + 5);
                            CHECK(decode_scan_element(buf, t) == scan_type_max(t));
                        }
                    }
}

TEST_CASE("scan layout aligns each channel to its own size and pads the scan to the largest", "[iio][scan]") {
    auto T = [](const char* s) { return *parse_scan_type(s); };
    {  // bmi160: accel x y z, anglvel x y z, timestamp
        std::vector<ScanType> v(6, T("le:s16/16>>0"));
        v.push_back(T("le:s64/64>>0"));
        const ScanLayout l = compute_scan_layout(v);
        CHECK(l.offsets == std::vector<size_t>{0, 2, 4, 6, 8, 10, 16});
        CHECK(l.scan_bytes == 24);
    }
    {  // gyro only with timestamp
        std::vector<ScanType> v(3, T("be:s16/16>>0"));
        v.push_back(T("le:s64/64>>0"));
        const ScanLayout l = compute_scan_layout(v);
        CHECK(l.offsets == std::vector<size_t>{0, 2, 4, 8});
        CHECK(l.scan_bytes == 16);
    }
    {  // repeat: each channel is 4 bytes long and aligned to 4
        std::vector<ScanType> v = {T("le:s16/16X2>>0"), T("le:s16/16X2>>0"), T("le:s16/16X2>>0"), T("le:s64/64>>0")};
        const ScanLayout l = compute_scan_layout(v);
        CHECK(l.offsets == std::vector<size_t>{0, 4, 8, 16});
        CHECK(l.scan_bytes == 24);
    }
    {  // u8 then s32, no timestamp: padded to 4
        std::vector<ScanType> v = {T("le:u8/8>>0"), T("le:s32/32>>0"), T("le:u8/8>>0")};
        const ScanLayout l = compute_scan_layout(v);
        CHECK(l.offsets == std::vector<size_t>{0, 4, 8});
        CHECK(l.scan_bytes == 12);
    }
}

TEST_CASE("mount matrices parse in the kernel's format and malformed ones are rejected", "[iio][mount]") {
    auto m = parse_mount_matrix("0, 1, 0; -1, 0, 0; 0, 0, 1\n");
    REQUIRE(m.ok());
    CHECK((*m)(0, 1) == 1);
    CHECK((*m)(1, 0) == -1);
    CHECK((*m)(2, 2) == 1);
    auto back = parse_mount_matrix(format_mount_matrix(*m));
    REQUIRE(back.ok());
    CHECK(back->isApprox(*m));
    const double c = std::cos(0.3), s = std::sin(0.3);
    char text[128];
    std::snprintf(text, sizeof text, "%.9f, %.9f, 0; %.9f, %.9f, 0; 0, 0, 1", c, -s, s, c);
    CHECK(parse_mount_matrix(text).ok());
    for (const char* bad :
         {"", "1, 0, 0; 0, 1, 0", "1, 0, 0; 0, 1, 0; 0, 0", "1, 0, 0; 0, 1, 0; 0, 0, 1; 0, 0, 0", "1 0 0; 0 1 0; 0 0 1",
          "1, 0, 0; 0, x, 0; 0, 0, 1", "2, 0, 0; 0, 1, 0; 0, 0, 1", "1, 1, 0; 0, 1, 0; 0, 0, 1",
          "nan, 0, 0; 0, 1, 0; 0, 0, 1", "1, 0, 0, 0; 0, 1, 0; 0, 0, 1"}) {
        INFO("'" << bad << "'");
        auto r = parse_mount_matrix(bad);
        REQUIRE_FALSE(r.ok());
        CHECK(r.error().message.find("mount matrix") != std::string::npos);
    }
}

TEST_CASE("rate= is rounded to what sampling_frequency_available offers, as the driver would", "[unit][iio]") {
    auto near = [](const char* text, double want) {
        auto r = nearest_available_rate(text, want);
        INFO("'" << text << "' for " << want << ": " << (r.ok() ? "" : r.error().message));
        REQUIRE(r.ok());
        return *r;
    };
    CHECK(near("25 50 100 200 400 800 1600 3200", 500) == 400);
    CHECK(near("25 50 100 200 400 800 1600 3200", 700) == 800);
    CHECK(near("25 50 100 200 400 800 1600 3200", 5) == 25);
    CHECK(near("25 50 100 200 400 800 1600 3200", 1e5) == 3200);
    CHECK(near("12.5 26 52 104 208 416 833 1666\n", 100) == 104);  // st_lsm6dsx prints decimals
    CHECK(near("200", 250) == 200);
    CHECK(near("[10 10 400]", 123) == 120);  // a range: [min step max]
    CHECK(near("[10 10 400]", 126) == 130);
    CHECK(near("[10 10 400]", 1) == 10);
    CHECK(near("[10 10 400]", 9000) == 400);
    CHECK(near("[12.5 12.5 100]\n", 40) == 37.5);
    for (const char* bad :
         {"", "  \n", "fast", "100 Hz", "[10 10]", "[400 10 10]", "0 100", "-5 10", "nan", "[10 0 400]", "100,200x"}) {
        INFO("'" << bad << "'");
        auto r = nearest_available_rate(bad, 100);
        REQUIRE_FALSE(r.ok());
        CHECK(r.error().message.find("cannot parse") != std::string::npos);
    }
}
