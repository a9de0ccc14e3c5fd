// The little gyrod needs from systemd: socket activation, readiness, status
// and watchdog notifications. All are no-ops when not run by systemd.
#pragma once
#include <cstdint>
#include <string>

namespace gyrod::systemd {

// A listening socket passed by systemd (LISTEN_FDS): the one named `name`
// (FileDescriptorName=), else the only one passed. -1 if none; `error` set
// when something was passed but is unusable.
int take_listen_fd(const std::string& name, std::string& error);

void notify_ready(const std::string& status);
void notify_status(const std::string& status);
void notify_watchdog();
void notify_stopping();
// The watchdog interval systemd asked for (WATCHDOG_USEC), 0 if none.
uint64_t watchdog_interval_us();
// Where stderr is the journal, log natively (sd_journal_sendv): MESSAGE=,
// PRIORITY=, SYSLOG_IDENTIFIER=gyrod, GYROD_CATEGORY= and, for a device's
// lines, GYROD_DEVICE=. Elsewhere, nothing changes. Before any thread starts.
void log_to_journal_natively();

}  // namespace gyrod::systemd
