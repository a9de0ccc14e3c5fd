// The one set of rules for text and numbers from outside.
#include <catch2/catch.hpp>
#include <string_view>

#include "model/base/text.h"

using namespace gyrod;

TEST_CASE("numbers: the whole field, a leading '+', non-finite and out-of-range told apart from garbage", "[text]") {
    double v = 0;
    CHECK(parse_number("1.5", v) == NumberVerdict::Ok);
    CHECK(v == 1.5);
    CHECK(parse_number("+2e-3", v) == NumberVerdict::Ok);
    CHECK(v == 2e-3);
    CHECK(parse_number("-7", v) == NumberVerdict::Ok);
    CHECK(v == -7);
    for (const char* s : {"nan", "NaN", "-nan", "inf", "-Inf", "Infinity", "+infinity", "1e400", "-1e999"}) {
        INFO(s);
        CHECK(parse_number(s, v) == NumberVerdict::NonFinite);
    }
    for (const char* s : {"", "+", "-", "1.5x", " 1", "1 ", "0x10", "1,5", "abc", "1e"}) {
        INFO("'" << s << "'");
        CHECK(parse_number(s, v) == NumberVerdict::Bad);
    }
    CHECK(parse_number("1,5", v, /*decimal_comma=*/true) == NumberVerdict::Ok);
    CHECK(v == 1.5);
    CHECK(parse_number(std::string(100, '1'), v) == NumberVerdict::Bad);  // longer than any number
    v = 42;
    CHECK(parse_number("nan", v) == NumberVerdict::NonFinite);
    CHECK(v == 42);  // untouched unless Ok
}

TEST_CASE("parse_double trims blanks and wants a finite number, integers are whole", "[text]") {
    double d = 0;
    CHECK(parse_double(" 3.25\t", d));
    CHECK(d == 3.25);
    CHECK_FALSE(parse_double("inf", d));
    CHECK_FALSE(parse_double("", d));
    long long i = 0;
    CHECK(parse_int("+42", i));
    CHECK(i == 42);
    CHECK(parse_int("-3", i));
    CHECK(i == -3);
    CHECK_FALSE(parse_int("4.0", i));
    CHECK_FALSE(parse_int("99999999999999999999", i));
    unsigned u = 0;
    CHECK(parse_uint("17", u));
    CHECK(u == 17);
    CHECK_FALSE(parse_uint("-1", u));
    CHECK_FALSE(parse_uint("+1", u));
}

TEST_CASE("trim, split and control characters", "[text]") {
    CHECK(trim("  a b \r\n") == "a b");
    CHECK(trim("\"x\"", "\"") == "x");
    CHECK(trim("   ").empty());
    std::string_view f[3];
    CHECK(split_fields("a, b ,c", ',', f, 3) == 3);
    CHECK(f[1] == "b");
    CHECK(split_fields("a,b,c,d", ',', f, 3) == 4);  // more than fit: max + 1
    CHECK(split_fields("", ',', f, 3) == 1);
    CHECK(split("x+y++z", '+').size() == 4);
    CHECK(has_control_characters(std::string_view("a\x01", 2)));
    CHECK_FALSE(has_control_characters("a\tb"));
    CHECK(has_control_characters("a\rb"));
    CHECK_FALSE(has_control_characters("a\rb", "\t\r"));
    CHECK(has_control_characters("\x7f"));
    CHECK(is_ascii("plain"));
    CHECK_FALSE(is_ascii("\xc3\xa9"));
}

TEST_CASE("text that is not UTF-8 becomes UTF-8 with U+FFFD for each bad byte", "[text]") {
    CHECK(is_valid_utf8("plain ascii"));
    CHECK(is_valid_utf8("\xc3\xa9t\xc3\xa9"));
    CHECK(is_valid_utf8("\xf0\x9f\x98\x80"));
    CHECK_FALSE(is_valid_utf8("\xe9t\xe9"));         // Latin-1
    CHECK_FALSE(is_valid_utf8("\xc0\xaf"));          // overlong
    CHECK_FALSE(is_valid_utf8("\xed\xa0\x80"));      // a surrogate
    CHECK_FALSE(is_valid_utf8("\xf4\x90\x80\x80"));  // past U+10FFFF
    CHECK_FALSE(is_valid_utf8("\xe2\x82"));          // cut short
    CHECK(valid_utf8("\xe9t\xe9") == "\xef\xbf\xbdt\xef\xbf\xbd");
    CHECK(valid_utf8("\xc3\xa9") == "\xc3\xa9");
    CHECK(valid_utf8("a\xe2\x82") == "a\xef\xbf\xbd\xef\xbf\xbd");
    CHECK(is_valid_utf8(valid_utf8("\xff\xfe\x80\xc3")));
}
