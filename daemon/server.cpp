#include "daemon/server.h"

#include <fcntl.h>
#include <grp.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/uio.h>
#include <sys/un.h>

#include <gyrod/binary_record.h>
#include <algorithm>
#include <cerrno>
#include <cinttypes>
#include <cmath>
#include <cstring>

#include "model/base/clock.h"
#include "model/base/log.h"

namespace gyrod {

namespace {
const Logger logger("server");
constexpr size_t kMinQueueRecords = 16;
constexpr size_t kMaxRequestBytesPerWake = 64 * 1024;  // a client streaming one endless line yields too
constexpr double kConnectionLogInterval_s = 10.0;
size_t pending_reply_bytes(const std::string& ctrl, size_t off) { return ctrl.size() - off; }
// Lines that a client can cause, one cause each: at most one a 10 s at their level.
LimitedLog refused_log(logger, LogLevel::Warning), accept_log(logger, LogLevel::Error),
    cut_log(logger, LogLevel::Notice), memory_log(logger, LogLevel::Error), fit_log(logger, LogLevel::Error);

Result<sockaddr_un> unix_address(const std::string& path) {
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    if (path.size() >= sizeof addr.sun_path) return make_error(ENAMETOOLONG, "socket path too long: " + path);
    std::memcpy(addr.sun_path, path.c_str(), path.size() + 1);
    return addr;
}

// What is at the socket path now: nothing, a stale socket (safe to replace),
// a live gyrod, or something that is not ours to remove.
Status check_socket_path(const std::string& path, const sockaddr_un& addr) {
    struct stat st {};
    if (::lstat(path.c_str(), &st) != 0) return errno == ENOENT ? Status(Ok{}) : errno_error(path, errno);
    if (!S_ISSOCK(st.st_mode))
        return make_error(EEXIST, path + ": exists and is not a socket; refusing to replace it (--socket)");
    UniqueFd probe(::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0));
    if (::connect(probe.get(), reinterpret_cast<const sockaddr*>(&addr), sizeof addr) == 0)
        return make_error(EADDRINUSE, path + ": another gyrod is serving this socket");
    if (::unlink(path.c_str()) != 0 && errno != ENOENT) return errno_error(path + ": removing the stale socket", errno);
    logger.notice("%s: replaced a stale socket", path.c_str());
    return Ok{};
}
}  // namespace

struct Server::Client {
    explicit Client(ChunkPool& pool) : queue(pool) {}
    UniqueFd fd;
    ClientInfo info;
    std::string in;           // partial request line
    bool discarding = false;  // inside an over-long line
    std::string ctrl;         // replies, sent before queued records
    size_t ctrl_off = 0;
    bool awaiting_reply = false;        // a deferred answer is due: requests wait unread
    int64_t replies_full_since_ns = 0;  // max_reply_bytes unread since
    RecordQueue queue;
    bool watching = false;
    int device = -1;  // -1 = all
    bool raw = false;
    bool binary = false;          // fixed little-endian records instead of JSON lines
    bool samples = false;         // SAMPLE lines (what the source delivered) instead of RATE
    int binary_version = 1;       // 1: 96 bytes, 2: 160 (the whole IMU)
    int64_t decim_period_ns = 0;  // 0 = every sample
    struct Decim {
        Vec3 gyro = Vec3::Zero(), raw = Vec3::Zero(), bias = Vec3::Zero(), accel = Vec3::Zero();
        double temp_c = 0;
        int n = 0, n_accel = 0, n_temp = 0;
        int64_t start_ns = 0, last_ns = 0;
    };
    std::vector<Decim> decim;
    uint64_t drops = 0;
    int64_t full_since_ns = 0;
    int64_t last_active_ns = 0;              // connect, request or watch
    bool peer_closed = false;                // the client closed its sending side
    bool want_in = true;                     // false once the peer closed its side
    uint32_t events = EPOLLIN | EPOLLRDHUP;  // as registered with the loop
    bool dead = false;
};

Server::Server(const ServerOptions& options, EventLoop& loop, RequestHandler handler, ClockReader clock)
    : opt_(options), loop_(loop), handler_(std::move(handler)), clock_(options.clock_step_s, clock) {
    clock_.update();
}

