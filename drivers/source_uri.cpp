#include "drivers/source_uri.h"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>

namespace gyrod {

bool parse_double(std::string_view s, double& out) {
    while (!s.empty() && s.front() == ' ') s.remove_prefix(1);
    while (!s.empty() && s.back() == ' ') s.remove_suffix(1);
    if (!s.empty() && s.front() == '+') s.remove_prefix(1);
    if (s.empty()) return false;
    auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
    return ec == std::errc() && p == s.data() + s.size() && std::isfinite(out);
}

Result<SourceUri> SourceUri::parse(std::string_view text) {
    SourceUri u;
    u.text_ = std::string(text);
    const size_t colon = text.find(':');
    if (colon == std::string_view::npos || colon == 0)
        return make_error(EINVAL, "source '" + u.text_ + "': expected scheme:..., e.g. sim: or file:run.csv");
    u.scheme_ = std::string(text.substr(0, colon));
    std::string_view rest = text.substr(colon + 1);
    bool first = true;
    while (true) {
        const size_t comma = rest.find(',');
        const std::string_view item = rest.substr(0, comma);
        const size_t eq = item.find('=');
        if (eq != std::string_view::npos) {
            if (eq == 0) return make_error(EINVAL, "source '" + u.text_ + "': empty key in '" + std::string(item) + "'");
            std::string key(item.substr(0, eq));
            if (u.find(key)) return make_error(EINVAL, "source '" + u.text_ + "': key '" + key + "' given twice");
            u.options_.emplace_back(std::move(key), std::string(item.substr(eq + 1)));
        } else if (first) {
            u.path_ = std::string(item);
        } else if (!item.empty()) {
            u.positional_.emplace_back(item);
        }
        first = false;
        if (comma == std::string_view::npos) break;
        rest = rest.substr(comma + 1);
    }
    return u;
}

const std::string* SourceUri::find(std::string_view key) const {
    for (const auto& [k, v] : options_)
        if (k == key) return &v;
    return nullptr;
}

bool SourceUri::has(std::string_view key) const { return find(key) != nullptr; }

Result<std::string> SourceUri::get_string(std::string_view key, std::string_view fallback) {
    known_.emplace_back(key);
    const std::string* v = find(key);
    return v ? *v : std::string(fallback);
}

Result<double> SourceUri::get_double(std::string_view key, double fallback, double min, double max) {
    known_.emplace_back(key);
    const std::string* v = find(key);
    if (!v) return fallback;
    double d = 0;
    if (!parse_double(*v, d))
        return make_error(EINVAL, "source '" + text_ + "': " + std::string(key) + "='" + *v + "' is not a number");
    if (d < min || d > max)
        return make_error(EINVAL, "source '" + text_ + "': " + std::string(key) + "=" + *v + " is outside " +
                                      std::to_string(min) + ".." + std::to_string(max));
    return d;
}

Result<long long> SourceUri::get_int(std::string_view key, long long fallback, long long min, long long max) {
    known_.emplace_back(key);
    const std::string* v = find(key);
    if (!v) return fallback;
    long long i = 0;
    auto [p, ec] = std::from_chars(v->data(), v->data() + v->size(), i);
    if (ec != std::errc() || p != v->data() + v->size())
        return make_error(EINVAL, "source '" + text_ + "': " + std::string(key) + "='" + *v + "' is not an integer");
    if (i < min || i > max)
        return make_error(EINVAL, "source '" + text_ + "': " + std::string(key) + "=" + *v + " is outside " +
                                      std::to_string(min) + ".." + std::to_string(max));
    return i;
}

Status SourceUri::finish() const {
    for (const auto& [k, v] : options_) {
        if (std::find(known_.begin(), known_.end(), k) != known_.end()) continue;
        std::string known;
        for (const auto& kk : known_) known += (known.empty() ? "" : ", ") + kk;
        return make_error(EINVAL, "source '" + text_ + "': unknown key '" + k + "' for " + scheme_ +
                                      ": (known: " + known + ")");
    }
    return Ok{};
}

}  // namespace gyrod
