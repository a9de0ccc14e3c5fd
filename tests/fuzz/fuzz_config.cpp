// Config files: garbage never crashes the parser or the option layering, every
// error names origin:line, and an accepted file prints (--print-config) a
// config that reads back to the same printout, but for the origins.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <string_view>

#include "daemon/config.h"

namespace {
// --print-config ends each set line with "  # origin" (file:line, default):
// the origins of a reprint differ, the settings may not.
std::string without_origins(std::string_view printed) {
    std::string out;
    while (!printed.empty()) {
        const size_t end = printed.find('\n');
        std::string_view line = printed.substr(0, end);
        printed = end == std::string_view::npos ? std::string_view{} : printed.substr(end + 1);
        if (const size_t at = line.rfind("  # "); at != std::string_view::npos && !line.starts_with('#'))
            line = line.substr(0, at);
        out.append(line).push_back('\n');
    }
    return out;
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    const std::string_view text(reinterpret_cast<const char*>(data), size);
    std::vector<std::string> words;
    auto st = gyrod::parse_config_text(text, "f", words);
    if (!st.ok()) {
        if (st.error().message.rfind("f:", 0) != 0 || !words.empty()) std::abort();
        return 0;
    }
    gyrod::DaemonOptions options;
    gyrod::StartupFlags flags;
    const gyrod::Startup first = gyrod::parse_options(words, {"--print-config"}, options, flags);
    if (first.run || first.exit_code != 0) std::abort();  // every line was checked alone, so the whole must parse

    std::vector<std::string> again;
    if (!gyrod::parse_config_text(first.output, "printed", again).ok()) std::abort();
    gyrod::DaemonOptions options2;
    gyrod::StartupFlags flags2;
    const gyrod::Startup second = gyrod::parse_options(again, {"--print-config"}, options2, flags2);
    if (without_origins(second.output) != without_origins(first.output)) std::abort();
    return 0;
}