Server::~Server() {
    if (listen_fd_.valid() && listen_paused_ns_ == 0) loop_.remove(listen_fd_.get());
    if (!own_socket_file_) return;
    // Only the socket we made: not a file someone put there since.
    struct stat st {};
    if (::lstat(opt_.socket_path.c_str(), &st) == 0 && S_ISSOCK(st.st_mode) && st.st_dev == socket_dev_ &&
        st.st_ino == socket_ino_)
        ::unlink(opt_.socket_path.c_str());
}

// Binds and sets up the socket under a private name beside the path, then
// links it into place: the path appears only once it accepts, so a client
// that sees it can connect, and a gyrod that bound the path meanwhile is never
// replaced (the link fails instead).
Status Server::listen() {
    auto addr = unix_address(opt_.socket_path);
    if (!addr.ok()) return addr.error();
    UniqueFd fd(::socket(AF_UNIX, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0));
    if (!fd.valid()) return errno_error("socket", errno);
    if (auto st = check_socket_path(opt_.socket_path, *addr); !st.ok()) return st;
    const std::string staging = opt_.socket_path + ".~" + std::to_string(::getpid());
    auto staging_addr = unix_address(staging);
    const bool staged = staging_addr.ok();  // else in place: a path this long has no room for the suffix
    const std::string& bound = staged ? staging : opt_.socket_path;
    struct stat st {};
    if (staged && ::lstat(staging.c_str(), &st) == 0 && S_ISSOCK(st.st_mode))
        ::unlink(staging.c_str());  // left by a killed process that had this pid
    const sockaddr_un& bind_addr = staged ? *staging_addr : *addr;
    if (::bind(fd.get(), reinterpret_cast<const sockaddr*>(&bind_addr), sizeof bind_addr) != 0)
        return errno_error(opt_.socket_path + ": bind", errno);
    auto fail = [&](Status status) {
        ::unlink(bound.c_str());
        return status;
    };
    if (::chmod(bound.c_str(), opt_.socket_mode) != 0)
        logger.warn("%s: chmod: %s", opt_.socket_path.c_str(), std::strerror(errno));
    if (!opt_.socket_group.empty()) {
        const group* g = ::getgrnam(opt_.socket_group.c_str());
        if (!g) return fail(make_error(ENOENT, "socket group '" + opt_.socket_group + "' does not exist"));
        if (::chown(bound.c_str(), uid_t(-1), g->gr_gid) != 0)
            return fail(errno_error(opt_.socket_path + ": chown to group " + opt_.socket_group, errno));
    }
    if (::listen(fd.get(), 64) != 0) return fail(errno_error("listen", errno));
    if (staged) {
        // link() fails with EEXIST where the path is taken, on every filesystem that has sockets.
        if (::link(staging.c_str(), opt_.socket_path.c_str()) != 0) {
            const int err = errno;
            return fail(err == EEXIST ? make_error(EADDRINUSE, opt_.socket_path + ": another gyrod bound it meanwhile")
                                      : errno_error(opt_.socket_path + ": link", err));
        }
        ::unlink(staging.c_str());
    }
    own_socket_file_ = true;
    if (::lstat(opt_.socket_path.c_str(), &st) == 0) {
        socket_dev_ = st.st_dev;
        socket_ino_ = st.st_ino;
    }
    return adopt(fd.release());
}

Status Server::adopt(int listen_fd) {
    listen_fd_.reset(listen_fd);
    // systemd passes it blocking; accept() runs until EAGAIN, so it must not block.
    const int flags = ::fcntl(listen_fd, F_GETFL);
    if (flags < 0 || ::fcntl(listen_fd, F_SETFL, flags | O_NONBLOCK) != 0)
        return errno_error("passed socket: fcntl", errno);
    ::fcntl(listen_fd, F_SETFD, FD_CLOEXEC);
    spare_fd_.reset(::open("/dev/null", O_RDONLY | O_CLOEXEC));
    pool_.set_max_chunks(std::max<size_t>(1, opt_.max_queue_memory_bytes / sizeof(ChunkPool::Chunk)));
    return loop_.add(listen_fd_.get(), EPOLLIN, [this](uint32_t) { on_accept(); });
}

void Server::set_device(int index, const std::string& id) {
    if (index < 0) return;
    if (size_t(index) >= device_ids_.size()) device_ids_.resize(size_t(index) + 1);
    device_ids_[size_t(index)] = id;
    if (size_t(index) >= device_json_.size()) device_json_.resize(size_t(index) + 1);
    device_json_[size_t(index)] = json_quote(id);
}

