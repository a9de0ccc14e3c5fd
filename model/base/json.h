// JSON in and out, for everything gyrod reads or sends. Two rules that
// nlohmann's defaults do not give:
//  - out: one encoder for every string gyrod sends. A string that is not
//    valid UTF-8 (a Latin-1 config line, a file name) is written with U+FFFD
//    in place of each bad byte, never an exception.
//  - in: a key given twice is an error at every depth (requests, state and
//    weight files, imports), not "the last one wins".
#pragma once
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

#include "model/base/result.h"

namespace gyrod {

// `j` as text; indent < 0 is compact. Never throws.
std::string json_text(const nlohmann::json& j, int indent = -1);
// `s` as a JSON string literal, quotes included. Never throws.
std::string json_quote(std::string_view s);

// The whole of `text` as JSON. Errors: malformed JSON, or a duplicate key
// (the message names it and the object it is in). Never throws.
Result<nlohmann::json> parse_json_strict(std::string_view text);

}  // namespace gyrod
