#include "daemon/systemd.h"

#include <sys/socket.h>
#include <systemd/sd-daemon.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>

namespace gyrod::systemd {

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