void Server::set_max_rate(double rate_hz) { max_rate_hz_ = std::max(1.0, rate_hz); }

size_t Server::queue_records() const {
    const double want = std::ceil(opt_.client_queue_s * max_rate_hz_);
    return size_t(std::clamp(want, double(kMinQueueRecords), double(std::max<int>(opt_.max_queue_slots, 16))));
}

size_t Server::client_count() const {
    size_t n = 0;
    for (const auto& c : clients_) n += c->dead ? 0 : 1;
    return n;
}

void Server::wanted_formats(int device, bool& plain, bool& raw) const {
    plain = raw = false;
    for (const auto& c : clients_) {
        if (c->dead || !c->watching || (c->device >= 0 && c->device != device)) continue;
        if (c->samples || c->binary || c->decim_period_ns != 0) continue;  // formatted per client, or no RATE
        (c->raw ? raw : plain) = true;
    }
}

void Server::on_accept() {
    const int64_t now = monotonic_ns();
    for (int i = 0; i < std::max(1, opt_.accepts_per_wake); ++i) {
        UniqueFd fd(::accept4(listen_fd_.get(), nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC));
        if (!fd.valid()) {
            if (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR) on_accept_error(errno, now);
            break;
        }
        if (client_count() >= size_t(opt_.max_clients) && !make_room(now)) {
            const std::string e = error_line("too many clients (max " + std::to_string(opt_.max_clients) + ")");
            (void)!::send(fd.get(), e.data(), e.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
            refused_log(now, "refused a client: %d clients already", opt_.max_clients);
            continue;
        }
        try {
            add_client(std::move(fd));
        } catch (const std::bad_alloc&) { memory_log(now, "out of memory: a new client turned away"); }
    }
    reap();
}

// Out of descriptors, the listener stays readable and would wake the loop at
// once, forever: the spare descriptor makes room to accept that client and
// close it; without one the listener leaves the loop until the next housekeeping.
void Server::on_accept_error(int error, int64_t now) {
    accept_log(now, "accept: %s", std::strerror(error));
    if (error != EMFILE && error != ENFILE && error != ENOBUFS && error != ENOMEM) return;
    if (spare_fd_.valid()) {
        spare_fd_.reset();
        UniqueFd turned_away(::accept4(listen_fd_.get(), nullptr, nullptr, SOCK_CLOEXEC));
        if (turned_away.valid()) {
            const std::string e = error_line("gyrod is out of file descriptors; try again later");
            (void)!::send(turned_away.get(), e.data(), e.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
        }
        turned_away.reset();
        spare_fd_.reset(::open("/dev/null", O_RDONLY | O_CLOEXEC));
        if (spare_fd_.valid()) return;
    }
    loop_.remove(listen_fd_.get());
    listen_paused_ns_ = now;
}

bool Server::make_room(int64_t now) {
    Client* idlest = nullptr;
    for (auto& c : clients_)
        if (!c->dead && !c->watching && double(now - c->last_active_ns) * 1e-9 >= opt_.idle_drop_s &&
            (!idlest || c->last_active_ns < idlest->last_active_ns))
            idlest = c.get();
    if (!idlest) return false;
    char why[96];
    std::snprintf(why, sizeof why, "idle for %.0f s, its place given to a new client",
                  double(now - idlest->last_active_ns) * 1e-9);
    kill(*idlest, why);
    return true;
}

void Server::add_client(UniqueFd fd) {
    auto c = std::make_unique<Client>(pool_);
    c->info.id = next_id_++;
    c->last_active_ns = monotonic_ns();
    ucred cred{};
    socklen_t len = sizeof cred;
    if (::getsockopt(fd.get(), SOL_SOCKET, SO_PEERCRED, &cred, &len) == 0) {
        c->info.pid = cred.pid;
        c->info.uid = cred.uid;
        c->info.gid = cred.gid;
    }
    c->fd = std::move(fd);
    Client* raw = c.get();
    if (auto st = loop_.add(raw->fd.get(), EPOLLIN | EPOLLRDHUP, [this, raw](uint32_t ev) { on_client(*raw, ev); });
        !st.ok()) {
        logger.warn("client %d: %s", raw->info.id, st.error().message.c_str());
        return;
    }
    // At debug: a scraper connecting every 15 s is no news; a count goes out at info.
    logger.debug("client %d connected (pid %d uid %u gid %u)", raw->info.id, int(raw->info.pid),
                 unsigned(raw->info.uid), unsigned(raw->info.gid));
    ++connects_;
    clients_.push_back(std::move(c));
    ++clients_served_;
    queue_ctrl(*raw, version_line());
    flush_client(*raw);
}

void Server::kill(Client& c, const char* why) {
    if (c.dead) return;
    logger.debug("client %d disconnected: %s (dropped %" PRIu64 ")", c.info.id, why, c.drops);
    ++disconnects_;
    if (std::strncmp(why, "closed", 6) != 0 && std::strcmp(why, "hang-up") != 0)  // cut off by us
        cut_log(monotonic_ns(), "client %d (pid %d) disconnected: %s", c.info.id, int(c.info.pid), why);
    loop_.remove(c.fd.get());
    c.fd.reset();
    c.queue.clear();
    c.dead = true;
    any_dead_ = true;
}

// Closed clients go at once, at the end of whatever closed them.
void Server::reap() {
    if (!any_dead_) return;
    any_dead_ = false;
    clients_.erase(std::remove_if(clients_.begin(), clients_.end(), [](const auto& c) { return c->dead; }),
                   clients_.end());
    count_sample_watchers();
}

void Server::count_sample_watchers() {
    sample_watchers_ = 0;
    for (const auto& c : clients_) sample_watchers_ += !c->dead && c->watching && c->samples ? 1 : 0;
}

void Server::on_client(Client& c, uint32_t events) {
    if (c.dead) return;
    try {
        if ((events & EPOLLIN) && c.want_in && !read_requests(c)) {
            reap();
            return;
        }
        if (events & (EPOLLHUP | EPOLLERR)) {
            kill(c, "hang-up");
            reap();
            return;
        }
        flush_client(c);
    } catch (const std::bad_alloc&) {
        // What one client asked for cannot be had: that client goes, not the daemon.
        memory_log(monotonic_ns(), "client %d: out of memory", c.info.id);
        kill(c, "out of memory");
    }
    reap();
}

bool Server::takes_requests(const Client& c) const {
    return c.want_in && !c.awaiting_reply && pending_reply_bytes(c.ctrl, c.ctrl_off) < opt_.max_reply_bytes;
}

// One line at a time: peek for the newline and read up to it, so what this
// wake-up does not handle stays in the socket (docs/protocol.md, "Client limits").
bool Server::read_requests(Client& c) {
    char buf[4096];
    size_t bytes = 0;
    for (int handled = 0; handled < opt_.requests_per_wake && bytes < kMaxRequestBytesPerWake && takes_requests(c);) {
        const ssize_t n = ::recv(c.fd.get(), buf, sizeof buf, MSG_PEEK | MSG_DONTWAIT);
        if (n == 0) {  // the peer closed its side: answer what it asked, then close
            c.peer_closed = true;
            c.want_in = false;
            finish_if_done(c);
            return !c.dead;
        }
        if (n < 0) {
            if (errno == EAGAIN || errno == EWOULDBLOCK) return true;
            if (errno == EINTR) continue;
            kill(c, std::strerror(errno));
            return false;
        }
        const void* nl = std::memchr(buf, '\n', size_t(n));
        const size_t want = nl ? size_t(static_cast<const char*>(nl) - buf) + 1 : size_t(n);
        const ssize_t got = ::recv(c.fd.get(), buf, want, MSG_DONTWAIT);
        if (got <= 0) continue;
        bytes += size_t(got);
        std::string_view chunk(buf, size_t(got));
        const bool complete = chunk.back() == '\n';
        if (complete) chunk.remove_suffix(1);
        if (!c.discarding) {
            if (c.in.size() + chunk.size() > opt_.max_request_bytes) {
                queue_ctrl(
                    c, error_line("request longer than " + std::to_string(opt_.max_request_bytes) + " bytes refused"));
                c.discarding = true;
                c.in.clear();
            } else {
                c.in.append(chunk);
            }
        }
        if (!complete) continue;
        if (!c.discarding) {
            handle_line(c, c.in);
            ++handled;
        }
        c.discarding = false;
        c.in.clear();
        if (c.dead) return false;
    }
    return true;
}

void Server::handle_line(Client& c, std::string_view line) {
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.remove_suffix(1);
    if (line.empty()) return;
    c.last_active_ns = monotonic_ns();
    auto req = parse_request(line);
    if (!req.ok()) return queue_ctrl(c, error_line(req.error().message));
    switch (req->cmd) {
        case Command::Watch: return start_watch(c, *req);
        case Command::Unwatch:
            c.watching = false;
            c.queue.clear();
            count_sample_watchers();
            return queue_ctrl(c, unwatch_line());
        case Command::Version: return queue_ctrl(c, version_line());
        default: {
            std::optional<std::string> answer = handler_(*req, c.info);
            if (!answer) {
                c.awaiting_reply = true;  // reply() brings it
                return;
            }
            return queue_ctrl(c, std::move(*answer));
        }
    }
}

void Server::start_watch(Client& c, const Request& req) {
    int dev = -1;
    if (!req.device.empty()) {
        auto it = std::find(device_ids_.begin(), device_ids_.end(), req.device);
        if (it == device_ids_.end()) return queue_ctrl(c, error_line("unknown device \"" + req.device + "\""));
        dev = int(it - device_ids_.begin());
    }
    tell_clock_step();  // the others first, so that this WATCH and their CLOCK agree
    c.watching = true;
    c.device = dev;
    c.raw = req.raw;
    c.binary = req.format == WatchFormat::Binary;
    c.binary_version = req.binary_version;
    c.samples = req.samples;
    c.decim_period_ns = req.rate_hz > 0 ? int64_t(std::llround(1e9 / req.rate_hz)) : 0;
    c.decim.assign(std::max<size_t>(device_ids_.size(), 1), {});
    c.queue.set_capacity(queue_records());  // the queue borrows chunks only as records arrive
    count_sample_watchers();
    queue_ctrl(c, watch_line(req, clock_.told()));  // tell_clock_step() above made them current
}

// Queues a CLOCK line for every watcher when the offsets moved since they
// were told; the caller's next flush sends it.
bool Server::tell_clock_step() {
    if (!clock_.update()) return false;
    const std::string line = clock_line(clock_.told());
    for (auto& c : clients_)
        if (!c->dead && c->watching) queue_ctrl(*c, line);
    return true;
}

// Replies are never dropped: requests stop being read at max_reply_bytes
// (takes_requests), and what else comes (DEVICE events) is bounded by the
// stall timeout, or at twice the limit by a disconnect.
void Server::queue_ctrl(Client& c, std::string text) {
    if (c.ctrl_off > 0 && c.ctrl_off == c.ctrl.size()) {
        c.ctrl.clear();
        c.ctrl_off = 0;
    }
    if (pending_reply_bytes(c.ctrl, c.ctrl_off) + text.size() > 2 * opt_.max_reply_bytes)
        return kill(c, "its replies are not read");
    c.ctrl += text;
}

void Server::reply(int client_id, const std::string& text) {
    for (auto& cp : clients_) {
        Client& c = *cp;
        if (c.dead || c.info.id != client_id) continue;
        c.awaiting_reply = false;
        queue_ctrl(c, text);
        flush_client(c);  // and read its next requests again (update_interest)
        break;
    }
    reap();
}

// One record into c's queue; full: the oldest goes, and is counted.
void Server::push_record(Client& c, const RateRecord& rec, int device, std::string_view prefix) {
    bool dropped = false;
    char* slot = c.queue.push(dropped);
    if (dropped) {
        ++c.drops;
        ++total_drops_;
        if (c.full_since_ns == 0) c.full_since_ns = now_ns_ ? now_ns_ : monotonic_ns();
    }
    if (!slot) {  // no memory for it (max_queue_memory_bytes): lost, and counted as such
        ++c.drops;
        ++total_drops_;
        if (c.full_since_ns == 0) c.full_since_ns = now_ns_ ? now_ns_ : monotonic_ns();
        return;
    }
    if (c.binary) {
        c.queue.commit(format_binary(slot, rec, uint32_t(device), c.drops, c.binary_version));
        return;
    }
    size_t n = prefix.size();
    if (n > 0) {
        std::memcpy(slot, prefix.data(), n);
    } else {
        n = format_rate_prefix(slot, kRecordBytes - 48, rec, c.raw);
        if (n == 0) {  // cannot happen with ids as normalize_device_id() makes them; never silently
            c.queue.cancel_push();
            ++c.drops;
            ++total_drops_;
            fit_log(now_ns_, "a RATE record of device %d did not fit its slot: dropped", device);
            return;
        }
    }
    // The count shows in every record once anything was lost; decimated watches always carry it.
    c.queue.commit(finish_rate_line(slot, n, kRecordBytes, c.drops > 0 || c.decim_period_ns != 0, c.drops));
}

// Decimation by averaging over each output period.
void Server::push_decimated(Client& c, const RateRecord& rec, int device) {
    if (size_t(device) >= c.decim.size()) c.decim.resize(size_t(device) + 1);
    auto& d = c.decim[size_t(device)];
    if (d.n == 0) d.start_ns = d.last_ns = rec.t_ns;
    d.gyro += rec.gyro_rad_s;
    d.raw += rec.raw_rad_s;
    d.bias += rec.bias_rad_s;
    if (rec.has_accel) {
        d.accel += rec.accel_m_s2;
        ++d.n_accel;
    }
    if (rec.has_temp) {
        d.temp_c += rec.temp_c;
        ++d.n_temp;
    }
    ++d.n;
    // n samples cover n sample periods: emit once they span the output period.
    const int64_t span_ns = rec.t_ns - d.start_ns + (rec.t_ns - d.last_ns);
    d.last_ns = rec.t_ns;
    if (d.n < 2 || span_ns < c.decim_period_ns) return;
    RateRecord avg = rec;
    avg.gyro_rad_s = d.gyro / d.n;
    avg.raw_rad_s = d.raw / d.n;
    avg.bias_rad_s = d.bias / d.n;  // so raw - bias = gyro holds for the averaged record too
    // The mean of n samples carries 1/sqrt(n) of one sample's white noise; the bias error stays whole.
    avg.noise_rad_s = rec.noise_rad_s / std::sqrt(double(d.n));
    avg.gyro_sigma_rad_s = measurement_sigma(rec.sigma_rad_s, avg.noise_rad_s);
    avg.has_accel = d.n_accel > 0;
    if (avg.has_accel) avg.accel_m_s2 = d.accel / d.n_accel;
    avg.has_temp = d.n_temp > 0;
    if (avg.has_temp) avg.temp_c = d.temp_c / d.n_temp;
    d = {};
    push_record(c, avg, device, {});
}

void Server::publish(int device, const RateRecord& rec) {
    bool want_plain = false, want_raw = false;
    wanted_formats(device, want_plain, want_raw);
    char plain_line[kRecordBytes], raw_line[kRecordBytes];
    const std::string_view prefix(plain_line,
                                  want_plain ? format_rate_prefix(plain_line, sizeof plain_line - 64, rec, false) : 0);
    const std::string_view raw_prefix(raw_line,
                                      want_raw ? format_rate_prefix(raw_line, sizeof raw_line - 64, rec, true) : 0);
    for (auto& cp : clients_) {
        Client& c = *cp;
        if (c.dead || !c.watching || c.samples || (c.device >= 0 && c.device != device)) continue;
        if (c.decim_period_ns != 0) {
            push_decimated(c, rec, device);
        } else if (c.binary) {
            push_record(c, rec, device, {});
        } else {
            push_record(c, rec, device, c.raw ? raw_prefix : prefix);
        }
    }
}

void Server::publish_sample(int device, const Sample& s) {
    if (sample_watchers_ == 0 || size_t(device) >= device_ids_.size()) return;
    char line[kRecordBytes];
    const size_t n = format_sample_prefix(line, sizeof line - 64, device_json_[size_t(device)], s);
    if (n == 0) {  // cannot happen with ids as normalize_device_id() makes them
        fit_log(now_ns_, "a SAMPLE record of device %d did not fit its slot: dropped", device);
        return;
    }
    const RateRecord unused;
    for (auto& cp : clients_) {
        Client& c = *cp;
        if (c.dead || !c.watching || !c.samples || (c.device >= 0 && c.device != device)) continue;
        push_record(c, unused, device, std::string_view(line, n));
    }
}

void Server::notify_watchers(int device, const std::string& line) {
    for (auto& c : clients_)
        if (!c->dead && c->watching && (c->device < 0 || c->device == device)) queue_ctrl(*c, line);
    flush();
}

void Server::flush() {
    for (auto& c : clients_)
        if (!c->dead && (!c->queue.empty() || c->ctrl_off < c->ctrl.size())) flush_client(*c);
    reap();
}

void Server::flush_client(Client& c) {
    if (c.dead) return;
    for (;;) {
        // Replies first, but never in the middle of a record.
        if (!c.queue.head_started() && c.ctrl_off < c.ctrl.size()) {
            const ssize_t n =
                ::send(c.fd.get(), c.ctrl.data() + c.ctrl_off, c.ctrl.size() - c.ctrl_off, MSG_NOSIGNAL | MSG_DONTWAIT);
            if (n < 0) {
                if (errno == EAGAIN || errno == EWOULDBLOCK) break;
                if (errno == EINTR) continue;
                return kill(c, std::strerror(errno));
            }
            c.ctrl_off += size_t(n);
            if (c.ctrl_off == c.ctrl.size()) {
                c.ctrl.clear();
                c.ctrl_off = 0;
            }
            continue;
        }
        if (c.queue.empty()) break;
        iovec iov[64];
        msghdr msg{};
        msg.msg_iov = iov;
        msg.msg_iovlen = size_t(c.queue.gather(iov, 64));
        const ssize_t n = ::sendmsg(c.fd.get(), &msg, MSG_NOSIGNAL | MSG_DONTWAIT);
        if (n < 0) {
            if (errno == EAGAIN || errno == EWOULDBLOCK) break;
            if (errno == EINTR) continue;
            return kill(c, std::strerror(errno));
        }
        c.queue.consume(size_t(n));
    }
    if (c.queue.size() < c.queue.capacity() / 2) c.full_since_ns = 0;
    if (pending_reply_bytes(c.ctrl, c.ctrl_off) < opt_.max_reply_bytes)
        c.replies_full_since_ns = 0;
    else if (c.replies_full_since_ns == 0)
        c.replies_full_since_ns = monotonic_ns();
    finish_if_done(c);
    if (!c.dead) update_interest(c);
}

// A half-closed client that is not watching is done once its replies are out.
void Server::finish_if_done(Client& c) {
    if (c.dead || !c.peer_closed || c.watching) return;
    if (c.ctrl_off < c.ctrl.size()) return;
    kill(c, "closed by peer");
}

void Server::update_interest(Client& c) {
    const bool want_out = !c.queue.empty() || c.ctrl_off < c.ctrl.size();
    // After the peer closed its side, EPOLLIN would report that forever.
    const uint32_t events = (takes_requests(c) ? EPOLLIN | EPOLLRDHUP : 0u) | (want_out ? EPOLLOUT : 0u);
    if (events == c.events) return;
    c.events = events;
    (void)loop_.modify(c.fd.get(), events);
}

void Server::housekeeping(int64_t now_ns) {
    now_ns_ = now_ns;
    if (tell_clock_step()) flush();
    const auto timeout_ns = int64_t(opt_.client_stall_timeout_s * 1e9);
    for (auto& c : clients_) {
        if (c->dead) continue;
        if (c->full_since_ns != 0 && now_ns - c->full_since_ns > timeout_ns)
            kill(*c, "stalled: queue full past the stall timeout");
        else if (c->replies_full_since_ns != 0 && now_ns - c->replies_full_since_ns > timeout_ns)
            kill(*c, "stalled: replies unread past the stall timeout");
    }
    reap();
    if (listen_paused_ns_ != 0 && listen_fd_.valid()) {  // back in the loop: descriptors may be free again
        listen_paused_ns_ = 0;
        if (!spare_fd_.valid()) spare_fd_.reset(::open("/dev/null", O_RDONLY | O_CLOEXEC));
        (void)loop_.add(listen_fd_.get(), EPOLLIN, [this](uint32_t) { on_accept(); });
    }
    log_connections(now_ns);
    // Keep what a few queues need; give the rest of a burst back.
    pool_.trim(8);
}

void Server::log_connections(int64_t now_ns) {
    if (connections_logged_ns_ == 0) connections_logged_ns_ = now_ns;
    if (double(now_ns - connections_logged_ns_) * 1e-9 < kConnectionLogInterval_s) return;
    connections_logged_ns_ = now_ns;
    if (connects_ == 0 && disconnects_ == 0) return;
    logger.info("clients: %" PRIu64 " connected and %" PRIu64 " disconnected in the last %.0f s, %zu now", connects_,
                disconnects_, kConnectionLogInterval_s, client_count());
    connects_ = disconnects_ = 0;
}

}  // namespace gyrod
