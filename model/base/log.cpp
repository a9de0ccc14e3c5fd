#include "model/base/log.h"

#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstdarg>
#include <cstdio>
#include <cstdlib>
#include <cstring>

namespace gyrod {
namespace {
const char* g_program = "gyrod";
std::atomic<bool> g_verbose{false};
// Categories with debug on, as ",iio,server," so a lookup is one strstr.
char g_debug_categories[256] = "";

std::atomic<JournalSender> g_journal_sender{nullptr};

// JOURNAL_STREAM is "DEV:INO" of the stream systemd connected to the
// journal; a child of the service that writes elsewhere inherits it.
bool stream_is_journal() {
    const char* v = std::getenv("JOURNAL_STREAM");
    if (!v || !*v) return false;
    unsigned long long dev = 0, ino = 0;
    char tail = 0;
    if (std::sscanf(v, "%llu:%llu%c", &dev, &ino, &tail) != 2) return false;
    struct stat st {};
    if (::fstat(STDERR_FILENO, &st) != 0) return false;
    return static_cast<unsigned long long>(st.st_dev) == dev && static_cast<unsigned long long>(st.st_ino) == ino;
}

bool journal() {
    static const bool j = stream_is_journal();
    return j;
}

const char* level_name(LogLevel level) {
    switch (level) {
        case LogLevel::Error: return "error";
        case LogLevel::Warning: return "warning";
        case LogLevel::Notice: return "notice";
        case LogLevel::Info: return "info";
        case LogLevel::Debug: return "debug";
    }
    return "?";
}

bool debug_on(const char* category) {
    if (g_verbose.load(std::memory_order_relaxed)) return true;
    if (g_debug_categories[0] == '\0') return false;
    if (std::strstr(g_debug_categories, ",all,")) return true;
    char key[64];
    std::snprintf(key, sizeof key, ",%s,", category);
    return std::strstr(g_debug_categories, key) != nullptr;
}
}  // namespace

void set_log_program(const char* name) { g_program = name; }
bool log_stderr_is_journal() { return journal(); }
void set_log_journal_sender(JournalSender sender) { g_journal_sender.store(sender, std::memory_order_release); }
void set_log_verbose(bool verbose) { g_verbose.store(verbose, std::memory_order_relaxed); }

void set_log_debug_categories(std::string_view csv) {
    std::string list = ",";
    for (char c : csv) list += c == ' ' ? ',' : c;
    list += ",";
    std::snprintf(g_debug_categories, sizeof g_debug_categories, "%s", list.c_str());
}

bool Logger::enabled(LogLevel level) const { return level != LogLevel::Debug || debug_on(category_); }

void Logger::vlog(LogLevel level, const char* fmt, va_list ap) const {
    if (!enabled(level)) return;
    const int saved_errno = errno;  // callers format strerror(errno) after logging, at times
    char line[1200];
    const char* sep = subject_.empty() ? "" : ": ";
    if (const JournalSender send = journal() ? g_journal_sender.load(std::memory_order_acquire) : nullptr) {
        int m = std::snprintf(line, sizeof line, "%s%s", subject_.c_str(), sep);
        if (m < 0) m = 0;
        if (size_t(m) < sizeof line - 1) {
            va_list copy;
            va_copy(copy, ap);
            std::vsnprintf(line + m, sizeof line - size_t(m), fmt, copy);
            va_end(copy);
        }
        const bool device = !subject_.empty() && subject_ != category_;
        if (send(level, category_, device ? subject_.c_str() : "", line)) {
            errno = saved_errno;
            return;
        }
    }
    int n = journal()
                ? std::snprintf(line, sizeof line, "<%d>%s%s", int(level), subject_.c_str(), sep)
                : std::snprintf(line, sizeof line, "%s: %s: %s%s", g_program, level_name(level), subject_.c_str(), sep);
    if (n < 0) n = 0;
    if (size_t(n) < sizeof line - 1) {
        const int m = std::vsnprintf(line + n, sizeof line - size_t(n) - 1, fmt, ap);
        if (m > 0) n = std::min<int>(n + m, int(sizeof line) - 2);
    }
    // One line each: a message with a newline would forge a second journal entry.
    for (int i = 0; i < n; ++i)
        if (line[i] == '\n' || line[i] == '\r') line[i] = ' ';
    line[n++] = '\n';
    for (size_t off = 0; off < size_t(n);) {
        const ssize_t w = ::write(STDERR_FILENO, line + off, size_t(n) - off);
        if (w <= 0 && errno != EINTR) break;
        if (w > 0) off += size_t(w);
    }
    errno = saved_errno;
}

#define GYROD_LOG_AT(LEVEL) \
    va_list ap;             \
    va_start(ap, fmt);      \
    vlog(LEVEL, fmt, ap);   \
    va_end(ap)

void Logger::error(const char* fmt, ...) const { GYROD_LOG_AT(LogLevel::Error); }
void Logger::warn(const char* fmt, ...) const { GYROD_LOG_AT(LogLevel::Warning); }
void Logger::notice(const char* fmt, ...) const { GYROD_LOG_AT(LogLevel::Notice); }
void Logger::info(const char* fmt, ...) const { GYROD_LOG_AT(LogLevel::Info); }
void Logger::debug(const char* fmt, ...) const { GYROD_LOG_AT(LogLevel::Debug); }
void Logger::log(LogLevel level, const char* fmt, ...) const { GYROD_LOG_AT(level); }
#undef GYROD_LOG_AT

bool LogRateLimit::should_log(int64_t now_ns, uint64_t& suppressed) {
    if (!any_ || now_ns - last_ns_ >= interval_ns_) {
        suppressed = held_;
        held_ = 0;
        last_ns_ = now_ns;
        any_ = true;
        return true;
    }
    ++held_;
    suppressed = 0;
    return false;
}

void LimitedLog::operator()(int64_t now_ns, const char* fmt, ...) {
    char line[512];
    va_list ap;
    va_start(ap, fmt);
    std::vsnprintf(line, sizeof line, fmt, ap);
    va_end(ap);
    uint64_t held = 0;
    if (!limit_.should_log(now_ns, held)) return log_.debug("%s", line);
    if (held == 0) return log_.log(level_, "%s", line);
    log_.log(level_, "%s (and %llu more like it since the last such line)", line, (unsigned long long)held);
}

}  // namespace gyrod
