#include "daemon/systemd.h"

#include <sys/socket.h>
#include <sys/uio.h>
#include <systemd/sd-daemon.h>
#include <systemd/sd-journal.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "model/base/log.h"

namespace gyrod::systemd {

namespace {
// Stack buffers only: a log line must not allocate.
bool send_to_journal(LogLevel level, const char* category, const char* device, const char* message) {
    char msg[1300], pri[16], cat[96], dev[320];
    int n = std::snprintf(msg, sizeof msg, "MESSAGE=%s", message);
    for (int i = 8; i < n && i < int(sizeof msg); ++i)
        if (msg[i] == '\n' || msg[i] == '\r') msg[i] = ' ';  // one entry, one line, as on a stream
    std::snprintf(pri, sizeof pri, "PRIORITY=%d", int(level));
    std::snprintf(cat, sizeof cat, "GYROD_CATEGORY=%s", category);
    static char ident[] = "SYSLOG_IDENTIFIER=gyrod";
    iovec iov[5] = {
        {msg, std::strlen(msg)}, {pri, std::strlen(pri)}, {cat, std::strlen(cat)}, {ident, sizeof ident - 1}, {}};
    int count = 4;
    if (device && *device) {
        std::snprintf(dev, sizeof dev, "GYROD_DEVICE=%s", device);
        iov[count++] = {dev, std::strlen(dev)};
    }
    return sd_journal_sendv(iov, count) >= 0;
}
}  // namespace

void log_to_journal_natively() {
    // sd_journal_sendv drops entries silently when journald's socket is
    // missing (a container, a test): then the stream form stays.
    if (log_stderr_is_journal() && ::access("/run/systemd/journal/socket", W_OK) == 0)
        set_log_journal_sender(send_to_journal);
}

int take_listen_fd(const std::string& name, std::string& error) {
    char** names = nullptr;
    const int n = sd_listen_fds_with_names(1, &names);  // 1: unset LISTEN_* so children do not inherit them
    if (n < 0) {
        error = std::string("sd_listen_fds_with_names: ") + std::strerror(-n);
        return -1;
    }
    int fd = -1;
    for (int i = 0; i < n; ++i) {
        const int candidate = SD_LISTEN_FDS_START + i;
        const bool named = names && names[i] && name == names[i];
        if ((named || n == 1) && fd < 0) {
            if (sd_is_socket_unix(candidate, SOCK_STREAM, 1, nullptr, 0) <= 0) {
                error = "the passed fd " + std::to_string(candidate) + " is not a listening Unix stream socket";
                continue;
            }
            fd = candidate;
        }
    }
    if (names) {
        for (int i = 0; i < n; ++i) std::free(names[i]);
        std::free(names);
    }
    if (n > 0 && fd < 0 && error.empty()) error = "no passed socket is named '" + name + "'";
    return fd;
}

void notify_ready(const std::string& status) { sd_notifyf(0, "READY=1\nSTATUS=%s", status.c_str()); }
void notify_status(const std::string& status) { sd_notifyf(0, "STATUS=%s", status.c_str()); }
void notify_watchdog() { sd_notify(0, "WATCHDOG=1"); }
void notify_stopping() { sd_notify(0, "STOPPING=1"); }

uint64_t watchdog_interval_us() {
    uint64_t usec = 0;
    return sd_watchdog_enabled(0, &usec) > 0 ? usec : 0;
}

}  // namespace gyrod::systemd
