// Text and numbers from outside: URI items, config lines, phone lines, CSV
// fields, sysfs attributes. One set of rules for all of them: a number is the
// whole field, a leading '+' is allowed, "nan"/"inf"/"infinity" (any case,
// signed) and values beyond double's range are non-finite, anything else that
// is not a number is bad. No allocation, no exceptions, no locale.
#pragma once
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace gyrod {

// `s` without the characters of `chars` at either end.
std::string_view trim(std::string_view s, std::string_view chars = " \t\r\n");

enum class NumberVerdict { Ok, Bad, NonFinite };

// A whole field as a double; decimal_comma reads "1,5" as 1.5. `out` is set only when Ok.
NumberVerdict parse_number(std::string_view s, double& out, bool decimal_comma = false);
// parse_number() after trimming blanks; true only for a finite number.
bool parse_double(std::string_view s, double& out);
// A whole field as an integer (optional sign, decimal digits only).
bool parse_int(std::string_view s, long long& out);
bool parse_uint(std::string_view s, unsigned& out);

// Splits `line` at `sep` into at most `max_fields` trimmed fields (trimming `blanks`).
// Returns the number of fields, or max_fields + 1 when there are more.
size_t split_fields(std::string_view line, char sep, std::string_view* fields, size_t max_fields,
                    std::string_view blanks = " \t\r");

// Every piece of `s` between separators, untrimmed (for startup parsers; allocates).
std::vector<std::string_view> split(std::string_view s, char sep);

// A byte below 0x20 (other than those in `allowed`) or DEL.
bool has_control_characters(std::string_view s, std::string_view allowed = "\t");
// Every byte below 0x80.
bool is_ascii(std::string_view s);
// True when `s` is well-formed UTF-8 (no overlongs, surrogates or values past U+10FFFF).
bool is_valid_utf8(std::string_view s);
// `s` with every ill-formed UTF-8 sequence replaced by U+FFFD: text from
// outside (a config line, a file name, a device label) becomes text that any
// JSON encoder, journald and a terminal take. Allocates.
std::string valid_utf8(std::string_view s);

}  // namespace gyrod
