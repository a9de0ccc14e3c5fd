#include "daemon/daemon.h"

#include <sched.h>
#include <signal.h>
#include <sys/mman.h>
#include <sys/signalfd.h>
#include <sys/stat.h>
#include <sys/timerfd.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cinttypes>
#include <cmath>
#include <cstring>

#include "daemon/configuration.h"
#include "daemon/systemd.h"
#include "model/base/clock.h"
#include "model/base/file.h"
#include "model/base/text.h"

namespace gyrod {

Daemon::Daemon(DaemonOptions options, ConfigSource config, std::map<std::string, std::string> settings)
    : opt_(std::move(options)),
      config_(std::move(config)),
      settings_(std::move(settings)),
      log_("daemon", ""),
      store_(opt_.state.state_dir) {}

Daemon::~Daemon() = default;

Status Daemon::setup() {
    start_ns_ = monotonic_ns();
    if (auto st = setup_signals(); !st.ok()) return st;    // 1. event loop and signals
    if (auto st = setup_state_dir(); !st.ok()) return st;  // 2. state directory, its lock and writer
    load_cnn();                                            // 3. the CNN for the first still window
    if (auto st = add_configured_devices(); !st.ok())
        return st;                                      // 4. the sources (those there start now)
                                                        //    and the virtual devices over them
    setup_realtime();                                   // 5. SCHED_FIFO and locked memory
    if (auto st = setup_gpio(); !st.ok()) return st;    // 6. status LED, button, stationary input
    if (auto st = setup_server(); !st.ok()) return st;  // 7. the socket (bound or passed by systemd)
    return setup_tick();                                // 8. housekeeping, fast enough for the watchdog
}

Status Daemon::setup_signals() {
    if (auto st = loop_.init(); !st.ok()) return st;
    sigset_t mask;
    sigemptyset(&mask);
    sigaddset(&mask, SIGTERM);
    sigaddset(&mask, SIGINT);
    sigaddset(&mask, SIGHUP);
    sigprocmask(SIG_BLOCK, &mask, nullptr);
    ::signal(SIGPIPE, SIG_IGN);
    signal_fd_.reset(::signalfd(-1, &mask, SFD_NONBLOCK | SFD_CLOEXEC));
    if (!signal_fd_.valid()) return errno_error("signalfd", errno);
    return loop_.add(signal_fd_.get(), EPOLLIN, [this](uint32_t) { on_signal(); });
}

void Daemon::on_signal() {
    signalfd_siginfo si{};
    while (::read(signal_fd_.get(), &si, sizeof si) == sizeof si) {
        if (si.ssi_signo == SIGHUP) {
            reload("SIGHUP", -1);
            continue;
        }
        log_.notice("signal %u: shutting down", si.ssi_signo);
        loop_.stop();
    }
}

Status Daemon::setup_state_dir() {
    writer_ = std::make_unique<StateWriter>(store_, opt_.state.write_retry_interval_s);
    config_worker_ = std::make_unique<Worker>();
    if (::mkdir(opt_.state.state_dir.c_str(), 0700) != 0 && errno != EEXIST) {
        log_.warn("state dir %s: %s; serving without persistence", opt_.state.state_dir.c_str(), std::strerror(errno));
        return Ok{};
    }
    if (auto st = store_.check_dir(); !st.ok()) {
        log_.error("%s; serving without persistence", st.error().message.c_str());
        return Ok{};
    }
    // One gyrod per state dir: two would overwrite each other's calibrations.
    auto lock = lock_state_dir(opt_.state.state_dir);
    if (!lock.ok()) return lock.error();
    state_lock_ = std::move(*lock);
    return Ok{};
}

namespace {
// prefix/sbin/gyrod finds prefix/share/gyrod/, as build/daemon/gyrod finds build/share/gyrod/.
std::string default_weights_path() { return data_file_beside_binary(GYROD_WEIGHTS_BESIDE, GYROD_WEIGHTS_INSTALLED); }
}  // namespace

// Without usable weights, the classical estimator serves alone.
void Daemon::load_cnn() {
    if (!opt_.use_cnn) return;
    std::string path = opt_.cnn_weights;
    if (path.empty()) path = default_weights_path();
    auto text = read_file(path, kMaxWeightFileBytes, "weight file");
    auto m = text.ok() ? CnnModel::parse(*text, path) : Result<CnnModel>(text.error());
    if (!m.ok()) {
        log_.error("CNN weights not usable: %s; falling back to the classical estimator", m.error().message.c_str());
        return;
    }
    cnn_ = std::make_unique<CnnModel>(std::move(*m));
    log_.info("CNN weights %s (trained %s, seed %llu)", path.c_str(), cnn_->metadata().created.c_str(),
              (unsigned long long)cnn_->metadata().seed);
}

// A configuration that does not check (check_configuration) is fatal at
// startup; a device that is not there yet is not.
Status Daemon::add_configured_devices() {
    auto conf = check_configuration(opt_);
    if (!conf.ok()) return conf.error();
    for (size_t i = 0; i < opt_.sources.size(); ++i) add_device(opt_.sources[i], std::move(conf->sources[i]));
    const int64_t now = monotonic_ns();
    for (auto& d : devices_) start_device(*d, now);
    for (VirtualSpec& spec : conf->virtuals) {
        virtuals_.push_back(std::make_unique<VirtualDevice>(next_index_++, std::move(spec), opt_.array));
        VirtualDevice& v = *virtuals_.back();
        v.log.info("virtual device over %zu members", v.spec.members.size());
    }
    link_virtual_devices(devices_, virtuals_);
    return Ok{};
}

VirtualDevice* Daemon::find_virtual(const std::string& id) {
    for (auto& v : virtuals_)
        if (v->id == id) return v.get();
    return nullptr;
}

void Daemon::setup_realtime() {
    if (opt_.rt_priority <= 0) return;
    sched_param sp{};
    sp.sched_priority = opt_.rt_priority;
    if (::sched_setscheduler(0, SCHED_FIFO, &sp) != 0)
        log_.error(
            "--rt-priority %d: SCHED_FIFO not permitted (%s); needs CAP_SYS_NICE or "
            "CPUSchedulingPolicy=fifo in the unit; running without it",
            opt_.rt_priority, std::strerror(errno));
    else
        log_.info("real time: SCHED_FIFO priority %d", opt_.rt_priority);
    if (::mlockall(MCL_CURRENT | MCL_FUTURE) != 0)
        log_.error("mlockall: %s (needs CAP_IPC_LOCK or LimitMEMLOCK=infinity); running without it",
                   std::strerror(errno));
}

Status Daemon::setup_gpio() {
    if (opt_.gpio.led.empty() && opt_.gpio.button.empty() && opt_.gpio.stationary.empty()) return Ok{};
    const Logger gpio_log("gpio");
    gpio_access_ = make_libgpiod_access("gyrod");
    gpio_ = std::make_unique<GpioController>(opt_.gpio, *gpio_access_);
    std::vector<std::string> warnings;
    if (auto st = gpio_->open(warnings); !st.ok()) return st;
    for (const auto& w : warnings) gpio_log.error("%s", w.c_str());
    if (gpio_->button_fd() >= 0)
        if (auto st = loop_.add(gpio_->button_fd(), EPOLLIN,
                                [this, gpio_log](uint32_t) {
                                    if (!gpio_->on_button()) return;
                                    gpio_log.notice("recalibrate button pressed: recalibration requested");
                                    for (auto& d : devices_)
                                        if (d->cal) d->cal->recalibrate();
                                });
            !st.ok())
            return st;
    auto apply_hint = [this, gpio_log] {
        if (auto hint = gpio_->stationary_hint_now()) {
            stationary_hint_ = *hint;
            for (auto& d : devices_)
                if (d->cal) d->cal->set_stationary_hint(*hint);
            gpio_log.info("stationary input %s: calibration %s", *hint > 0 ? "asserted" : "released",
                          *hint > 0 ? "allowed, platform declared still" : "not allowed");
        }
    };
    apply_hint();  // the level at start
    if (gpio_->stationary_fd() >= 0)
        return loop_.add(gpio_->stationary_fd(), EPOLLIN, [apply_hint](uint32_t) { apply_hint(); });
    return Ok{};
}

Status Daemon::setup_server() {
    server_ = std::make_unique<Server>(
        opt_.server, loop_, [this](const Request& r, const ClientInfo& who) { return handle_request(r, who); });
    for (const auto& d : devices_) server_->set_device(d->index, d->id);
    for (const auto& v : virtuals_) server_->set_device(v->index, v->id);
    update_max_rate();
    std::string sd_error;
    const int passed = systemd::take_listen_fd(opt_.server.systemd_socket_name, sd_error);
    if (!sd_error.empty()) log_.warn("socket activation: %s", sd_error.c_str());
    if (passed >= 0) {
        if (auto st = server_->adopt(passed); !st.ok()) return st;
        log_.info("serving on the socket systemd passed (fd %d)", passed);
    } else {
        if (auto st = server_->listen(); !st.ok()) return st;
        log_.info("serving on %s", opt_.server.socket_path.c_str());
    }
    watchdog_us_ = systemd::watchdog_interval_us();
    if (watchdog_us_ > 0) log_.info("systemd watchdog every %.1f s", double(watchdog_us_) * 1e-6);
    return Ok{};
}

Status Daemon::setup_tick() {
    tick_fd_.reset(::timerfd_create(CLOCK_MONOTONIC, TFD_NONBLOCK | TFD_CLOEXEC));
    if (!tick_fd_.valid()) return errno_error("timerfd_create", errno);
    double tick_s = opt_.housekeeping_period_s;
    if (watchdog_us_ > 0) tick_s = std::min(tick_s, double(watchdog_us_) * 1e-6 / 4);
    const auto tick_ns = std::max<int64_t>(int64_t(tick_s * 1e9), 1'000'000);
    itimerspec its{};
    its.it_interval.tv_sec = time_t(tick_ns / kNsPerSecond);
    its.it_interval.tv_nsec = long(tick_ns % kNsPerSecond);
    its.it_value = its.it_interval;
    ::timerfd_settime(tick_fd_.get(), 0, &its, nullptr);
    return loop_.add(tick_fd_.get(), EPOLLIN, [this](uint32_t) {
        uint64_t exp;
        (void)!::read(tick_fd_.get(), &exp, sizeof exp);
        on_tick();
    });
}

// --- A device's life --------------------------------------------------------

Device& Daemon::add_device(const std::string& uri, std::unique_ptr<Source> source) {
    devices_.push_back(std::make_unique<Device>(next_index_++, uri, std::move(source)));
    Device& d = *devices_.back();
    if (server_) server_->set_device(d.index, d.id);
    return d;
}

void Daemon::start_device(Device& d, int64_t now) {
    if (!d.start(now)) return;
    watch_source(d);
}

void Daemon::watch_source(Device& d) {
    Device* raw = &d;
    d.reading_paused = false;
    if (d.source->fd() >= 0)
        if (auto st = loop_.add(d.source->fd(), EPOLLIN, [this, raw](uint32_t) { on_source(*raw); }); !st.ok())
            d.log.error("%s", st.error().message.c_str());
}

// At the first sample: the id and rate are final, so the state file is read,
// on the state writer's thread (never on the loop), and the calibrator made
// when it has come (state_loaded). Samples wait in `held` meanwhile.
void Daemon::attach_calibration(Device& d) {
    const std::string id = normalize_device_id(d.source->device_id());
    if (id != d.id) {
        if (find_device(id)) {
            d.log.error("is the same device as %s (id %s); stopping it", d.uri.c_str(), id.c_str());
            stop_device(d, "duplicate");
            d.refuse_start("the same device id as another source: " + id);
            return;
        }
        d.set_id(id);
        if (server_) server_->set_device(d.index, id);
    }
    const double rate = d.source->rate_hz() > 0 ? d.source->rate_hz() : 100.0;
    const uint64_t ticket = ++state_load_tickets_;
    d.begin_state_load(ticket, std::clamp(size_t(rate * opt_.state.load_hold_s), size_t(64), size_t(1) << 16),
                       std::min(size_t(std::max(0.0, rate * opt_.state.late_prior_s)), size_t(1) << 17),
                       monotonic_ns());
    request_state_load(d, ticket);
}

// The device's state file, read on the writer's thread; the result comes to state_loaded.
void Daemon::request_state_load(Device& d, uint64_t ticket) {
    writer_->post([this, index = d.index, ticket, id = d.id, legacy = d.source->legacy_ids()] {
        auto lr = std::make_shared<LoadResult>(store_.load(id));
        // State files kept under an id an earlier gyrod gave this device move to its id now.
        for (const std::string& old : legacy) {
            if (lr->state || lr->corrupt || lr->unreadable) break;
            if (LoadResult m = store_.migrate(old, id); m.state || !m.message.empty()) *lr = std::move(m);
        }
        loop_.post([this, index, ticket, lr] { state_loaded(index, ticket, std::move(*lr)); });
    });
}

void Daemon::state_loaded(int index, uint64_t ticket, LoadResult lr) {
    auto it = std::find_if(devices_.begin(), devices_.end(), [index](const auto& d) { return d->index == index; });
    if (it == devices_.end() || !(*it)->end_state_load(ticket)) return;  // removed or restarted meanwhile
    Device& d = **it;
    if (lr.unreadable) {
        // Calibrating without it beats waiting, but a write would replace the
        // history it holds: the read stays pending (no writes) and is tried again.
        const double retry_s = opt_.state.write_retry_interval_s;
        d.log.error(
            "%s; calibrating without the stored prior, the state file is not written over, read again in %.0f s",
            lr.message.c_str(), retry_s);
        d.state_load_ticket = ++state_load_tickets_;
        d.state_reread_ns = monotonic_ns() + int64_t(retry_s * 1e9);
        if (!d.cal) start_calibrating(d, std::nullopt);
        return;
    }
    if (lr.corrupt)
        d.log.error("%s; starting without a prior", lr.message.c_str());
    else
        d.log.info("%s", lr.message.c_str());
    if (d.cal) {  // the hold filled first: calibrating without the prior
        if (lr.state && d.since_power_up_whole && !d.since_power_up.empty()) {
            calibrate_again_with_prior(d, std::move(*lr.state));
        } else {
            if (lr.state) d.record->restore(std::move(*lr.state));
            d.log.notice(
                "the stored state came after calibration began; its history is kept, this boot's prior was none");
        }
        d.drop_late_prior_samples();
        return;
    }
    start_calibrating(d, std::move(lr.state));
    d.drop_late_prior_samples();
}

// The state came after the hold, while this boot's samples are still kept:
// a calibrator with the prior takes them all again, as if it had come in
// time. Not served again: clients have had those samples' rates.
void Daemon::calibrate_again_with_prior(Device& d, DeviceState stored_state) {
    const size_t n = d.since_power_up.size();
    calibrate_from(d, std::move(stored_state));
    for (const Sample& s : d.since_power_up)
        if (d.cal->update(s)) d.record->on_update(d.cal->estimate(), d.cal->take_calibration_done());
    const BiasEstimate& e = d.cal->estimate();
    d.log.notice(
        "the stored state came after calibration began; calibrated again from power-up with its prior (%zu "
        "samples, %.1f s)",
        n, double(d.since_power_up.back().t_ns - d.since_power_up.front().t_ns) * 1e-9);
    log_estimate(d, e, d.last_arrival_ns);
    server_->notify_watchers(d.index, device_line(d.id, d.served_state(), "calibrated again with the stored prior"));
}

// The calibrator from the stored state, then the samples that waited for it.
void Daemon::start_calibrating(Device& d, std::optional<DeviceState> stored_state) {
    calibrate_from(d, std::move(stored_state));
    update_max_rate();
    server_->notify_watchers(d.index, device_line(d.id, d.served_state(), "data flowing"));
    for (const Sample& s : d.held) calibrate_and_serve(d, s);
    d.held.clear();
    server_->flush();
    if (d.reading_paused && d.started) watch_source(d);
}

// A fresh record and calibrator from a stored state (or none): at the first
// sample, and when an operator forgets or imports the state.
void Daemon::calibrate_from(Device& d, std::optional<DeviceState> stored_state) {
    d.record = std::make_unique<CalibrationRecord>(d.id, opt_.state.history_boots);
    if (stored_state) d.record->restore(std::move(*stored_state));
    PriorOptions po;
    po.default_repeatability_rad_s = opt_.state.default_repeatability_rad_s;
    po.spread_flat_below_noise = opt_.state.spread_flat_below_noise;
    const BiasPrior prior = d.record->prior(po, unix_now_s());
    const double rate = d.source->rate_hz() > 0 ? d.source->rate_hz() : 100.0;
    const DeviceState* stored = d.record->stored() ? &*d.record->stored() : nullptr;
    d.cal = std::make_unique<Calibrator>(calibrator_options_for(opt_, d.source->noise(), rate, stored), rate, prior,
                                         cnn_.get());
    d.cal->set_stationary_hint(stationary_hint_);
    apply_array_veto(d);
    d.last_state = d.cal->estimate().state;
    if (prior.valid)
        d.log.info("prior bias [%.6f %.6f %.6f] rad/s sigma [%.6f %.6f %.6f] from %zu boots", prior.bias_rad_s.x(),
                   prior.bias_rad_s.y(), prior.bias_rad_s.z(), prior.sigma_rad_s.x(), prior.sigma_rad_s.y(),
                   prior.sigma_rad_s.z(), stored->history.size());
    d.log.info("calibrating at %.1f Hz", rate);
}

// Persists what it learned, then closes the source; a start may follow.
void Daemon::stop_device(Device& d, const char* why) {
    if (d.cal) persist(d, why);
    if (d.started && d.source && d.source->fd() >= 0 && !d.reading_paused) loop_.remove(d.source->fd());
    d.stopped();
}

void Daemon::update_max_rate() {
    double max_rate = 1;
    for (const auto& d : devices_)
        if (d->source && d->started) max_rate = std::max(max_rate, d->source->rate_hz());
    if (server_) server_->set_max_rate(max_rate > 1 ? max_rate : 1000.0);  // unknown yet: room for a fast one
}

// --- The sample path: no allocation, no blocking, no disk. -------------------

void Daemon::on_source(Device& d) {
    // Bounded work per wake-up so one fast source cannot starve the rest.
    for (int round = 0; round < 4; ++round) {
        if (d.holding() && !d.hold_has_room()) {
            // A replay faster than the state file: it waits, unread, until the state has come.
            loop_.remove(d.source->fd());
            d.reading_paused = true;
            return;
        }
        auto r = d.source->read(d.batch);
        if (!r.ok()) return on_source_error(d, r.error());
        const size_t n = *r;
        if (n == 0) break;
        on_data_arrived(d, monotonic_ns());
        if (!d.cal && !d.state_loading()) return;  // stopped: a duplicate device
        for (size_t i = 0; i < n; ++i) on_sample(d, d.batch[i]);
        server_->flush();
        if (n < d.batch.size()) break;
    }
}

void Daemon::on_source_error(Device& d, const Error& e) {
    if (e.code == ENODATA) {  // a replay ended
        loop_.remove(d.source->fd());
        if (d.replay_ended(e.message)) server_->notify_watchers(d.index, device_line(d.id, "ended", e.message));
        return;
    }
    d.read_failed(e.message);
}

void Daemon::on_data_arrived(Device& d, int64_t now_ns) {
    if (!d.cal && !d.state_loading()) {
        attach_calibration(d);
        if (!d.state_loading()) return;  // stopped: a duplicate device
    }
    if (d.data_arrived(now_ns))
        server_->notify_watchers(d.index, device_line(d.id, d.served_state(), "data flowing again"));
}

void Daemon::on_sample(Device& d, const Sample& s) {
    server_->publish_sample(d.index, s);  // what arrived, rejected or not (gyroctl record)
    if (d.cal) return calibrate_and_serve(d, s);
    d.hold(s);  // room for a batch was checked before the read: no allocation
}

void Daemon::calibrate_and_serve(Device& d, const Sample& s) {
    if (!d.stats.count(s, opt_.max_abs_rate_rad_s)) return;
    if (d.state_loading()) d.keep_for_late_prior(s);  // room reserved: no allocation
    Calibrator& cal = *d.cal;
    if (cal.update(s)) {
        const BiasEstimate& e = cal.estimate();
        const bool now_calibrated = e.state == CalState::Calibrated && d.last_state != CalState::Calibrated;
        log_estimate(d, e, d.last_arrival_ns);
        const bool done = cal.take_calibration_done();
        if (done || now_calibrated) d.calibrated_at_ns = d.last_arrival_ns;
        // Persisted on the tick, never on the sample path.
        d.record->on_update(e, done);
    }
    const BiasEstimate& e = cal.estimate();
    if (e.rejected != d.rejected_logged && (e.rejected & (e.rejected - 1)) == 0)  // 1, 2, 4, 8, ...
        d.log.warn("rejected %" PRIu64 " non-finite or absurd (> %.3f rad/s) bias measurements", e.rejected,
                   opt_.calibrator.max_abs_bias_rad_s);
    d.rejected_logged = e.rejected;
    // Whatever the bias, no corrected rate beyond the sensor's range leaves gyrod.
    if ((s.gyro_rad_s - e.bias_rad_s).cwiseAbs().maxCoeff() > opt_.max_abs_rate_rad_s) return d.stats.count_absurd();
    RateInput rate;
    rate.device_json = d.id_json;
    rate.frame_json = d.frame_json;
    rate.seq = s.seq;
    rate.t_ns = s.t_ns;
    rate.raw_rad_s = s.gyro_rad_s;
    rate.noise_rad_s = cal.detector().gyro_noise_rad_s();
    rate.has_accel = s.has_accel && s.accel_current;  // finite: the door checked
    rate.accel_m_s2 = s.accel_m_s2;
    rate.has_temp = s.has_temp;
    rate.temp_c = s.temp_c;
    server_->publish(d.index, make_rate_record(rate, e));
    for (auto& [v, member] : d.arrays)
        v->on_member_sample(member, s, e, cal.last_decision(), d.last_arrival_ns, *server_);
}

// Calibration steps are logged at info. Changes into moving or tracking repeat
// as long as the platform moves: at info one line per 10 s, with a count of
// the others, which go to debug.
void Daemon::log_estimate(Device& d, const BiasEstimate& e, int64_t now_ns) {
    if (e.state == d.last_state) return;
    const std::string_view from = to_string(d.last_state), to = to_string(e.state);
    d.last_state = e.state;
    char line[256];
    std::snprintf(line, sizeof line, "%.*s -> %.*s (bias [%.6f %.6f %.6f] rad/s, sigma %.2g, still %.2f s)",
                  int(from.size()), from.data(), int(to.size()), to.data(), e.bias_rad_s.x(), e.bias_rad_s.y(),
                  e.bias_rad_s.z(), e.sigma_rad_s.maxCoeff(), e.still_s);
    if (e.state != CalState::Moving && e.state != CalState::Tracking) return d.log.info("%s", line);
    uint64_t held = 0;
    if (!d.motion_log.should_log(now_ns, held)) return d.log.debug("%s", line);
    if (held == 0) return d.log.info("%s", line);
    d.log.info("%s; %" PRIu64 " moving/tracking changes since the last such line", line, held);
}

// --- Housekeeping ----------------------------------------------------------

void Daemon::persist(Device& d, const char* why) {
    // A forget or import decides the file now; while the stored state is read, a write would lose its history.
    if (!d.cal || !d.record || d.state_op_pending || d.state_loading()) return;
    auto s = d.record->next_state(d.boot_calibration(unix_now_s()), monotonic_ns());
    if (!s) return;
    writer_->submit(std::move(*s));  // written (temp, fsync, rename) on the writer thread
    d.log.info("state queued for writing (%s), %" PRIu64 " writes so far", why, store_.writes());
}

void Daemon::check_liveness(Device& d, int64_t now) {
    if (!d.lost_data(now, opt_.no_data_timeout_s)) return;
    const SourceHealth h = d.health();
    server_->notify_watchers(
        d.index, device_line(d.id, d.served_state(), h.last_error.empty() || h.connected ? "no data" : h.last_error));
}

void Daemon::on_tick() {
    const int64_t now = monotonic_ns();
    for (auto& dp : devices_) {
        Device& d = *dp;
        d.appeared(now);
        if (d.start_due(now)) start_device(d, now);
        if (d.hold_overdue(now, opt_.state.load_hold_s)) {
            d.log.warn("the state file is not read after %.1f s; calibrating without the stored prior for now",
                       opt_.state.load_hold_s);
            start_calibrating(d, std::nullopt);
        }
        if (d.state_reread_ns != 0 && now >= d.state_reread_ns && d.state_loading() && d.source) {
            d.state_reread_ns = 0;
            request_state_load(d, d.state_load_ticket);
        }
        check_liveness(d, now);
        if (d.record)
            if (const char* why = d.record->due(now, opt_.state.min_write_interval_s)) persist(d, why);
    }
    server_->housekeeping(now);
    update_led(now);
    notify_systemd(now);
}

void Daemon::update_led(int64_t now) {
    if (!gpio_) return;
    // The LED follows the least calibrated device; any device without data, or
    // a state that cannot be saved, is a fault.
    CalState worst = CalState::Tracking;
    bool fault = writer_ && writer_->failing() > 0;
    for (const auto& dp : devices_) {
        const CalState s = dp->estimate().state;
        fault |= dp->no_data || !dp->cal;
        if (!is_calibrated(s)) worst = s;
    }
    gpio_->update_led(worst, fault, now);
}

// STATUS= when it changes; WATCHDOG=1 at half the interval, for as long as
// this loop turns: a device without data is a state, a wedged loop a restart.
void Daemon::notify_systemd(int64_t now) {
    if (std::string s = status_line(); s != last_status_) {
        last_status_ = std::move(s);
        systemd::notify_status(last_status_);
    }
    if (watchdog_us_ > 0 && now - last_watchdog_ns_ >= int64_t(watchdog_us_) * 500) {
        systemd::notify_watchdog();
        last_watchdog_ns_ = now;
    }
}

// --- Reload ----------------------------------------------------------------

// The file is read on the config worker, so a slow or frozen filesystem
// stalls no client and no watchdog. Requests that come while a read is under
// way are answered by the next read, which starts after it: each answer
// reflects the file as it was at its request or later.
void Daemon::reload(std::string origin, int client) {
    reload_waiting_.push_back({std::move(origin), client});
    if (!reload_reading_) start_reload_read();
}

void Daemon::start_reload_read() {
    reload_reading_ = true;
    auto asked = std::make_shared<std::vector<ReloadAsker>>(std::move(reload_waiting_));
    reload_waiting_.clear();
    config_worker_->post([this, asked, source = config_] {
        auto read = std::make_shared<ReadConfiguration>();
        read->startup = load_options(source, read->options, read->flags);
        loop_.post([this, asked, read] {
            std::string origin;
            for (const ReloadAsker& a : *asked) origin += (origin.empty() ? "" : ", ") + a.origin;
            const std::string line = apply_reload(origin, *read);
            for (const ReloadAsker& a : *asked)
                if (a.client >= 0) server_->reply(a.client, line);
            reload_reading_ = false;
            if (!reload_waiting_.empty()) start_reload_read();
        });
    });
}

std::string Daemon::apply_reload(const std::string& origin, ReadConfiguration& read) {
    const Startup& s = read.startup;
    DaemonOptions& fresh = read.options;
    const StartupFlags& flags = read.flags;
    std::string problem =
        s.run ? "" : std::string(trim(s.error.rfind("gyrod: ", 0) == 0 ? s.error.substr(7) : s.error));
    // The same check as at startup; virtual devices may also name the ids
    // that devices staying on learned from their hardware.
    std::vector<std::string> running_ids;
    for (const auto& d : devices_)
        if (std::find(fresh.sources.begin(), fresh.sources.end(), d->uri) != fresh.sources.end())
            running_ids.push_back(d->id);
    CheckedConfiguration checked;
    if (problem.empty()) {
        auto conf = check_configuration(fresh, running_ids);
        if (conf.ok())
            checked = std::move(*conf);
        else
            problem = conf.error().message;
    }
    if (!problem.empty()) {
        log_.error("reload (%s) refused: %s; the running configuration stays", origin.c_str(), problem.c_str());
        ++reloads_refused_;
        return error_line("reload refused: " + problem);
    }
    ++reloads_;
    ReloadReport report;
    report_settings(s.settings, report);
    // Live options into the running ones: applied at once, or to devices started from now on.
    for (const OptionRule& rule : option_rules())
        if (rule.on_reload == OnReload::Live && rule.apply) rule.apply(opt_, fresh);
    set_log_verbose(flags.verbose);
    set_log_debug_categories(flags.debug_categories);
    std::vector<VirtualSpec> virtual_specs = std::move(checked.virtuals);
    apply_sources(fresh.sources, std::move(checked), report);
    VirtualSet arrays{virtuals_, devices_, *server_, next_index_};
    reload_virtual_devices(arrays, std::move(virtual_specs), opt_.array, report);
    opt_.sources = fresh.sources;
    settings_ = s.settings;
    log_.notice("reload (%s): %zu added, %zu removed, %zu restarted, %zu unchanged%s", origin.c_str(),
                report.added.size(), report.removed.size(), report.restarted.size(), report.unchanged.size(),
                report.needs_restart.empty() ? "" : "; some settings take effect at the next start");
    return reload_line(report);
}

// Unchanged URIs keep their device (its calibration, clients and sequence);
// a URI naming the same device id differently restarts it; the rest come and go.
void Daemon::apply_sources(const std::vector<std::string>& uris, CheckedConfiguration checked, ReloadReport& report) {
    std::vector<std::unique_ptr<Source>>& fresh = checked.sources;
    std::vector<bool> used(uris.size(), false);
    auto find = [&](auto&& match) -> int {
        for (size_t j = 0; j < uris.size(); ++j)
            if (!used[j] && match(j)) return int(j);
        return -1;
    };
    std::vector<Device*> pending;
    for (auto& d : devices_) {
        const int j = find([&](size_t k) { return uris[k] == d->uri; });
        if (j >= 0) {
            used[size_t(j)] = true;
            report.unchanged.push_back(d->id);
        } else {
            pending.push_back(d.get());
        }
    }
    const int64_t now = monotonic_ns();
    for (Device* d : pending) {
        const int j = find([&](size_t k) { return checked.source_ids[k] == d->configured_id; });
        stop_device(*d, j >= 0 ? "restarted by a reload" : "removed by a reload");
        server_->notify_watchers(
            d->index, device_line(d->id, "no-data", j >= 0 ? "restarted by a reload" : "removed by a reload"));
        if (j < 0) {
            report.removed.push_back(d->id);
            server_->set_device(d->index, "");
            devices_.erase(std::find_if(devices_.begin(), devices_.end(), [d](const auto& p) { return p.get() == d; }));
            continue;
        }
        used[size_t(j)] = true;
        const int index = d->index;
        *d = Device(index, uris[size_t(j)], std::move(fresh[size_t(j)]));
        server_->set_device(index, d->id);
        report.restarted.push_back(d->id);
        start_device(*d, now);
    }
    for (size_t j = 0; j < uris.size(); ++j) {
        if (used[j]) continue;
        Device& d = add_device(uris[j], std::move(fresh[j]));
        report.added.push_back(d.id);
        start_device(d, now);
    }
    link_virtual_devices(devices_, virtuals_);  // no member left dangling before the virtual devices change
    update_max_rate();
}

// Options that cannot change under a running gyrod: each one a reload changes is reported.
void Daemon::report_settings(const std::map<std::string, std::string>& fresh, ReloadReport& report) {
    for (const OptionRule& rule : option_rules()) {
        if (rule.on_reload != OnReload::Restart) continue;
        const auto a = settings_.find(rule.key);
        const auto b = fresh.find(rule.key);
        const bool differ = (a == settings_.end()) != (b == fresh.end()) ||
                            (a != settings_.end() && b != fresh.end() && a->second != b->second);
        if (!differ) continue;
        report.needs_restart.push_back(rule.key);
        log_.warn("reload: %s changed; it takes effect when gyrod starts again", rule.key.c_str());
    }
}

// --- Requests --------------------------------------------------------------

Device* Daemon::find_device(const std::string& id) {
    for (auto& d : devices_)
        if (d->id == id) return d.get();
    return nullptr;
}

DaemonStatus Daemon::status(const std::string& only) const {
    DaemonStatus s;
    s.uptime_s = double(monotonic_ns() - start_ns_) * 1e-9;
    s.clients = server_->client_count();
    s.drops = server_->total_drops();
    s.state_writes = store_.writes();
    s.state_write_errors = store_.write_errors();
    s.state_unsaved_devices = writer_ ? writer_->failing() : 0;
    s.reloads = reloads_;
    s.reloads_refused = reloads_refused_;
    for (const auto& dp : devices_) {
        const Device& d = *dp;
        if (!only.empty() && only != d.id) continue;
        DeviceStatus ds;
        ds.summary = {d.id, d.uri, d.source ? d.source->rate_hz() : 0.0, d.index, d.frame()};
        ds.has_temp = d.stats.has_temp();
        ds.temp_c = d.stats.last_temp_c();
        ds.noise_density_rad_s_sqrt_hz = d.cal ? d.cal->detector().gyro_noise_density_rad_s_sqrt_hz() : 0;
        if (d.cal) {
            ds.bias_instability_rad_s = d.cal->sigma_floor_rad_s();
            ds.bias_instability_from = d.cal->bias_instability_learned()     ? "learned"
                                       : d.cal->bias_instability_rad_s() > 0 ? "told"
                                                                             : "assumed";
            ds.rrw_rad_s_sqrt_s = d.cal->rrw_rad_s_sqrt_s();
            ds.rrw_axes_rad_s_sqrt_s = d.cal->rrw_axes_rad_s_sqrt_s();
            ds.rrw_from = d.cal->rrw_learned() ? "learned" : d.cal->rrw_rad_s_sqrt_s() > 0 ? "told" : "none";
            auto& st = ds.settling;
            st.settle_s = d.cal->transient_settle_s();
            for (int a = 0; a < 3; ++a) st.transient_sigma_rad_s[a] = d.cal->transient_prior_sigma_rad_s(a);
            st.early_offset_probability = d.cal->early_offset_probability();
            st.offset_in_progress_probability = d.cal->offset_in_progress_probability();
            st.boots = d.cal->early_offset_boots();
            st.shape = d.cal->settling_shape_learned() ? "learned" : "exponential";
            st.profiles = d.cal->settling_profiles();
            st.shape_sigmas = d.cal->settling_shape_deviate();
            st.shape_possible = d.cal->settling_shape_possible();
        }
        ds.last_calibration_age_s = d.last_calibration_age_s(monotonic_ns(), unix_now_s());
        ds.rate_measured_hz = d.stats.rate_measured_hz();
        ds.state = d.served_state();
        ds.estimate = d.estimate();
        ds.has_estimate = d.cal != nullptr;
        ds.samples = d.stats.samples();
        ds.gaps = d.stats.gaps();
        ds.nonfinite = d.stats.nonfinite();
        ds.absurd = d.stats.absurd();
        ds.out_of_time = d.stats.out_of_time();
        ds.read_errors = d.stats.read_errors();
        ds.health = d.health();
        s.devices.push_back(std::move(ds));
    }
    for (const auto& v : virtuals_)
        if (only.empty() || only == v->id) s.devices.push_back(v->status());
    return s;
}

// The daemon's half of the request table (protocol.h, kCommands): one handler
// per command the server does not answer itself.
const std::pair<Command, Daemon::RequestMethod> Daemon::kHandlers[] = {
    {Command::Status, &Daemon::status_request},   {Command::Devices, &Daemon::devices_request},
    {Command::Recalibrate, &Daemon::recalibrate}, {Command::Reload, &Daemon::reload_request},
    {Command::State, &Daemon::stored_states},     {Command::Forget, &Daemon::forget},
    {Command::Import, &Daemon::import_state},
};

bool Daemon::handles(Command cmd) {
    for (const auto& h : kHandlers)
        if (h.first == cmd) return true;
    return false;
}

std::optional<std::string> Daemon::handle_request(const Request& r, const ClientInfo& who) {
    if (!r.device.empty() && !find_device(r.device)) {
        VirtualDevice* v = find_virtual(r.device);
        if (!v) return error_line("unknown device \"" + r.device + "\"");
        if (!spec_of(r.cmd).virtual_device_ok)
            return error_line("the virtual device " + r.device + " keeps no state: its members do");
    }
    for (const auto& [cmd, method] : kHandlers)
        if (cmd == r.cmd) return (this->*method)(r, who);
    return error_line("unsupported command");
}

std::optional<std::string> Daemon::status_request(const Request& r, const ClientInfo&) {
    return gyrod::status_line(status(r.device));
}

std::optional<std::string> Daemon::devices_request(const Request&, const ClientInfo&) {
    std::vector<DeviceSummary> list;
    for (const auto& d : devices_)
        list.push_back({d->id, d->uri, d->source ? d->source->rate_hz() : 0.0, d->index, d->frame()});
    for (const auto& v : virtuals_) list.push_back(v->summary());
    return devices_line(list);
}

std::optional<std::string> Daemon::reload_request(const Request&, const ClientInfo& who) {
    request_log_(monotonic_ns(), "reload requested by client %d (pid %d uid %u)", who.id, int(who.pid),
                 unsigned(who.uid));
    reload("client " + std::to_string(who.id), who.id);
    return std::nullopt;
}

std::optional<std::string> Daemon::recalibrate(const Request& r, const ClientInfo& who) {
    std::vector<std::string> done;
    const VirtualDevice* v = r.device.empty() ? nullptr : find_virtual(r.device);
    for (auto& d : devices_) {
        const bool member = v && std::find(v->members.begin(), v->members.end(), d.get()) != v->members.end();
        if ((!r.device.empty() && r.device != d->id && !member) || !d->cal) continue;
        d->cal->recalibrate();
        d->last_state = d->cal->estimate().state;
        request_log_(monotonic_ns(), "%s: recalibration requested by client %d (pid %d)", d->id.c_str(), who.id,
                     int(who.pid));
        done.push_back(d->id);
    }
    return recalibrate_line(done);
}

// --- Calibration state for operators (gyroctl state) -------------------------
// The disk work runs on the state writer's thread, after the writes already
// submitted; the answer comes back to the loop (EventLoop::post) and goes to
// the client then. Until it does, that client's next requests wait, and the
// device's own writes are held back, so they cannot undo a forget or import.

std::vector<Device*> Daemon::selected_devices(const std::string& id) {
    std::vector<Device*> out;
    for (auto& d : devices_)
        if (id.empty() || id == d->id) out.push_back(d.get());
    return out;
}

std::optional<std::string> Daemon::stored_states(const Request& r, const ClientInfo& who) {
    std::vector<std::string> ids;
    for (Device* d : selected_devices(r.device)) {
        // The newest, if this boot learned something since the last write.
        if (d->cal && d->record && d->record->changed_since_save(d->cal->estimate())) persist(*d, "state request");
        ids.push_back(d->id);
    }
    const int client = who.id;
    writer_->post([this, ids, client] {
        std::vector<StoredState> out;
        for (const std::string& id : ids) {
            StoredState st{id, store_.path_for(id), "", ""};
            LoadResult lr = store_.load(id);
            if (lr.state)
                st.state_json = state_object_json(*lr.state);
            else
                st.message = lr.message;
            out.push_back(std::move(st));
        }
        std::string line = state_line(out);
        loop_.post([this, client, line = std::move(line)] { server_->reply(client, line); });
    });
    return std::nullopt;
}

std::optional<std::string> Daemon::forget(const Request& r, const ClientInfo& who) {
    std::vector<std::string> ids;
    for (Device* d : selected_devices(r.device)) {
        d->state_op_pending = true;
        ids.push_back(d->id);
    }
    writer_->post([this, ids, who] {
        std::vector<StoredState> done;
        std::string error;
        for (const std::string& id : ids) {
            writer_->discard(id);
            auto aside = store_.forget(id);
            if (!aside.ok()) {
                error = aside.error().message;
                break;
            }
            done.push_back({id, *aside, "", ""});
        }
        loop_.post([this, ids, who, done = std::move(done), error = std::move(error)] {
            for (const std::string& id : ids)
                if (Device* d = find_device(id)) d->state_op_pending = false;
            for (const StoredState& f : done) {
                Device* d = find_device(f.device_id);
                if (!d) continue;
                // This boot's learning goes too: the sensor may have been swapped.
                if (d->cal) {
                    calibrate_from(*d, std::nullopt);
                    d->last_state = d->cal->estimate().state;
                }
                request_log_(monotonic_ns(), "%s: stored calibration forgotten by client %d (pid %d uid %u)%s%s",
                             d->id.c_str(), who.id, int(who.pid), unsigned(who.uid),
                             f.file.empty() ? "" : "; the old file is ", f.file.c_str());
            }
            server_->reply(who.id, error.empty() ? forget_line(done) : error_line(error));
        });
    });
    return std::nullopt;
}

std::optional<std::string> Daemon::import_state(const Request& r, const ClientInfo& who) {
    auto parsed = parse_state_import(r.state_json, opt_.calibrator.max_abs_bias_rad_s);
    if (!parsed.ok()) return error_line("import: " + parsed.error().message);
    DeviceState s = std::move(*parsed);
    if (!r.device.empty()) s.device_id = r.device;  // onto another device (a sensor moved boards)
    if (s.device_id.empty()) return error_line("import: the state names no device; give one");
    Device* d = find_device(s.device_id);
    if (!d) return error_line("import: unknown device \"" + s.device_id + "\"");
    const double now_s = unix_now_s();
    if (s.unix_s <= 0) s.unix_s = now_s;
    if (s.method.empty()) s.method = "import";
    if (s.history.empty())  // factory provisioning: one measured bias is one boot's worth of history
        s.history.push_back({s.bias_rad_s, s.sigma_rad_s, s.temp_c, s.has_temp, s.unix_s, s.still_s});
    d->state_op_pending = true;
    writer_->post([this, s = std::move(s), who]() mutable {
        writer_->discard(s.device_id);
        Status saved = store_.save(s);
        loop_.post([this, s = std::move(s), who, saved = std::move(saved)] {
            Device* d = find_device(s.device_id);
            if (d) d->state_op_pending = false;
            if (!saved.ok()) return server_->reply(who.id, error_line("import: " + saved.error().message));
            if (d && d->cal) {
                calibrate_from(*d, s);
                d->last_state = d->cal->estimate().state;
            }
            request_log_(
                monotonic_ns(),
                "%s: calibration imported by client %d (pid %d uid %u): bias [%.6f %.6f %.6f] rad/s, %zu boots",
                s.device_id.c_str(), who.id, int(who.pid), unsigned(who.uid), s.bias_rad_s.x(), s.bias_rad_s.y(),
                s.bias_rad_s.z(), s.history.size());
            server_->reply(who.id, import_line({s.device_id, store_.path_for(s.device_id), state_object_json(s), ""}));
        });
    });
    return std::nullopt;
}

std::string Daemon::status_line() const {
    // e.g. "sim-sim0-s1 calibrating 0.6/1.0 s, 3 clients"
    std::string out;
    char buf[64];
    for (const auto& dp : devices_) {
        const BiasEstimate e = dp->estimate();
        std::snprintf(buf, sizeof buf, " %.1f/%.1f s", std::min(e.still_s, e.calib_window_s), e.calib_window_s);
        out += (out.empty() ? "" : "; ") + dp->id + " " + std::string(dp->served_state()) + buf;
    }
    std::snprintf(buf, sizeof buf, ", %zu client%s", server_->client_count(), server_->client_count() == 1 ? "" : "s");
    return out + buf;
}

int Daemon::run() {
    last_status_ = status_line();
    systemd::notify_ready(last_status_);  // the configuration is valid and the socket bound
    while (loop_.running())
        if (!loop_.run_once(1000)) {
            log_.error("event loop failed: %s", std::strerror(errno));
            return 1;
        }
    systemd::notify_stopping();
    for (auto& d : devices_) persist(*d, "shutdown");
    writer_->flush();
    log_.info("state written: %" PRIu64 " writes, %" PRIu64 " errors", store_.writes(), store_.write_errors());
    return 0;
}

}  // namespace gyrod
