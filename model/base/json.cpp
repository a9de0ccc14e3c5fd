#include "model/base/json.h"

#include <algorithm>
#include <cerrno>
#include <vector>

namespace gyrod {

using nlohmann::json;

std::string json_text(const json& j, int indent) {
    return j.dump(indent, ' ', /*ensure_ascii=*/false, json::error_handler_t::replace);
}

std::string json_quote(std::string_view s) { return json_text(json(std::string(s))); }

Result<json> parse_json_strict(std::string_view text) {
    // The keys of each open object, innermost last.
    std::vector<std::vector<std::string>> open;
    std::string duplicate, where;
    const json::parser_callback_t on_event = [&](int, json::parse_event_t event, json& parsed) {
        if (!duplicate.empty()) return true;
        if (event == json::parse_event_t::object_start) {
            open.emplace_back();
        } else if (event == json::parse_event_t::object_end) {
            if (!open.empty()) open.pop_back();
        } else if (event == json::parse_event_t::key && !open.empty()) {
            const std::string& key = parsed.get_ref<const std::string&>();
            auto& keys = open.back();
            if (std::find(keys.begin(), keys.end(), key) != keys.end()) {
                duplicate = key;
                if (open.size() > 1) where = " (in a nested object)";
            }
            keys.push_back(key);
        }
        return true;
    };
    json j = json::parse(text.begin(), text.end(), on_event, /*allow_exceptions=*/false);
    if (j.is_discarded()) return make_error(EINVAL, "malformed JSON");
    if (!duplicate.empty()) return make_error(EINVAL, json_quote(duplicate) + " is given twice" + where);
    return j;
}

}  // namespace gyrod
