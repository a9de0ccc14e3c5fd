#include "drivers/source_uri.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>

namespace gyrod {

namespace {
std::string range_text(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%g", v);
    return buf;
}
}  // namespace

Result<SourceUri> SourceUri::parse(std::string_view text) {
    SourceUri u;
    u.text_ = std::string(text);
    const size_t colon = text.find(':');
    if (colon == std::string_view::npos || colon == 0) return u.error("expected scheme:..., e.g. sim: or file:run.csv");
    u.scheme_ = std::string(text.substr(0, colon));
    std::string_view rest = text.substr(colon + 1);
    bool first = true;
    while (true) {
        const size_t comma = rest.find(',');
        const std::string_view item = rest.substr(0, comma);
        const size_t eq = item.find('=');
        if (eq != std::string_view::npos) {
            if (eq == 0) return u.error("empty key in '" + std::string(item) + "'");
            std::string key(item.substr(0, eq));
            if (u.find(key)) return u.error("key '" + key + "' given twice");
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

Error SourceUri::error(const std::string& what) const { return make_error(EINVAL, "source '" + text_ + "': " + what); }

void SourceUri::fail(const std::string& what) {
    if (!first_error_) first_error_ = error(what);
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
    if (!parse_double(*v, d)) return error(std::string(key) + "='" + *v + "' is not a number");
    if (d < min || d > max)
        return error(std::string(key) + "=" + *v + " is outside " + range_text(min) + ".." + range_text(max));
    return d;
}

Result<long long> SourceUri::get_int(std::string_view key, long long fallback, long long min, long long max) {
    known_.emplace_back(key);
    const std::string* v = find(key);
    if (!v) return fallback;
    long long i = 0;
    if (!parse_int(*v, i)) return error(std::string(key) + "='" + *v + "' is not an integer");
    if (i < min || i > max)
        return error(std::string(key) + "=" + *v + " is outside " + std::to_string(min) + ".." + std::to_string(max));
    return i;
}

void SourceUri::take(std::string_view key, std::string& out) { out = *get_string(key, out); }

void SourceUri::take(std::string_view key, double& out, double min, double max) {
    auto r = get_double(key, out, min, max);
    if (r.ok())
        out = *r;
    else if (!first_error_)
        first_error_ = r.error();
}

void SourceUri::take(std::string_view key, long long& out, long long min, long long max) {
    auto r = get_int(key, out, min, max);
    if (r.ok())
        out = *r;
    else if (!first_error_)
        first_error_ = r.error();
}

void SourceUri::take(std::string_view key, int& out, int min, int max) {
    long long v = out;
    take(key, v, min, max);
    out = int(v);
}

void SourceUri::take(std::string_view key, uint64_t& out, uint64_t max) {
    long long v = (long long)std::min<uint64_t>(out, uint64_t(INT64_MAX));
    take(key, v, 0, (long long)std::min<uint64_t>(max, uint64_t(INT64_MAX)));
    out = uint64_t(v);
}

void SourceUri::take(std::string_view key, bool& out) {
    long long v = out ? 1 : 0;
    take(key, v, 0, 1);
    out = v != 0;
}

void SourceUri::take_choice(std::string_view key, std::string& out, std::initializer_list<std::string_view> choices) {
    std::string v = out;
    take(key, v);
    if (std::find(choices.begin(), choices.end(), v) != choices.end()) {
        out = v;
        return;
    }
    std::string list;
    for (std::string_view c : choices) list += (list.empty() ? "" : ", ") + std::string(c);
    fail(std::string(key) + "='" + v + "' (want " + list + ")");
}

Status SourceUri::finish(size_t positional_allowed) const {
    if (first_error_) return *first_error_;
    for (const auto& [k, v] : options_) {
        if (std::find(known_.begin(), known_.end(), k) != known_.end()) continue;
        std::string known;
        for (const auto& kk : known_) known += (known.empty() ? "" : ", ") + kk;
        return error("unknown key '" + k + "' for " + scheme_ + ": (known: " + known + ")");
    }
    if (positional_.size() > positional_allowed) return error("unexpected '" + positional_[positional_allowed] + "'");
    return Ok{};
}

}  // namespace gyrod
