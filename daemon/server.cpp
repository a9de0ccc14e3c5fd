#include "daemon/server.h"

#include <gyrod/binary_record.h>

#include <fcntl.h>

#include <grp.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/uio.h>
#include <sys/un.h>

#include <algorithm>
#include <cerrno>
#include <cinttypes>
#include <cmath>
#include <cstring>

#include "model/base/clock.h"
#include "model/base/log.h"

namespace gyrod {

namespace {
constexpr size_t kSlotBytes = 512;  // one RATE record; lines are ~300 bytes
const Logger logger("server");
}  // namespace

struct Server::Client {
    UniqueFd fd;
    ClientInfo info;
    std::string in;           // partial request line
    bool discarding = false;  // inside an over-long line
    std::string ctrl;         // replies, sent before queued records
    size_t ctrl_off = 0;
    std::vector<char> slot_data;  // slots_ * kSlotBytes
    std::vector<uint16_t> slot_len;
    size_t head = 0, count = 0, head_off = 0;
    bool watching = false;
    int device = -1;  // -1 = all
    bool raw = false;
    bool binary = false;          // fixed little-endian records instead of JSON lines
    int64_t decim_period_ns = 0;  // 0 = every sample
    struct Decim {
        Vec3 gyro = Vec3::Zero(), raw = Vec3::Zero(), bias = Vec3::Zero();
        int n = 0;
        int64_t start_ns = 0, last_ns = 0;
    };
    std::vector<Decim> decim;
    uint64_t drops = 0;
    int64_t full_since_ns = 0;
    bool want_out = false;
    bool dead = false;
};

Server::Server(const ServerOptions& options, EventLoop& loop, std::vector<std::string> device_ids, double max_rate_hz,
               RequestHandler handler)
    : opt_(options), loop_(loop), device_ids_(std::move(device_ids)), handler_(std::move(handler)) {
    slots_ = size_t(std::clamp(std::ceil(opt_.client_queue_s * max_rate_hz), 16.0, double(opt_.max_queue_slots)));
}

Server::~Server() {
    if (own_socket_file_) ::unlink(opt_.socket_path.c_str());
}

Status Server::listen() {
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    if (opt_.socket_path.size() >= sizeof addr.sun_path)
        return make_error(ENAMETOOLONG, "socket path too long: " + opt_.socket_path);
    std::memcpy(addr.sun_path, opt_.socket_path.c_str(), opt_.socket_path.size() + 1);
    UniqueFd fd(::socket(AF_UNIX, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0));
    if (!fd.valid()) return make_error(errno, std::string("socket: ") + std::strerror(errno));
    if (::bind(fd.get(), reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
        if (errno != EADDRINUSE) return make_error(errno, opt_.socket_path + ": bind: " + std::strerror(errno));
        // A socket file exists: live daemon, or stale from a crash?
        UniqueFd probe(::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0));
        if (::connect(probe.get(), reinterpret_cast<sockaddr*>(&addr), sizeof addr) == 0)
            return make_error(EADDRINUSE, opt_.socket_path + ": another gyrod is serving this socket");
        ::unlink(opt_.socket_path.c_str());
        if (::bind(fd.get(), reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0)
            return make_error(errno, opt_.socket_path + ": bind: " + std::strerror(errno));
    }
    own_socket_file_ = true;
    if (::chmod(opt_.socket_path.c_str(), opt_.socket_mode) != 0)
        logger.warn("%s: chmod: %s", opt_.socket_path.c_str(), std::strerror(errno));
    if (!opt_.socket_group.empty()) {
        const group* g = ::getgrnam(opt_.socket_group.c_str());
        if (!g) return make_error(ENOENT, "socket group '" + opt_.socket_group + "' does not exist");
        if (::chown(opt_.socket_path.c_str(), uid_t(-1), g->gr_gid) != 0)
            return make_error(errno,
                              opt_.socket_path + ": chown to group " + opt_.socket_group + ": " + std::strerror(errno));
    }
    if (::listen(fd.get(), 64) != 0) return make_error(errno, std::string("listen: ") + std::strerror(errno));
    return adopt(fd.release());
}

Status Server::adopt(int listen_fd) {
    listen_fd_.reset(listen_fd);
    // systemd passes it blocking; accept() runs until EAGAIN, so it must not block.
    const int flags = ::fcntl(listen_fd, F_GETFL);
    if (flags < 0 || ::fcntl(listen_fd, F_SETFL, flags | O_NONBLOCK) != 0)
        return make_error(errno, std::string("passed socket: fcntl: ") + std::strerror(errno));
    ::fcntl(listen_fd, F_SETFD, FD_CLOEXEC);
    return loop_.add(listen_fd_.get(), EPOLLIN, [this](uint32_t) { on_accept(); });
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
        if (c->binary || c->decim_period_ns != 0) continue;  // formatted per client
        (c->raw ? raw : plain) = true;
    }
}

void Server::on_accept() {
    for (;;) {
        UniqueFd fd(::accept4(listen_fd_.get(), nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC));
        if (!fd.valid()) {
            if (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR)
                logger.warn("accept: %s", std::strerror(errno));
            return;
        }
        if (client_count() >= size_t(opt_.max_clients)) {
            const std::string e = error_line("too many clients (max " + std::to_string(opt_.max_clients) + ")");
            (void)!::send(fd.get(), e.data(), e.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
            logger.warn("refused a client: %d clients already", opt_.max_clients);
            continue;
        }
        auto c = std::make_unique<Client>();
        c->info.id = next_id_++;
        ucred cred{};
        socklen_t len = sizeof cred;
        if (::getsockopt(fd.get(), SOL_SOCKET, SO_PEERCRED, &cred, &len) == 0) {
            c->info.pid = cred.pid;
            c->info.uid = cred.uid;
            c->info.gid = cred.gid;
        }
        logger.info("client %d connected (pid %d uid %u gid %u)", c->info.id, int(c->info.pid), unsigned(c->info.uid),
                    unsigned(c->info.gid));
        c->fd = std::move(fd);
        c->slot_data.resize(slots_ * kSlotBytes);
        c->slot_len.resize(slots_);
        c->in.reserve(opt_.max_request_bytes + 1);
        Client* raw = c.get();
        if (auto st = loop_.add(raw->fd.get(), EPOLLIN | EPOLLRDHUP, [this, raw](uint32_t ev) { on_client(*raw, ev); });
            !st.ok()) {
            logger.warn("client %d: %s", raw->info.id, st.error().message.c_str());
            continue;
        }
        clients_.push_back(std::move(c));
        ++clients_served_;
        queue_ctrl(*raw, version_line());
        flush_client(*raw);
    }
}

void Server::kill(Client& c, const char* why) {
    if (c.dead) return;
    logger.info("client %d disconnected: %s (dropped %" PRIu64 ")", c.info.id, why, c.drops);
    loop_.remove(c.fd.get());
    c.fd.reset();
    c.dead = true;
}

void Server::reap() {
    clients_.erase(std::remove_if(clients_.begin(), clients_.end(), [](const auto& c) { return c->dead; }),
                   clients_.end());
}

void Server::on_client(Client& c, uint32_t events) {
    if (c.dead) return;
    if (events & EPOLLIN) {
        char buf[4096];
        for (;;) {
            const ssize_t n = ::read(c.fd.get(), buf, sizeof buf);
            if (n == 0) {
                kill(c, "closed by peer");
                return;
            }
            if (n < 0) {
                if (errno == EAGAIN || errno == EWOULDBLOCK) break;
                if (errno == EINTR) continue;
                kill(c, std::strerror(errno));
                return;
            }
            for (ssize_t i = 0; i < n; ++i) {
                const char ch = buf[i];
                if (ch == '\n') {
                    if (!c.discarding) handle_line(c, c.in);
                    c.discarding = false;
                    c.in.clear();
                    if (c.dead) return;
                } else if (!c.discarding) {
                    if (c.in.size() >= opt_.max_request_bytes) {
                        queue_ctrl(c, error_line("request longer than " + std::to_string(opt_.max_request_bytes) +
                                                 " bytes refused"));
                        c.discarding = true;
                        c.in.clear();
                    } else {
                        c.in.push_back(ch);
                    }
                }
            }
        }
    }
    if (events & (EPOLLHUP | EPOLLERR)) {
        kill(c, "hang-up");
        return;
    }
    flush_client(c);
}

void Server::handle_line(Client& c, std::string_view line) {
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.remove_suffix(1);
    if (line.empty()) return;
    auto req = parse_request(line);
    if (!req.ok()) return queue_ctrl(c, error_line(req.error().message));
    switch (req->cmd) {
        case Command::Watch: return start_watch(c, *req);
        case Command::Unwatch: c.watching = false; return queue_ctrl(c, unwatch_line());
        case Command::Version: return queue_ctrl(c, version_line());
        default: return queue_ctrl(c, handler_(*req, c.info));
    }
}

void Server::start_watch(Client& c, const Request& req) {
    int dev = -1;
    if (!req.device.empty()) {
        auto it = std::find(device_ids_.begin(), device_ids_.end(), req.device);
        if (it == device_ids_.end()) return queue_ctrl(c, error_line("unknown device \"" + req.device + "\""));
        dev = int(it - device_ids_.begin());
    }
    c.watching = true;
    c.device = dev;
    c.raw = req.raw;
    c.binary = req.format == WatchFormat::Binary;
    c.decim_period_ns = req.rate_hz > 0 ? int64_t(1e9 / req.rate_hz) : 0;
    c.decim.assign(device_ids_.size(), {});
    queue_ctrl(c, watch_line(req));
}

void Server::queue_ctrl(Client& c, std::string text) {
    if (c.ctrl_off > 0 && c.ctrl_off == c.ctrl.size()) {
        c.ctrl.clear();
        c.ctrl_off = 0;
    }
    if (c.ctrl.size() > 1 << 20) return;  // a client that never reads its replies gets no more
    c.ctrl += text;
}

char* Server::push_slot(Client& c) {
    if (c.count == slots_) {
        // Full: drop the oldest record not yet started.
        ++c.drops;
        ++total_drops_;
        if (c.full_since_ns == 0) c.full_since_ns = now_ns_ ? now_ns_ : monotonic_ns();
        if (c.head_off > 0 && c.count >= 2) {
            const size_t second = (c.head + 1) % slots_;
            std::memcpy(&c.slot_data[second * kSlotBytes], &c.slot_data[c.head * kSlotBytes], kSlotBytes);
            c.slot_len[second] = c.slot_len[c.head];
        }
        c.head = (c.head + 1) % slots_;
        --c.count;
    }
    const size_t tail = (c.head + c.count) % slots_;
    ++c.count;
    return &c.slot_data[tail * kSlotBytes];
}

void Server::publish(int device, const RateRecord& rec, std::string_view prefix, std::string_view raw_prefix) {
    for (auto& cp : clients_) {
        Client& c = *cp;
        if (c.dead || !c.watching || (c.device >= 0 && c.device != device)) continue;
        if (c.decim_period_ns == 0 && c.binary) {
            char* slot = push_slot(c);
            format_binary(slot, rec, uint32_t(device), c.drops);
            c.slot_len[(c.head + c.count - 1) % slots_] = uint16_t(wire::kBinaryRecordBytes);
            continue;
        }
        if (c.decim_period_ns == 0) {
            const std::string_view p = c.raw ? raw_prefix : prefix;
            if (p.empty()) continue;
            char* slot = push_slot(c);
            std::memcpy(slot, p.data(), p.size());
            // The count shows in every record once anything was lost.
            const size_t n = finish_rate_line(slot, p.size(), kSlotBytes, c.drops > 0, c.drops);
            c.slot_len[(c.head + c.count - 1) % slots_] = uint16_t(n);
            continue;
        }
        // Decimation by averaging over each output period.
        auto& d = c.decim[size_t(device)];
        if (d.n == 0) d.start_ns = d.last_ns = rec.t_ns;
        d.gyro += rec.gyro_rad_s;
        d.raw += rec.raw_rad_s;
        d.bias += rec.bias_rad_s;
        ++d.n;
        // n samples cover n sample periods: emit once they span the output period.
        const int64_t span_ns = rec.t_ns - d.start_ns + (rec.t_ns - d.last_ns);
        d.last_ns = rec.t_ns;
        if (d.n < 2 || span_ns < c.decim_period_ns) continue;
        RateRecord avg = rec;
        avg.gyro_rad_s = d.gyro / d.n;
        avg.raw_rad_s = d.raw / d.n;
        avg.bias_rad_s = d.bias / d.n;  // so raw - bias = gyro holds for the averaged record too
        d = {};
        char* slot = push_slot(c);
        if (c.binary) {
            format_binary(slot, avg, uint32_t(device), c.drops);
            c.slot_len[(c.head + c.count - 1) % slots_] = uint16_t(wire::kBinaryRecordBytes);
            continue;
        }
        size_t n = format_rate_prefix(slot, kSlotBytes - 48, avg, c.raw);
        if (n == 0) {
            --c.count;
            continue;
        }
        n = finish_rate_line(slot, n, kSlotBytes, true, c.drops);
        c.slot_len[(c.head + c.count - 1) % slots_] = uint16_t(n);
    }
}

void Server::notify_watchers(int device, const std::string& line) {
    for (auto& c : clients_)
        if (!c->dead && c->watching && (c->device < 0 || c->device == device)) queue_ctrl(*c, line);
    flush();
}

void Server::flush() {
    for (auto& c : clients_)
        if (!c->dead && (c->count > 0 || c->ctrl_off < c->ctrl.size())) flush_client(*c);
}

void Server::flush_client(Client& c) {
    if (c.dead) return;
    for (;;) {
        // Replies first, but never in the middle of a record.
        if (c.head_off == 0 && c.ctrl_off < c.ctrl.size()) {
            const ssize_t n =
                ::send(c.fd.get(), c.ctrl.data() + c.ctrl_off, c.ctrl.size() - c.ctrl_off, MSG_NOSIGNAL | MSG_DONTWAIT);
            if (n < 0) {
                if (errno == EAGAIN || errno == EWOULDBLOCK) break;
                if (errno == EINTR) continue;
                kill(c, std::strerror(errno));
                return;
            }
            c.ctrl_off += size_t(n);
            if (c.ctrl_off == c.ctrl.size()) {
                c.ctrl.clear();
                c.ctrl_off = 0;
            }
            continue;
        }
        if (c.count == 0) break;
        iovec iov[64];
        int k = 0;
        for (size_t i = 0; i < c.count && k < 64; ++i, ++k) {
            const size_t s = (c.head + i) % slots_;
            const size_t off = i == 0 ? c.head_off : 0;
            iov[k].iov_base = &c.slot_data[s * kSlotBytes + off];
            iov[k].iov_len = c.slot_len[s] - off;
        }
        msghdr msg{};
        msg.msg_iov = iov;
        msg.msg_iovlen = size_t(k);
        ssize_t n = ::sendmsg(c.fd.get(), &msg, MSG_NOSIGNAL | MSG_DONTWAIT);
        if (n < 0) {
            if (errno == EAGAIN || errno == EWOULDBLOCK) break;
            if (errno == EINTR) continue;
            kill(c, std::strerror(errno));
            return;
        }
        while (n > 0 && c.count > 0) {
            const size_t left = c.slot_len[c.head] - c.head_off;
            if (size_t(n) >= left) {
                n -= ssize_t(left);
                c.head = (c.head + 1) % slots_;
                --c.count;
                c.head_off = 0;
            } else {
                c.head_off += size_t(n);
                n = 0;
            }
        }
    }
    if (c.count < slots_ / 2) c.full_since_ns = 0;
    update_interest(c);
}

void Server::update_interest(Client& c) {
    const bool want = c.count > 0 || c.ctrl_off < c.ctrl.size();
    if (want == c.want_out) return;
    c.want_out = want;
    (void)loop_.modify(c.fd.get(), EPOLLIN | EPOLLRDHUP | (want ? EPOLLOUT : 0u));
}

void Server::housekeeping(int64_t now_ns) {
    now_ns_ = now_ns;
    const auto timeout_ns = int64_t(opt_.client_stall_timeout_s * 1e9);
    for (auto& c : clients_)
        if (!c->dead && c->full_since_ns != 0 && now_ns - c->full_since_ns > timeout_ns)
            kill(*c, "stalled: queue full past the stall timeout");
    reap();
}

}  // namespace gyrod
