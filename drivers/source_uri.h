// Source URIs, shaped like libiio context URIs:  scheme:[path][,positional][,key=value]...
//   sim:seed=7,rate=200        file:run.csv,speed=0        iio:bmi160@ip:10.0.0.2,rate=400
//
// A driver reads its options in one line each; the first bad value is kept
// and finish() returns it, or names a key nobody asked for:
//   uri.take("rate", o.rate_hz, 0, 100000);
//   uri.take("trigger", o.trigger);
//   if (auto st = uri.finish(); !st.ok()) return st.error();
#pragma once
#include <initializer_list>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "model/base/result.h"
#include "model/base/text.h"

namespace gyrod {

class SourceUri {
public:
    static Result<SourceUri> parse(std::string_view text);

    const std::string& text() const { return text_; }
    const std::string& scheme() const { return scheme_; }
    const std::string& path() const { return path_; }                           // first item without '='
    const std::vector<std::string>& positional() const { return positional_; }  // later items without '='

    // One key each; `out` keeps its value (the default) when the key is absent.
    void take(std::string_view key, std::string& out);
    void take(std::string_view key, double& out, double min, double max);
    void take(std::string_view key, int& out, int min, int max);
    void take(std::string_view key, long long& out, long long min, long long max);
    void take(std::string_view key, bool& out);  // 0 or 1
    void take(std::string_view key, uint64_t& out, uint64_t max);
    // A key whose value must be one of `choices`.
    void take_choice(std::string_view key, std::string& out, std::initializer_list<std::string_view> choices);
    // The first error of the take()s, then any key nobody asked for, then more
    // than `positional_allowed` positional items.
    Status finish(size_t positional_allowed = 0) const;
    // An error about this URI: "source 'TEXT': what".
    Error error(const std::string& what) const;
    // Keeps the first error a driver finds in a value it checks itself.
    void fail(const std::string& what);

    // Typed access, for callers that need the result at once.
    Result<std::string> get_string(std::string_view key, std::string_view fallback);
    Result<double> get_double(std::string_view key, double fallback, double min, double max);
    Result<long long> get_int(std::string_view key, long long fallback, long long min, long long max);
    bool has(std::string_view key) const;

private:
    const std::string* find(std::string_view key) const;
    std::string text_, scheme_, path_;
    std::vector<std::string> positional_;
    std::vector<std::pair<std::string, std::string>> options_;
    std::vector<std::string> known_;
    std::optional<Error> first_error_;
};

}  // namespace gyrod
