#include "daemon/log.h"

#include <cstdio>
#include <cstdlib>

namespace gyrod {
namespace {
bool g_verbose = false;
int journal() {
    static const int j = std::getenv("JOURNAL_STREAM") != nullptr ? 1 : 0;
    return j;
}
}  // namespace

void set_log_verbose(bool verbose) { g_verbose = verbose; }

void log_msg(LogLevel level, const char* fmt, ...) {
    if (level == LogLevel::Debug && !g_verbose) return;
    char buf[1024];
    va_list ap;
    va_start(ap, fmt);
    std::vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    static const char* names[] = {"", "", "", "error", "warning", "notice", "info", "debug"};
    if (journal()) std::fprintf(stderr, "<%d>%s\n", int(level), buf);
    else std::fprintf(stderr, "gyrod: %s: %s\n", names[int(level)], buf);
}

}  // namespace gyrod
