// One logger for every module. Where stderr is the journal (JOURNAL_STREAM
// names fd 2's device and inode, as sd-journal documents), a line goes to
// the journal sender the daemon installs (native, with GYROD_CATEGORY= and
// GYROD_DEVICE= fields), or else to stderr with the <N> priority prefix
// journald reads. Anywhere else (a terminal, a file, a pipe, even with
// JOURNAL_STREAM inherited from a user session) it is a plain
// "gyrod: LEVEL: " line, one write(2). Each module logs through its own
// category, so debug output can be asked for per module (--debug=iio,server).
//
//   const Logger log("server");          lines read "server: client 3 connected"
//   const Logger dev("iio", "iio-bmi160"); lines read "iio-bmi160: device is back"
//
// Thread-safe (the IIO reader and state writer threads log too) and
// allocation-free: the line is formatted into a stack buffer.
#pragma once
#include <cstdint>
#include <string>
#include <string_view>

namespace gyrod {

enum class LogLevel { Error = 3, Warning = 4, Notice = 5, Info = 6, Debug = 7 };

class Logger {
public:
    // A module's logger: the category is the subject of its lines.
    explicit Logger(const char* category) : category_(category), subject_(category) {}
    // A device's logger: lines name the device ("" names nothing); filtering goes by category.
    Logger(const char* category, std::string subject) : category_(category), subject_(std::move(subject)) {}

    void error(const char* fmt, ...) const __attribute__((format(printf, 2, 3)));
    void warn(const char* fmt, ...) const __attribute__((format(printf, 2, 3)));
    void notice(const char* fmt, ...) const __attribute__((format(printf, 2, 3)));
    void info(const char* fmt, ...) const __attribute__((format(printf, 2, 3)));
    void debug(const char* fmt, ...) const __attribute__((format(printf, 2, 3)));
    void log(LogLevel level, const char* fmt, ...) const __attribute__((format(printf, 3, 4)));

    bool enabled(LogLevel level) const;
    const char* category() const { return category_; }
    const std::string& subject() const { return subject_; }
    void set_subject(std::string subject) { subject_ = std::move(subject); }

private:
    void vlog(LogLevel level, const char* fmt, __builtin_va_list ap) const;
    const char* category_;
    std::string subject_;
};

// Startup settings, before any thread starts.
void set_log_program(const char* name);  // "gyrod" by default
// True when fd 2 is the stream JOURNAL_STREAM names (looked at once).
bool log_stderr_is_journal();
// Sends one entry natively; false when it could not (the line then goes to
// stderr). `device` is "" for a module's own lines. Must not allocate or log.
using JournalSender = bool (*)(LogLevel level, const char* category, const char* device, const char* message);
void set_log_journal_sender(JournalSender sender);  // used only when log_stderr_is_journal()
void set_log_verbose(bool verbose);                 // debug lines from every category
// Debug lines from these categories only: "iio,server", or "all". Unknown
// names are accepted (a category may log only later).
void set_log_debug_categories(std::string_view csv);

// Collapses a message that repeats (a device flipping between moving and
// tracking) to at most one line per interval, with the count of occurrences
// since the last line. The caller logs the first and every one that
// should_log() lets through; the rest go to debug. Not thread-safe: one owner.
class LogRateLimit {
public:
    explicit LogRateLimit(double interval_s = 10.0) : interval_ns_(int64_t(interval_s * 1e9)) {}
    // True when a line may go out now; `suppressed` is how many were held back before it.
    bool should_log(int64_t now_ns, uint64_t& suppressed);

private:
    int64_t interval_ns_;
    int64_t last_ns_ = 0;
    bool any_ = false;
    uint64_t held_ = 0;
};

// One cause of log lines that input can trigger (a client, a peer): the first
// line and then one per interval at `level`, with the count held back since;
// the others at debug. Not thread-safe: one owner.
class LimitedLog {
public:
    LimitedLog(const Logger& log, LogLevel level, double interval_s = 10.0)
        : log_(log), level_(level), limit_(interval_s) {}
    void operator()(int64_t now_ns, const char* fmt, ...) __attribute__((format(printf, 3, 4)));

private:
    const Logger& log_;
    LogLevel level_;
    LogRateLimit limit_;
};

}  // namespace gyrod
