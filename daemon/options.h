// Every tunable of the daemon, with its default and unit.
#pragma once
#include <string>
#include <vector>

#include "daemon/gpio.h"
#include "model/array_fusion.h"
#include "model/calibrator.h"

namespace gyrod {

struct ServerOptions {
    std::string socket_path = "/run/gyrod/gyrod.sock";  // Unix socket to serve
    unsigned socket_mode = 0660;                        // permissions of the socket file
    std::string socket_group;                           // group owning the socket ("" = unchanged)
    std::string systemd_socket_name = "gyrod";          // FileDescriptorName= of a socket-activated listener
    double client_queue_s = 1.0;                        // per-client queue length, in seconds of data (s)
    int max_queue_slots = 8192;                         // upper bound on the queue length (records)
    int max_clients = 64;                               // connections beyond this are refused (-)
    size_t max_request_bytes = 65536;                   // longer request lines get an ERROR (bytes): an import fits
    double client_stall_timeout_s = 5.0;                // a client full this long is disconnected (s)
    int accepts_per_wake = 8;   // connections taken per wake-up: a connect loop cannot starve the rest (-)
    double idle_drop_s = 60.0;  // a client neither watching nor asking this long may give its place (s)
    size_t max_reply_bytes = size_t(1) << 20;           // replies queued before its requests wait unread (bytes)
    int requests_per_wake = 8;                          // request lines of one client handled per wake-up (-)
    size_t max_queue_memory_bytes = size_t(128) << 20;  // every client's record queues together, at most (bytes)
    double clock_step_s = 0.001;  // a realtime or boottime offset moving this much sends a CLOCK line (s)
};

struct StateOptions {
    std::string state_dir = "/var/lib/gyrod";   // one state file per device
    double min_write_interval_s = 60.0;         // steady-state rate limit of writes (s)
    double write_retry_interval_s = 5.0;        // a failed write is retried this often (s)
    int history_boots = 32;                     // boots remembered for the prior (-)
    double default_repeatability_rad_s = 5e-3;  // turn-on spread assumed at the second boot (rad/s)
    bool spread_flat_below_noise = false;       // PriorOptions::spread_flat_below_noise
    double load_hold_s = 2.0;                   // first-sample state read: samples wait this long, then go on (s)
    // A state read slower than the hold (a busy SD card at boot): this boot's
    // first samples of this long are kept, and a prior that comes while they
    // last still counts, calibrated again from power-up with it (s).
    double late_prior_s = 10.0;
};

struct DaemonOptions {
    std::vector<std::string> sources;   // one source URI per device; none is a startup error
    std::vector<std::string> virtuals;  // NAME=dev1,dev2,...[,weights=auto|equal] (docs/arrays.md)
    ArrayOptions array;                 // how virtual devices fuse and judge their members
    ServerOptions server;
    StateOptions state;
    CalibratorOptions calibrator;
    double no_data_timeout_s = 1.0;               // no samples this long -> state no-data (s)
    double max_abs_rate_rad_s = 35.0;             // any source: a larger rate (2000 deg/s) is rejected (rad/s)
    double housekeeping_period_s = 0.25;          // state writes, stall checks, LED, watchdog (s); at most watchdog/4
    double gyro_noise_density_rad_s_sqrt_hz = 0;  // N of the gyro (rad/s/sqrt(Hz)); 0 = from source, history or online
    std::string cnn_weights;                      // CNN weight file; "" = the installed default
    bool use_cnn = true;                          // false: classical estimator only
    int rt_priority = 0;                          // SCHED_FIFO priority 1..99 and mlockall; 0 = normal scheduling
    GpioOptions gpio;                             // status LED, recalibrate button, stationary input
};

}  // namespace gyrod
