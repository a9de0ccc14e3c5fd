// Source URIs, shaped like libiio context URIs:  scheme:[path][,positional][,key=value]...
//   sim:seed=7,rate=200        file:run.csv,speed=0        iio:bmi160@ip:10.0.0.2,rate=400
#pragma once
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "model/result.h"

namespace gyrod {

class SourceUri {
public:
    static Result<SourceUri> parse(std::string_view text);

    const std::string& text() const { return text_; }
    const std::string& scheme() const { return scheme_; }
    const std::string& path() const { return path_; }              // first item without '='
    const std::vector<std::string>& positional() const { return positional_; }  // later items without '='

    // Typed option access. Each records the key as known; finish() then
    // rejects any key nobody asked for, naming it and listing the known ones.
    Result<std::string> get_string(std::string_view key, std::string_view fallback);
    Result<double> get_double(std::string_view key, double fallback, double min, double max);
    Result<long long> get_int(std::string_view key, long long fallback, long long min, long long max);
    bool has(std::string_view key) const;
    Status finish() const;

private:
    const std::string* find(std::string_view key) const;
    std::string text_, scheme_, path_;
    std::vector<std::string> positional_;
    std::vector<std::pair<std::string, std::string>> options_;
    std::vector<std::string> known_;
};

// Parses a number the way config values are written ("1e-3", "200"); strict.
bool parse_double(std::string_view s, double& out);

}  // namespace gyrod
