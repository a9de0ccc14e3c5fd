// The gyrod process: sources -> calibrators -> server, with state persisted.
// Init order (and the reverse at teardown) is fixed and visible in setup().
//
// gyrod never takes itself down for a device: a source that cannot start is
// listed as no-data with its reason and started again later, and the systemd
// watchdog is fed while the event loop turns, whatever the devices do.
// SIGHUP (or a reload request) reads the configuration again and applies it.
#pragma once
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "daemon/config.h"
#include "daemon/configuration.h"
#include "daemon/device.h"
#include "daemon/event_loop.h"
#include "daemon/gpio.h"
#include "daemon/options.h"
#include "daemon/protocol.h"
#include "daemon/server.h"
#include "daemon/state_store.h"
#include "daemon/virtual_device.h"
#include "daemon/worker.h"
#include "model/cnn.h"

namespace gyrod {

class Daemon {
public:
    // The commands the daemon answers (the rest the server does): for the table's test.
    static bool handles(Command cmd);
    // `config` and `settings` (what startup read) are kept for reloads.
    explicit Daemon(DaemonOptions options, ConfigSource config = {}, std::map<std::string, std::string> settings = {});
    ~Daemon();

    // Makes the sources, loads the CNN, binds the socket. Errors (a bad URI,
    // an unusable socket) are fatal at startup; a device that is not there is not.
    Status setup();
    // Runs until SIGTERM/SIGINT; returns the process exit code.
    int run();
    // One event-loop turn, for tests that drive the daemon in-process. False on a fatal loop error.
    bool step(int timeout_ms) { return loop_.run_once(timeout_ms); }

private:
    // setup(), step by step.
    Status setup_signals();
    Status setup_state_dir();
    void load_cnn();
    Status add_configured_devices();
    void setup_realtime();
    Status setup_gpio();
    Status setup_server();
    Status setup_tick();
    void on_signal();

    // A device's life: added, started (its source opened, or retried later),
    // calibrated from its first sample, stopped.
    Device& add_device(const std::string& uri, std::unique_ptr<Source> source);
    void start_device(Device& d, int64_t now_ns);
    void watch_source(Device& d);  // its fd into the loop: at a start, and when a paused hold ends
    void attach_calibration(Device& d);
    void request_state_load(Device& d, uint64_t ticket);
    void state_loaded(int index, uint64_t ticket, LoadResult loaded);
    void start_calibrating(Device& d, std::optional<DeviceState> stored_state);
    void calibrate_again_with_prior(Device& d, DeviceState stored_state);
    void calibrate_from(Device& d, std::optional<DeviceState> stored_state);
    void stop_device(Device& d, const char* why);
    VirtualDevice* find_virtual(const std::string& id);

    // The sample path.
    void on_source(Device& d);
    void on_source_error(Device& d, const Error& e);
    void on_data_arrived(Device& d, int64_t now_ns);
    void on_sample(Device& d, const Sample& s);
    void calibrate_and_serve(Device& d, const Sample& s);
    void log_estimate(Device& d, const BiasEstimate& e, int64_t now_ns);

    // Housekeeping.
    void on_tick();
    void check_liveness(Device& d, int64_t now_ns);
    void update_led(int64_t now_ns);
    void notify_systemd(int64_t now_ns);
    void persist(Device& d, const char* why);
    void update_max_rate();

    // Reload: the configuration read again off the loop, then applied device
    // by device. `client` (-1: a signal) gets the RELOAD or ERROR line.
    struct ReloadAsker {
        std::string origin;  // "SIGHUP", "client 3"
        int client = -1;
    };
    struct ReadConfiguration {
        Startup startup;
        DaemonOptions options;
        StartupFlags flags;
    };
    void reload(std::string origin, int client);
    void start_reload_read();
    std::string apply_reload(const std::string& origin, ReadConfiguration& read);
    void apply_sources(const std::vector<std::string>& uris, CheckedConfiguration checked, ReloadReport& report);
    void report_settings(const std::map<std::string, std::string>& fresh, ReloadReport& report);

    // Requests.
    // nullopt: the answer comes later, by Server::reply() (work off the loop).
    std::optional<std::string> handle_request(const Request& r, const ClientInfo& who);
    using RequestMethod = std::optional<std::string> (Daemon::*)(const Request&, const ClientInfo&);
    static const std::pair<Command, RequestMethod> kHandlers[];
    std::optional<std::string> status_request(const Request& r, const ClientInfo& who);
    std::optional<std::string> devices_request(const Request& r, const ClientInfo& who);
    std::optional<std::string> reload_request(const Request& r, const ClientInfo& who);
    std::optional<std::string> recalibrate(const Request& r, const ClientInfo& who);
    std::optional<std::string> stored_states(const Request& r, const ClientInfo& who);
    std::optional<std::string> forget(const Request& r, const ClientInfo& who);
    std::optional<std::string> import_state(const Request& r, const ClientInfo& who);
    std::vector<Device*> selected_devices(const std::string& id);  // "" = all
    Device* find_device(const std::string& id);
    DaemonStatus status(const std::string& only_device) const;
    std::string status_line() const;  // for systemd's STATUS=

    DaemonOptions opt_;
    ConfigSource config_;
    std::map<std::string, std::string> settings_;
    Logger log_;
    LimitedLog request_log_{log_, LogLevel::Notice};  // what clients ask for: a client in a loop cannot flood the log
    EventLoop loop_;
    std::unique_ptr<Server> server_;
    StateStore store_;
    std::unique_ptr<StateWriter> writer_;      // fsync off the event loop
    std::unique_ptr<Worker> config_worker_;    // reads the config file for a reload, off the event loop
    std::vector<ReloadAsker> reload_waiting_;  // asked since the read under way started
    bool reload_reading_ = false;
    uint64_t state_load_tickets_ = 0;  // the last first-sample state read handed out
    std::vector<std::unique_ptr<Device>> devices_;
    std::vector<std::unique_ptr<VirtualDevice>> virtuals_;
    int next_index_ = 0;
    std::unique_ptr<CnnModel> cnn_;
    std::unique_ptr<GpioAccess> gpio_access_;
    std::unique_ptr<GpioController> gpio_;
    int stationary_hint_ = 0;  // the GPIO input's, for calibrators made later
    UniqueFd signal_fd_, tick_fd_;
    UniqueFd state_lock_;  // flock on the state dir's lock file, held while gyrod runs
    int64_t start_ns_ = 0;
    uint64_t reloads_ = 0, reloads_refused_ = 0;  // applied, and refused (a bad file)
    uint64_t watchdog_us_ = 0;
    int64_t last_watchdog_ns_ = 0;
    std::string last_status_;
};

}  // namespace gyrod
