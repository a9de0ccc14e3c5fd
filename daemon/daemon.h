// The gyrod process: sources -> calibrators -> server, with state persisted.
// Init order (and the reverse at teardown) is fixed and visible in setup().
#pragma once
#include <array>
#include <memory>
#include <string>
#include <vector>

#include "daemon/event_loop.h"
#include "daemon/gpio.h"
#include "daemon/options.h"
#include "daemon/server.h"
#include "daemon/state_store.h"
#include "drivers/source.h"
#include "model/cnn.h"

namespace gyrod {

class Daemon {
public:
    explicit Daemon(DaemonOptions options);
    ~Daemon();

    // Opens sources, loads state, binds the socket. Errors are fatal at startup.
    Status setup();
    // Runs until SIGTERM/SIGINT; returns the process exit code.
    int run();
    // One event-loop turn, for tests that drive the daemon in-process. False on a fatal loop error.
    bool step(int timeout_ms) { return loop_.run_once(timeout_ms); }

private:
    struct Device;
    void on_source(Device& d);
    void on_tick();
    void persist(Device& d, const char* why);
    std::string handle_request(const Request& r, const ClientInfo& who);
    std::string status_json(const std::string& only_device) const;
    std::string device_event(const Device& d, const std::string& message) const;  // a DEVICE line
    std::string status_line() const;  // for systemd's STATUS=
    bool healthy() const;             // samples flowing from every live source

    DaemonOptions opt_;
    EventLoop loop_;
    std::unique_ptr<Server> server_;
    StateStore store_;
    std::unique_ptr<StateWriter> writer_;  // fsync off the event loop
    std::vector<std::unique_ptr<Device>> devices_;
    std::unique_ptr<CnnModel> cnn_;
    std::unique_ptr<GpioAccess> gpio_access_;
    std::unique_ptr<GpioController> gpio_;
    UniqueFd signal_fd_, tick_fd_;
    int64_t start_ns_ = 0;
    uint64_t watchdog_us_ = 0;
    int64_t last_watchdog_ns_ = 0;
    std::string last_status_;
};

}  // namespace gyrod
