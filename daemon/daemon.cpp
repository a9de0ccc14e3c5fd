#include "daemon/daemon.h"

#include <sched.h>
#include <signal.h>
#include <sys/mman.h>
#include <sys/signalfd.h>
#include <sys/stat.h>
#include <sys/timerfd.h>
#include <unistd.h>

#include <cerrno>
#include <cinttypes>
#include <cmath>
#include <cstring>
#include <ctime>
#include <nlohmann/json.hpp>

#include "daemon/log.h"
#include "drivers/clock.h"
#include "daemon/systemd.h"
#include "model/calibrator.h"

namespace gyrod {

namespace {
constexpr size_t kBatch = 64;
double unix_now_s() {
    timespec ts{};
    ::clock_gettime(CLOCK_REALTIME, &ts);
    return double(ts.tv_sec) + double(ts.tv_nsec) * 1e-9;
}
nlohmann::json health_json(const SourceHealth& h) {
    nlohmann::json j{{"connected", h.connected}, {"reconnects", h.reconnects}, {"stalls", h.stalls},
                     {"overruns", h.overruns},   {"time_errors", h.time_errors}, {"last_error", h.last_error}};
    for (const auto& [k, v] : h.extra) j[k] = v;
    return j;
}
}  // namespace

struct Daemon::Device {
    int index = 0;
    std::unique_ptr<Source> source;
    std::unique_ptr<Calibrator> cal;
    std::string id, id_json;
    DeviceState stored;
    bool has_stored = false;
    // Counters.
    uint64_t samples = 0, gaps = 0, nonfinite = 0, read_errors = 0;
    uint64_t last_seq = 0;
    bool have_seq = false;
    int64_t last_t_ns = 0;
    double last_temp_c = 0;
    bool has_temp = false;
    uint64_t rejected_logged = 0;
    double rate_measured_hz = 0, period_ema_s = 0;
    int64_t last_arrival_ns = 0;
    bool no_data = false, ended = false;
    uint64_t source_generation = 0;
    // Persistence.
    bool save_requested = false, calibrated_this_boot = false, boot_entry_written = false;
    int64_t last_save_ns = 0;
    CalState last_state = CalState::Prior;
    std::array<Sample, kBatch> batch{};
};

Daemon::Daemon(DaemonOptions options) : opt_(std::move(options)), store_(opt_.state.state_dir) {}

Daemon::~Daemon() = default;

Status Daemon::setup() {
    start_ns_ = monotonic_ns();
    // 1. Event loop and signals.
    if (auto st = loop_.init(); !st.ok()) return st;
    sigset_t mask;
    sigemptyset(&mask);
    sigaddset(&mask, SIGTERM);
    sigaddset(&mask, SIGINT);
    sigprocmask(SIG_BLOCK, &mask, nullptr);
    ::signal(SIGPIPE, SIG_IGN);
    signal_fd_.reset(::signalfd(-1, &mask, SFD_NONBLOCK | SFD_CLOEXEC));
    if (!signal_fd_.valid()) return make_error(errno, std::string("signalfd: ") + std::strerror(errno));
    if (auto st = loop_.add(signal_fd_.get(), EPOLLIN, [this](uint32_t) {
            signalfd_siginfo si{};
            while (::read(signal_fd_.get(), &si, sizeof si) == sizeof si)
                GYROD_LOG_NOTICE("signal %u: shutting down", si.ssi_signo);
            loop_.stop();
        });
        !st.ok())
        return st;

    // 2. State directory and its writer thread.
    if (::mkdir(opt_.state.state_dir.c_str(), 0700) != 0 && errno != EEXIST)
        GYROD_LOG_WARN("state dir %s: %s; serving without persistence", opt_.state.state_dir.c_str(),
                       std::strerror(errno));
    writer_ = std::make_unique<StateWriter>(store_, opt_.state.write_retry_interval_s);

    // 3. The CNN for the first still window; without it, the classical estimator.
    if (opt_.use_cnn) {
        std::string path = opt_.cnn_weights;
        if (path.empty()) path = ::access(GYROD_WEIGHTS_INSTALLED, R_OK) == 0 ? GYROD_WEIGHTS_INSTALLED : GYROD_WEIGHTS_SOURCE;
        auto m = CnnModel::load(path);
        if (m.ok()) {
            cnn_ = std::make_unique<CnnModel>(std::move(*m));
            GYROD_LOG_INFO("CNN weights %s (trained %s, seed %llu)", path.c_str(), cnn_->metadata().created.c_str(),
                           (unsigned long long)cnn_->metadata().seed);
        } else {
            GYROD_LOG_ERROR("CNN weights not usable: %s; falling back to the classical estimator",
                            m.error().message.c_str());
        }
    }

    // 4. Sources, each with its stored state and calibrator.
    double max_rate = 1;
    std::vector<std::string> ids;
    for (const std::string& uri : opt_.sources) {
        auto src = make_source(uri);
        if (!src.ok()) return src.error();
        auto d = std::make_unique<Device>();
        d->index = int(devices_.size());
        d->source = std::move(*src);
        if (auto st = d->source->open(); !st.ok())
            return make_error(st.error().code, uri + ": " + st.error().message);
        d->id = d->source->device_id();
        for (const auto& other : devices_)
            if (other->id == d->id) return make_error(EINVAL, "two sources have the same device id " + d->id);
        d->id_json = json_quote(d->id);
        LoadResult lr = store_.load(d->id);
        if (lr.corrupt) GYROD_LOG_ERROR("%s: %s; starting without a prior", d->id.c_str(), lr.message.c_str());
        else GYROD_LOG_INFO("%s: %s", d->id.c_str(), lr.message.c_str());
        BiasPrior prior;
        CalibratorOptions copt = opt_.calibrator;
        // Noise model: configuration first, then what the source knows, then the
        // device's stored history; otherwise the detector learns it online.
        const SourceNoise sn = d->source->noise();
        double density = opt_.gyro_noise_density_rad_s_sqrt_hz > 0 ? opt_.gyro_noise_density_rad_s_sqrt_hz
                                                                  : sn.gyro_noise_density_rad_s_sqrt_hz;
        if (copt.bias_instability_rad_s == 0) copt.bias_instability_rad_s = sn.bias_instability_rad_s;
        if (copt.rrw_rad_s_sqrt_s == 0) copt.rrw_rad_s_sqrt_s = sn.rrw_rad_s_sqrt_s;
        if (lr.state) {
            d->stored = *lr.state;
            d->has_stored = true;
            PriorOptions po;
            po.default_repeatability_rad_s = opt_.state.default_repeatability_rad_s;
            prior = prior_from_history(d->stored.history, po, unix_now_s());
            if (density == 0) density = d->stored.gyro_noise_density_rad_s_sqrt_hz;
        }
        if (copt.stationarity.gyro_noise_rad_s == 0 && density > 0)
            copt.stationarity.gyro_noise_rad_s = density * std::sqrt(d->source->rate_hz());
        d->cal = std::make_unique<Calibrator>(copt, d->source->rate_hz(), prior, cnn_.get());
        if (prior.valid)
            GYROD_LOG_INFO("%s: prior bias [%.6f %.6f %.6f] rad/s sigma [%.6f %.6f %.6f] from %zu boots", d->id.c_str(),
                           prior.bias_rad_s.x(), prior.bias_rad_s.y(), prior.bias_rad_s.z(), prior.sigma_rad_s.x(),
                           prior.sigma_rad_s.y(), prior.sigma_rad_s.z(), d->stored.history.size());
        max_rate = std::max(max_rate, d->source->rate_hz());
        ids.push_back(d->id);
        Device* raw = d.get();
        if (d->source->fd() >= 0)
            if (auto st = loop_.add(d->source->fd(), EPOLLIN, [this, raw](uint32_t) { on_source(*raw); }); !st.ok())
                return st;
        GYROD_LOG_INFO("%s: opened %s at %.1f Hz", d->id.c_str(), uri.c_str(), d->source->rate_hz());
        devices_.push_back(std::move(d));
    }

    // 5. Real time, once the sources are open: SCHED_FIFO and locked memory.
    if (opt_.rt_priority > 0) {
        sched_param sp{};
        sp.sched_priority = opt_.rt_priority;
        if (::sched_setscheduler(0, SCHED_FIFO, &sp) != 0)
            GYROD_LOG_ERROR("--rt-priority %d: SCHED_FIFO not permitted (%s); needs CAP_SYS_NICE or "
                            "CPUSchedulingPolicy=fifo in the unit; running without it",
                            opt_.rt_priority, std::strerror(errno));
        else
            GYROD_LOG_INFO("real time: SCHED_FIFO priority %d", opt_.rt_priority);
        if (::mlockall(MCL_CURRENT | MCL_FUTURE) != 0)
            GYROD_LOG_ERROR("mlockall: %s (needs CAP_IPC_LOCK or LimitMEMLOCK=infinity); running without it",
                            std::strerror(errno));
    }

    // 5b. GPIO: status LED, recalibrate button, stationary input.
    if (!opt_.gpio.led.empty() || !opt_.gpio.button.empty() || !opt_.gpio.stationary.empty()) {
        gpio_access_ = make_libgpiod_access("gyrod");
        gpio_ = std::make_unique<GpioController>(opt_.gpio, *gpio_access_);
        std::vector<std::string> warnings;
        if (auto st = gpio_->open(warnings); !st.ok()) return st;
        for (const auto& w : warnings) GYROD_LOG_ERROR("gpio: %s", w.c_str());
        if (gpio_->button_fd() >= 0)
            if (auto st = loop_.add(gpio_->button_fd(), EPOLLIN, [this](uint32_t) {
                    if (!gpio_->on_button()) return;
                    GYROD_LOG_NOTICE("recalibrate button pressed: recalibration requested");
                    for (auto& d : devices_) d->cal->recalibrate();
                });
                !st.ok())
                return st;
        auto apply_hint = [this] {
            if (auto hint = gpio_->stationary_hint_now()) {
                for (auto& d : devices_) d->cal->set_stationary_hint(*hint);
                GYROD_LOG_INFO("stationary input %s: calibration %s", *hint > 0 ? "asserted" : "released",
                               *hint > 0 ? "allowed, platform declared still" : "not allowed");
            }
        };
        apply_hint();  // the level at start
        if (gpio_->stationary_fd() >= 0)
            if (auto st = loop_.add(gpio_->stationary_fd(), EPOLLIN, [apply_hint](uint32_t) { apply_hint(); }); !st.ok())
                return st;
    }

    // 6. Socket server.
    server_ = std::make_unique<Server>(opt_.server, loop_, ids, max_rate,
                                       [this](const Request& r, const ClientInfo& who) { return handle_request(r, who); });
    std::string sd_error;
    const int passed = systemd::take_listen_fd(opt_.server.systemd_socket_name, sd_error);
    if (!sd_error.empty()) GYROD_LOG_WARN("socket activation: %s", sd_error.c_str());
    if (passed >= 0) {
        if (auto st = server_->adopt(passed); !st.ok()) return st;
        GYROD_LOG_INFO("serving on the socket systemd passed (fd %d)", passed);
    } else {
        if (auto st = server_->listen(); !st.ok()) return st;
        GYROD_LOG_INFO("serving on %s", opt_.server.socket_path.c_str());
    }
    watchdog_us_ = systemd::watchdog_interval_us();
    if (watchdog_us_ > 0) GYROD_LOG_INFO("systemd watchdog every %.1f s", double(watchdog_us_) * 1e-6);

    // 7. Housekeeping tick (4 Hz by default), fast enough for the watchdog.
    tick_fd_.reset(::timerfd_create(CLOCK_MONOTONIC, TFD_NONBLOCK | TFD_CLOEXEC));
    if (!tick_fd_.valid()) return make_error(errno, std::string("timerfd_create: ") + std::strerror(errno));
    double tick_s = opt_.housekeeping_period_s;
    if (watchdog_us_ > 0) tick_s = std::min(tick_s, double(watchdog_us_) * 1e-6 / 4);
    const auto tick_ns = std::max<int64_t>(int64_t(tick_s * 1e9), 1'000'000);
    itimerspec its{};
    its.it_interval.tv_sec = time_t(tick_ns / 1'000'000'000);
    its.it_interval.tv_nsec = long(tick_ns % 1'000'000'000);
    its.it_value = its.it_interval;
    ::timerfd_settime(tick_fd_.get(), 0, &its, nullptr);
    return loop_.add(tick_fd_.get(), EPOLLIN, [this](uint32_t) {
        uint64_t exp;
        (void)!::read(tick_fd_.get(), &exp, sizeof exp);
        on_tick();
    });
}

void Daemon::on_source(Device& d) {
    // Bounded work per wake-up so one fast source cannot starve the rest.
    for (int round = 0; round < 4; ++round) {
        auto r = d.source->read(d.batch);
        if (!r.ok()) {
            if (r.error().code == ENODATA) {
                if (!d.ended) GYROD_LOG_NOTICE("%s: %s", d.id.c_str(), r.error().message.c_str());
                d.ended = true;
                loop_.remove(d.source->fd());
            } else {
                if (d.read_errors++ == 0) GYROD_LOG_WARN("%s: read: %s", d.id.c_str(), r.error().message.c_str());
            }
            break;
        }
        const size_t n = *r;
        if (n == 0) break;
        const int64_t now = monotonic_ns();
        d.last_arrival_ns = now;
        if (const uint64_t gen = d.source->generation(); gen != d.source_generation) {
            // The device was lost and reopened: it may have been power-cycled, so its
            // turn-on bias may be new. Keep serving the bias we have and calibrate
            // again at the next stillness.
            d.source_generation = gen;
            GYROD_LOG_NOTICE("%s: device reopened; recalibrating from the current bias", d.id.c_str());
            d.cal->recalibrate();
        }
        if (d.no_data) {
            GYROD_LOG_NOTICE("%s: data flowing again", d.id.c_str());
            d.no_data = false;
            server_->notify_watchers(d.index, device_event(d, "data flowing again"));
        }
        for (size_t i = 0; i < n; ++i) {
            const Sample& s = d.batch[i];
            if (!s.gyro_rad_s.allFinite() || (s.has_accel && !s.accel_m_s2.allFinite())) {
                ++d.nonfinite;  // rejected at the door
                continue;
            }
            if (d.have_seq && s.seq != d.last_seq + 1) d.gaps += s.seq > d.last_seq ? s.seq - d.last_seq - 1 : 1;
            if (d.have_seq && s.t_ns > d.last_t_ns && s.seq == d.last_seq + 1) {
                // Average the period, not 1/period: bunched arrivals would inflate the rate.
                const double dt_s = double(s.t_ns - d.last_t_ns) * 1e-9;
                d.period_ema_s = d.period_ema_s == 0 ? dt_s : d.period_ema_s + 0.01 * (dt_s - d.period_ema_s);
                d.rate_measured_hz = 1.0 / d.period_ema_s;
            }
            d.last_seq = s.seq;
            d.last_t_ns = s.t_ns;
            if (s.has_temp) {
                d.last_temp_c = s.temp_c;
                d.has_temp = true;
            }
            d.have_seq = true;
            ++d.samples;
            Calibrator& cal = *d.cal;
            if (cal.update(s)) {
                const BiasEstimate& e = cal.estimate();
                if (e.state != d.last_state) {
                    GYROD_LOG_INFO("%s: %.*s -> %.*s (bias [%.6f %.6f %.6f] rad/s, sigma %.2g, still %.2f s)",
                                   d.id.c_str(), int(to_string(d.last_state).size()), to_string(d.last_state).data(),
                                   int(to_string(e.state).size()), to_string(e.state).data(), e.bias_rad_s.x(),
                                   e.bias_rad_s.y(), e.bias_rad_s.z(), e.sigma_rad_s.maxCoeff(), e.still_s);
                    d.last_state = e.state;
                }
                // Persist at the first calibration and when refining ends; the
                // write happens on the tick, never on the sample path.
                if (e.state == CalState::Calibrated && !d.calibrated_this_boot) {
                    d.calibrated_this_boot = true;
                    d.save_requested = true;
                }
                if (cal.take_calibration_done()) d.save_requested = true;
            }
            const BiasEstimate& e = cal.estimate();
            if (e.rejected != d.rejected_logged && (e.rejected & (e.rejected - 1)) == 0)  // 1, 2, 4, 8, ...
                GYROD_LOG_WARN("%s: rejected %" PRIu64 " non-finite or absurd (> %.3f rad/s) bias measurements",
                               d.id.c_str(), e.rejected, opt_.calibrator.max_abs_bias_rad_s);
            d.rejected_logged = e.rejected;
            const RateRecord rec = make_rate_record(d.id_json, s.seq, s.t_ns, s.gyro_rad_s, e);
            // Format only the JSON variants some client reads; binary and decimated
            // clients format their own records.
            bool want_plain = false, want_raw = false;
            server_->wanted_formats(d.index, want_plain, want_raw);
            char plain[512], raw[512];
            const size_t np = want_plain ? format_rate_prefix(plain, sizeof plain - 64, rec, false) : 0;
            const size_t nr = want_raw ? format_rate_prefix(raw, sizeof raw - 64, rec, true) : 0;
            server_->publish(d.index, rec, {plain, np}, {raw, nr});
        }
        server_->flush();
        if (n < d.batch.size()) break;
    }
}

void Daemon::persist(Device& d, const char* why) {
    const BiasEstimate& e = d.cal->estimate();
    if (e.updates == 0 && !d.calibrated_this_boot) return;  // nothing learned this boot
    DeviceState s = d.has_stored ? d.stored : DeviceState{};
    s.device_id = d.id;
    s.bias_rad_s = e.bias_rad_s;
    s.sigma_rad_s = d.cal->sigma_at(d.last_t_ns);
    s.unix_s = unix_now_s();
    s.method = std::string(to_string(e.method));
    s.still_s = e.still_s;
    s.gyro_noise_density_rad_s_sqrt_hz = d.cal->detector().gyro_noise_density_rad_s_sqrt_hz();
    // This boot's entry: replace it if already written this boot, else append.
    s.has_temp = d.has_temp;
    s.temp_c = d.last_temp_c;
    BootRecord b{s.bias_rad_s, s.sigma_rad_s, d.last_temp_c, d.has_temp, s.unix_s, s.still_s};
    if (d.calibrated_this_boot) {
        if (d.boot_entry_written) s.history.back() = b;
        else s.history.push_back(b);
        while (int(s.history.size()) > opt_.state.history_boots) s.history.erase(s.history.begin());
    }
    d.stored = s;
    d.has_stored = true;
    d.boot_entry_written = d.boot_entry_written || d.calibrated_this_boot;
    d.last_save_ns = monotonic_ns();
    writer_->submit(std::move(s));  // written (temp, fsync, rename) on the writer thread
    GYROD_LOG_INFO("%s: state queued for writing (%s), %" PRIu64 " writes so far", d.id.c_str(), why, store_.writes());
}

std::string Daemon::device_event(const Device& d, const std::string& message) const {
    const std::string_view state = d.no_data ? "no-data" : to_string(d.cal->estimate().state);
    return nlohmann::json{{"class", "DEVICE"}, {"device", d.id}, {"state", std::string(state)}, {"message", message}}
               .dump() + "\n";
}

void Daemon::on_tick() {
    const int64_t now = monotonic_ns();
    for (auto& dp : devices_) {
        Device& d = *dp;
        if (!d.ended && !d.no_data && d.last_arrival_ns != 0 &&
            double(now - d.last_arrival_ns) * 1e-9 > opt_.no_data_timeout_s) {
            d.no_data = true;
            GYROD_LOG_WARN("%s: no data for %.1f s", d.id.c_str(), opt_.no_data_timeout_s);
            const SourceHealth h = d.source->health();
            server_->notify_watchers(d.index, device_event(d, h.last_error.empty() || h.connected ? "no data" : h.last_error));
        }
        if (d.save_requested) {
            d.save_requested = false;
            persist(d, "calibrated");
        } else if (d.calibrated_this_boot && double(now - d.last_save_ns) * 1e-9 >= opt_.state.min_write_interval_s) {
            persist(d, "periodic");
        }
    }
    server_->housekeeping(now);
    if (gpio_) {
        // The LED follows the least calibrated device; any device without data, or
        // a state that cannot be saved, is a fault.
        CalState worst = CalState::Tracking;
        bool fault = writer_ && writer_->failing() > 0;
        for (const auto& dp : devices_) {
            const CalState s = dp->cal->estimate().state;
            fault |= dp->no_data;
            if (s != CalState::Calibrated && s != CalState::Tracking && s != CalState::Moving) worst = s;
        }
        gpio_->update_led(worst, fault, now);
    }
    if (std::string s = status_line(); s != last_status_) {
        last_status_ = std::move(s);
        systemd::notify_status(last_status_);
    }
    // Watchdog pings at half the interval, only while samples flow: a wedged
    // device or loop gets gyrod restarted.
    if (watchdog_us_ > 0 && healthy() && now - last_watchdog_ns_ >= int64_t(watchdog_us_) * 500) {
        systemd::notify_watchdog();
        last_watchdog_ns_ = now;
    }
}

std::string Daemon::status_json(const std::string& only) const {
    using nlohmann::json;
    json devs = json::array();
    for (const auto& dp : devices_) {
        const Device& d = *dp;
        if (!only.empty() && only != d.id) continue;
        const BiasEstimate& e = d.cal->estimate();
        const std::string_view state = d.no_data ? "no-data" : to_string(e.state);
        devs.push_back({{"device", d.id},
                        {"source", d.source->uri()},
                        {"rate_hz", d.source->rate_hz()},
                        {"rate_measured_hz", d.rate_measured_hz},
                        {"state", std::string(state)},
                        {"method", std::string(to_string(e.method))},
                        {"bias", {e.bias_rad_s.x(), e.bias_rad_s.y(), e.bias_rad_s.z()}},
                        {"bias_sigma", {e.sigma_rad_s.x(), e.sigma_rad_s.y(), e.sigma_rad_s.z()}},
                        {"still", e.still},
                        {"still_s", e.still_s},
                        {"calib_window_s", e.calib_window_s},
                        {"samples", d.samples},
                        {"gaps", d.gaps},
                        {"source_health", health_json(d.source->health())},
                        {"nonfinite", d.nonfinite},
                        {"read_errors", d.read_errors},
                        {"rejected", e.rejected}});
    }
    json j{{"class", "STATUS"},
           {"uptime_s", double(monotonic_ns() - start_ns_) * 1e-9},
           {"clients", server_->client_count()},
           {"drops", server_->total_drops()},
           {"state_writes", store_.writes()},
           {"state_write_errors", store_.write_errors()},
           {"state_unsaved_devices", writer_ ? writer_->failing() : size_t(0)},
           {"devices", devs}};
    return j.dump() + "\n";
}

std::string Daemon::handle_request(const Request& r, const ClientInfo& who) {
    using nlohmann::json;
    if (!r.device.empty()) {
        bool found = false;
        for (const auto& d : devices_) found |= d->id == r.device;
        if (!found) return error_line("unknown device \"" + r.device + "\"");
    }
    switch (r.cmd) {
        case Command::Status: return status_json(r.device);
        case Command::Devices: {
            json devs = json::array();
            for (const auto& d : devices_)
                devs.push_back({{"device", d->id}, {"source", d->source->uri()}, {"rate_hz", d->source->rate_hz()}});
            return json{{"class", "DEVICES"}, {"devices", devs}}.dump() + "\n";
        }
        case Command::Recalibrate: {
            json done = json::array();
            for (auto& d : devices_) {
                if (!r.device.empty() && r.device != d->id) continue;
                d->cal->recalibrate();
                d->last_state = d->cal->estimate().state;
                GYROD_LOG_NOTICE("%s: recalibration requested by client %d (pid %d)", d->id.c_str(), who.id,
                                 int(who.pid));
                done.push_back(d->id);
            }
            return json{{"class", "RECALIBRATE"}, {"devices", done}}.dump() + "\n";
        }
        default: return error_line("unsupported command");
    }
}

std::string Daemon::status_line() const {
    // e.g. "sim-sim0-s1 calibrating 0.6/1.0 s, 3 clients"
    std::string out;
    char buf[160];
    for (const auto& dp : devices_) {
        const BiasEstimate& e = dp->cal->estimate();
        const std::string_view state = dp->no_data ? "no-data" : to_string(e.state);
        std::snprintf(buf, sizeof buf, "%s%s %.*s %.1f/%.1f s", out.empty() ? "" : "; ", dp->id.c_str(), int(state.size()),
                      state.data(), std::min(e.still_s, e.calib_window_s), e.calib_window_s);
        out += buf;
    }
    std::snprintf(buf, sizeof buf, ", %zu client%s", server_->client_count(), server_->client_count() == 1 ? "" : "s");
    return out + buf;
}

bool Daemon::healthy() const {
    // Samples flowing from every live source, and the loop turning (we are in it).
    for (const auto& dp : devices_)
        if (!dp->ended && (dp->no_data || dp->last_arrival_ns == 0)) return false;
    return true;
}

int Daemon::run() {
    last_status_ = status_line();
    systemd::notify_ready(last_status_);  // every source open, the socket bound
    while (loop_.running())
        if (!loop_.run_once(1000)) {
            GYROD_LOG_ERROR("event loop failed: %s", std::strerror(errno));
            return 1;
        }
    systemd::notify_stopping();
    for (auto& d : devices_) persist(*d, "shutdown");
    writer_->flush();
    GYROD_LOG_INFO("state written: %" PRIu64 " writes, %" PRIu64 " errors", store_.writes(), store_.write_errors());
    return 0;
}

}  // namespace gyrod
