// Logging to stderr; under systemd (JOURNAL_STREAM set) with <N> priority
// prefixes that journald understands.
#pragma once
#include <cstdarg>

namespace gyrod {

enum class LogLevel { Error = 3, Warning = 4, Notice = 5, Info = 6, Debug = 7 };

void log_msg(LogLevel level, const char* fmt, ...) __attribute__((format(printf, 2, 3)));
void set_log_verbose(bool verbose);

#define GYROD_LOG_ERROR(...) ::gyrod::log_msg(::gyrod::LogLevel::Error, __VA_ARGS__)
#define GYROD_LOG_WARN(...) ::gyrod::log_msg(::gyrod::LogLevel::Warning, __VA_ARGS__)
#define GYROD_LOG_NOTICE(...) ::gyrod::log_msg(::gyrod::LogLevel::Notice, __VA_ARGS__)
#define GYROD_LOG_INFO(...) ::gyrod::log_msg(::gyrod::LogLevel::Info, __VA_ARGS__)
#define GYROD_LOG_DEBUG(...) ::gyrod::log_msg(::gyrod::LogLevel::Debug, __VA_ARGS__)

}  // namespace gyrod
