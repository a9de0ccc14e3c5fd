// The gyrod process: sources -> calibrators -> server, with state persisted.
// Init order (and the reverse at teardown) is fixed and visible in setup().
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "daemon/device.h"
#include "daemon/event_loop.h"
#include "daemon/gpio.h"
#include "daemon/options.h"
#include "daemon/protocol.h"
#include "daemon/server.h"
#include "daemon/state_store.h"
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
    // setup(), step by step.
    Status setup_signals();
    void setup_state_dir();
    void load_cnn();
    Status open_devices();
    Status open_device(const std::string& uri);
    void setup_realtime();
    Status setup_gpio();
    Status setup_server();
    Status setup_tick();

    // The sample path.
    void on_source(Device& d);
    void on_source_error(Device& d, const Error& e);
    void on_data_arrived(Device& d, int64_t now_ns);
    void on_sample(Device& d, const Sample& s);
    void log_estimate(Device& d, const BiasEstimate& e);

    // Housekeeping.
    void on_tick();
    void check_liveness(Device& d, int64_t now_ns);
    void update_led(int64_t now_ns);
    void notify_systemd(int64_t now_ns);
    void persist(Device& d, const char* why);

    // Requests.
    std::string handle_request(const Request& r, const ClientInfo& who);
    std::string recalibrate(const Request& r, const ClientInfo& who);
    DaemonStatus status(const std::string& only_device) const;
    std::string status_line() const;  // for systemd's STATUS=
    bool healthy() const;             // samples flowing from every live source

    DaemonOptions opt_;
    Logger log_;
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
