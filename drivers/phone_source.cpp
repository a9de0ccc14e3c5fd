#include "drivers/phone_source.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <sys/epoll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <sys/timerfd.h>
#include <termios.h>
#include <unistd.h>

#include <dirent.h>
#include <limits.h>
#include <stdlib.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>

#include "model/base/clock.h"
#include "model/base/text.h"

namespace gyrod {

namespace {
constexpr size_t kBufBytes = 1 << 16;
constexpr size_t kReady = 8192;

speed_t baud_constant(int baud) {
    switch (baud) {
        case 9600: return B9600;
        case 19200: return B19200;
        case 38400: return B38400;
        case 57600: return B57600;
        case 115200: return B115200;
        case 230400: return B230400;
        case 460800: return B460800;
        case 500000: return B500000;
        case 921600: return B921600;
        case 1000000: return B1000000;
        case 2000000: return B2000000;
        case 3000000: return B3000000;
        case 4000000: return B4000000;
        default: return 0;
    }
}

Result<std::pair<std::string, int>> host_port(const SourceUri& uri) {
    const std::string& text = uri.path();
    const size_t colon = text.rfind(':');
    if (colon == std::string::npos) return uri.error("wants HOST:PORT or :PORT");
    const std::string host = text.substr(0, colon), port = text.substr(colon + 1);
    long long p = 0;
    if (!parse_int(port, p) || p < 1 || p > 65535) return uri.error("port '" + port + "' is not 1..65535");
    return std::make_pair(host, int(p));
}

Result<sockaddr_in> resolve(const std::string& host, int port, bool passive) {
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(uint16_t(port));
    if (host.empty()) {
        a.sin_addr.s_addr = passive ? htonl(INADDR_ANY) : htonl(INADDR_LOOPBACK);
        return a;
    }
    if (::inet_pton(AF_INET, host.c_str(), &a.sin_addr) == 1) return a;
    addrinfo hints{}, *res = nullptr;
    hints.ai_family = AF_INET;
    if (int e = ::getaddrinfo(host.c_str(), nullptr, &hints, &res); e != 0 || !res)
        return make_error(EHOSTUNREACH, host + ": " + ::gai_strerror(e));
    a.sin_addr = reinterpret_cast<sockaddr_in*>(res->ai_addr)->sin_addr;
    ::freeaddrinfo(res);
    return a;
}
}  // namespace

namespace {
Status serial_options(SourceUri& uri, PhoneOptions& o) {
    o.path = uri.path();
    if (o.path.empty()) return uri.error("serial: wants a device path");
    if (!uri.positional().empty()) {
        long long b = 0;
        if (!parse_int(uri.positional()[0], b) || !baud_constant(int(b)))
            return uri.error("baud '" + uri.positional()[0] +
                             "' is not one of 9600 19200 38400 57600 115200 230400 460800 500000 "
                             "921600 1000000 2000000 3000000 4000000");
        o.baud = int(b);
    }
    std::string parity = "n";
    uri.take_choice("parity", parity, {"n", "e", "o"});
    o.parity = parity[0];
    uri.take("stop", o.stop_bits, 1, 2);
    uri.take_choice("flow", o.flow, {"none", "rtscts", "xonxoff"});
    return Ok{};
}

void line_options(SourceUri& uri, PhoneLineOptions& l) {
    std::string units = "rad/s", time = "s";
    uri.take_choice("units", units, {"rad/s", "deg/s"});
    if (units == "deg/s") l.gyro_unit_rad = kDegToRad;
    uri.take_choice("time", time, {"s", "ms", "ns"});
    l.time_unit_s = time == "ms" ? 1e-3 : time == "ns" ? 1e-9 : 1.0;
    uri.take("sensors", l.hyperimu_sensors, 1, 16);
    uri.take("gyro", l.hyperimu_gyro_index, 0, 15);
    uri.take("accel", l.hyperimu_accel_index, -1, 15);
    uri.take("ts", l.hyperimu_timestamp);
}
}  // namespace

Result<std::vector<PhoneOptions::Net>> parse_allow_list(std::string_view text) {
    std::vector<PhoneOptions::Net> out;
    for (std::string_view item : split(text, ';')) {
        item = trim(item, " \t");
        const size_t slash = item.find('/');
        const std::string addr(item.substr(0, slash));
        unsigned prefix = 32;
        in_addr a{};
        if (addr.empty() || ::inet_pton(AF_INET, addr.c_str(), &a) != 1)
            return make_error(EINVAL, "allow: '" + std::string(item) + "' is not an IPv4 address[/prefix]");
        if (slash != std::string_view::npos && (!parse_uint(item.substr(slash + 1), prefix) || prefix > 32))
            return make_error(EINVAL, "allow: '" + std::string(item) + "': the prefix is 0 to 32");
        PhoneOptions::Net n;
        n.mask = prefix == 0 ? 0u : ~0u << (32 - prefix);
        n.addr = ntohl(a.s_addr) & n.mask;
        out.push_back(n);
    }
    if (out.empty()) return make_error(EINVAL, "allow: no address");
    return out;
}

bool peer_allowed(const std::vector<PhoneOptions::Net>& allow, uint32_t addr) {
    if (allow.empty()) return true;
    return std::any_of(allow.begin(), allow.end(), [addr](const auto& n) { return (addr & n.mask) == n.addr; });
}

Result<PhoneOptions> phone_options_from_uri(SourceUri& uri) {
    PhoneOptions o;
    using T = PhoneOptions::Transport;
    const std::string& s = uri.scheme();
    o.transport = s == "serial" ? T::Serial : s == "udp" ? T::Udp : s == "tcp" ? T::Tcp : T::TcpListen;
    if (o.transport == T::Serial) {
        if (auto st = serial_options(uri, o); !st.ok()) return st.error();
    } else {
        auto hp = host_port(uri);
        if (!hp.ok()) return hp.error();
        o.host = hp->first;
        o.port = hp->second;
        if (o.transport == T::Tcp && o.host.empty()) o.host = "127.0.0.1";
    }
    std::string format = "auto";
    uri.take("format", format);
    uri.take("rate", o.nominal_rate_hz, 1, 10000);
    line_options(uri, o.line);
    uri.take("device", o.device_name);
    if (o.transport == T::Udp || o.transport == T::TcpListen) {
        std::string allow;
        uri.take("allow", allow);
        if (uri.has("allow")) {
            auto nets = parse_allow_list(allow);
            if (!nets.ok()) return uri.error(nets.error().message);
            o.allow = std::move(*nets);
        }
    }
    if (auto st = uri.finish(o.transport == T::Serial ? 1 : 0); !st.ok()) return st.error();
    auto f = phone_format_from_string(format);
    if (!f.ok()) return uri.error(f.error().message);
    o.format = *f;
    if (o.line.hyperimu_gyro_index >= o.line.hyperimu_sensors || o.line.hyperimu_accel_index >= o.line.hyperimu_sensors)
        return uri.error("gyro= and accel= must be below sensors=");
    return o;
}

namespace {
std::string phone_device_id(const PhoneOptions& o) {
    if (!o.device_name.empty()) return "phone-" + o.device_name;
    switch (o.transport) {
        case PhoneOptions::Transport::Serial: return "phone-serial" + o.path;
        case PhoneOptions::Transport::Udp: return "phone-udp-" + std::to_string(o.port);
        case PhoneOptions::Transport::Tcp: return "phone-tcp-" + o.host + "-" + std::to_string(o.port);
        case PhoneOptions::Transport::TcpListen: return "phone-tcp-listen-" + std::to_string(o.port);
    }
    return "phone";
}
}  // namespace

std::string serial_device_id(const std::string& tty_path, const std::vector<std::string>& link_dirs) {
    char tty_real[PATH_MAX];
    if (!::realpath(tty_path.c_str(), tty_real)) return {};
    const char* kinds[] = {"", "path-"};  // by-id names the device itself; by-path only the port it is in
    for (size_t k = 0; k < link_dirs.size(); ++k) {
        DIR* dir = ::opendir(link_dirs[k].c_str());
        if (!dir) continue;
        std::string found;
        for (dirent* e; (e = ::readdir(dir)) != nullptr;) {
            if (e->d_name[0] == '.') continue;
            char real[PATH_MAX];
            const std::string link = link_dirs[k] + "/" + e->d_name;
            if (::realpath(link.c_str(), real) && std::strcmp(real, tty_real) == 0 &&
                (found.empty() || e->d_name < found))
                found = e->d_name;
        }
        ::closedir(dir);
        if (!found.empty()) return "phone-serial-" + std::string(kinds[std::min<size_t>(k, 1)]) + found;
    }
    return {};
}

// A tty's id from what identifies the phone, not its number: USB numbering
// changes across boots and replugs, and another phone may take the number.
void PhoneSource::identify_serial() {
    if (!opt_.device_name.empty() || identified_) return;
    identified_ = true;
    const std::string id = serial_device_id(opt_.path, {"/dev/serial/by-id", "/dev/serial/by-path"});
    if (id.empty()) {
        log_.warn(
            "no /dev/serial/by-id or by-path link names %s: its id is the tty path, which can change across "
            "boots and replugs; name the phone with device= so that its calibration follows it",
            opt_.path.c_str());
        return;
    }
    if (id == device_id_) return;
    legacy_ids_ = {device_id_};
    device_id_ = id;
    log_.set_subject(id);
    health_.set_subject(id);
    log_.info("identified as %s", id.c_str());
}

PhoneSource::PhoneSource(PhoneOptions options, std::string uri)
    : opt_(std::move(options)),
      uri_(std::move(uri)),
      device_id_(phone_device_id(opt_)),
      log_("phone", device_id_),
      health_(log_),
      backoff_(opt_.retry_initial_s, opt_.retry_max_s),
      format_(opt_.format) {
    if (opt_.device_name.empty() && opt_.transport != PhoneOptions::Transport::Serial)
        log_.warn("its id is only the port; name the phone with device=NAME so that its calibration follows the phone");
}

void PhoneSource::watch(int fd, bool add) {
    if (add) {
        epoll_event ev{};
        ev.events = EPOLLIN;
        ev.data.fd = fd;
        ::epoll_ctl(epoll_.get(), EPOLL_CTL_ADD, fd, &ev);
    } else {
        ::epoll_ctl(epoll_.get(), EPOLL_CTL_DEL, fd, nullptr);
    }
}

Status PhoneSource::open() {
    buf_.assign(kBufBytes, 0);
    dgram_.assign(kBufBytes, 0);
    ready_.assign(kReady, Sample{});
    epoll_.reset(::epoll_create1(EPOLL_CLOEXEC));
    timer_.reset(::timerfd_create(CLOCK_MONOTONIC, TFD_NONBLOCK | TFD_CLOEXEC));
    pending_.reset(::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC));
    if (!epoll_.valid() || !timer_.valid() || !pending_.valid())
        return errno_error("phone: epoll/timerfd/eventfd", errno);
    watch(timer_.get(), true);
    watch(pending_.get(), true);
    using T = PhoneOptions::Transport;
    if (opt_.transport == T::Udp || opt_.transport == T::TcpListen) return bind_local();
    if (opt_.transport == T::Serial && ::access(opt_.path.c_str(), F_OK) != 0)
        return errno_error(uri_ + ": " + opt_.path, errno);
    if (auto st = connect_now(); !st.ok()) {
        if (opt_.transport == T::Serial) return st;  // a wrong tty is a startup error
        health_.fault(st.error().message, "retrying", LogLevel::Warning);
        schedule_retry();
    }
    return Ok{};
}

// udp: and tcp-listen: bind here; a tcp-listen: phone connects later.
Status PhoneSource::bind_local() {
    auto addr = resolve(opt_.host, opt_.port, true);
    if (!addr.ok()) return addr.error();
    const bool udp = opt_.transport == PhoneOptions::Transport::Udp;
    UniqueFd s(::socket(AF_INET, (udp ? SOCK_DGRAM : SOCK_STREAM) | SOCK_NONBLOCK | SOCK_CLOEXEC, 0));
    if (!s.valid()) return errno_error("phone: socket", errno);
    const int one = 1;
    ::setsockopt(s.get(), SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    if (::bind(s.get(), reinterpret_cast<const sockaddr*>(&*addr), sizeof *addr) != 0)
        return errno_error(uri_ + ": bind to port " + std::to_string(opt_.port), errno);
    if (!udp && ::listen(s.get(), 4) != 0) return errno_error(uri_ + ": listen", errno);
    if (udp) ::setsockopt(s.get(), SOL_SOCKET, SO_RXQ_OVFL, &one, sizeof one);  // the kernel's drops, per datagram
    if (udp) {
        conn_ = std::move(s);
        watch(conn_.get(), true);
    } else {
        listen_ = std::move(s);
        watch(listen_.get(), true);
        health_.waiting("waiting for a phone to connect");
    }
    return Ok{};
}

Status PhoneSource::connect_now() {
    using T = PhoneOptions::Transport;
    if (opt_.transport == T::Serial) {
        UniqueFd fd(::open(opt_.path.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC));
        if (!fd.valid()) return make_error(errno, opt_.path + ": " + std::strerror(errno));
        termios t{};
        if (::tcgetattr(fd.get(), &t) == 0) {
            ::cfmakeraw(&t);
            const speed_t sp = baud_constant(opt_.baud);
            ::cfsetispeed(&t, sp);
            ::cfsetospeed(&t, sp);
            t.c_cflag |= CLOCAL | CREAD;
            t.c_cflag &= ~(PARENB | PARODD | CSTOPB | CRTSCTS);
            if (opt_.parity != 'n') t.c_cflag |= PARENB | (opt_.parity == 'o' ? PARODD : 0);
            if (opt_.stop_bits == 2) t.c_cflag |= CSTOPB;
            if (opt_.flow == "rtscts") t.c_cflag |= CRTSCTS;
            if (opt_.flow == "xonxoff") t.c_iflag |= IXON | IXOFF;
            t.c_cc[VMIN] = 1;  // with O_NONBLOCK: EAGAIN when empty (VMIN 0 would read 0, like EOF)
            t.c_cc[VTIME] = 0;
            if (::tcsetattr(fd.get(), TCSANOW, &t) != 0)
                return make_error(errno, opt_.path + ": tcsetattr: " + std::strerror(errno));
        }  // not a tty (a FIFO, say): read it as it is
        conn_ = std::move(fd);
        identify_serial();
    } else {  // tcp client
        auto addr = resolve(opt_.host, opt_.port, false);
        if (!addr.ok()) return addr.error();
        UniqueFd s(::socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0));
        if (!s.valid()) return make_error(errno, std::string("socket: ") + std::strerror(errno));
        if (::connect(s.get(), reinterpret_cast<const sockaddr*>(&*addr), sizeof *addr) != 0 && errno != EINPROGRESS)
            return make_error(errno, opt_.host + ":" + std::to_string(opt_.port) + ": " + std::strerror(errno));
        conn_ = std::move(s);
    }
    adopt_connection();
    return Ok{};
}

void PhoneSource::adopt_connection() {
    // A new link: a new byte stream and, possibly, a new phone clock.
    watch(conn_.get(), true);
    buf_len_ = 0;
    discarding_ = false;
    clock_.reset();
    time_guard_.reset();
    last_phone_s_ = -1e300;
    health_.connected("");
}

std::string PhoneSource::presence_path() const {
    return opt_.transport == PhoneOptions::Transport::Serial ? opt_.path : std::string();
}

// A serial link is retried on the backoff, and its path checked every
// presence_check_s meanwhile: a tty plugged back in is opened at once.
void PhoneSource::schedule_retry() {
    const double delay_s = backoff_.next_s();
    retry_due_ns_ = monotonic_ns() + int64_t(delay_s * 1e9);
    const bool serial = opt_.transport == PhoneOptions::Transport::Serial;
    arm_timer(serial ? std::min(delay_s, opt_.presence_check_s) : delay_s);
}

void PhoneSource::on_retry_timer() {
    if (conn_.valid()) return;
    if (opt_.transport == PhoneOptions::Transport::Serial) {
        if (::access(opt_.path.c_str(), F_OK) != 0) {
            serial_path_absent_ = true;
            arm_timer(opt_.presence_check_s);
            return;
        }
        const int64_t now = monotonic_ns();
        if (!serial_path_absent_ && now < retry_due_ns_) {
            arm_timer(std::min(double(retry_due_ns_ - now) * 1e-9, opt_.presence_check_s));
            return;
        }
        if (serial_path_absent_) backoff_.reset();  // it has just appeared: udev may still be setting it up
        serial_path_absent_ = false;
    }
    if (auto st = connect_now(); !st.ok())
        drop_connection(st.error().message);
    else
        log_.notice("connected");
}

void PhoneSource::arm_timer(double delay_s) {
    delay_s = std::max(delay_s, 1e-3);  // 0 would disarm it
    itimerspec its{};
    its.it_value.tv_sec = time_t(delay_s);
    its.it_value.tv_nsec = long((delay_s - double(its.it_value.tv_sec)) * 1e9);
    ::timerfd_settime(timer_.get(), 0, &its, nullptr);
}

void PhoneSource::drop_connection(const std::string& why) {
    if (conn_.valid()) {
        watch(conn_.get(), false);
        conn_.reset();
    }
    const bool listening = opt_.transport == PhoneOptions::Transport::TcpListen;
    health_.fault(why, listening ? "serving on, waiting for the phone" : "serving on, reconnecting", LogLevel::Warning);
    if (opt_.transport != PhoneOptions::Transport::TcpListen) schedule_retry();
}

// The shared time policy on the phone's own clock: a line back in time (a
// reordered datagram) or far ahead is dropped and counted; a phone clock that
// restarted becomes the new base after a few consistent lines.
bool PhoneSource::accept_phone_time(double phone_time_s, int64_t arrival_ns) {
    // Beyond int64 nanoseconds (about 292 years) no clock is plausible.
    const int64_t t_ns = std::fabs(phone_time_s) < 9e9 ? int64_t(std::llround(phone_time_s * 1e9)) : INT64_MIN;
    const TimeGuard::Verdict v =
        t_ns == INT64_MIN ? TimeGuard::Verdict::TimeError : time_guard_.check(t_ns, arrival_ns);
    if (v == TimeGuard::Verdict::TimeError) {
        if (phone_time_s < last_phone_s_) ++out_of_order_;
        health_.count_time_error();
        return false;
    }
    if (v == TimeGuard::Verdict::NewBase) {
        log_.notice("the phone's clock jumped by %.3f s: following its new time base", phone_time_s - last_phone_s_);
        clock_.reset();
        last_phone_s_ = -1e300;  // no gap across the jump
    }
    return true;
}

void PhoneSource::on_line(std::string_view line) {
    ++lines_;
    if (format_ == PhoneFormat::Auto) {
        const PhoneFormat f = detect_phone_format(line);
        if (f == PhoneFormat::Auto) {
            if (lines_ == 21) log_.warn("cannot tell the stream's format yet");  // once; keep trying
            return;
        }
        format_ = f;
        log_.info("format auto-detected as %.*s", int(to_string(f).size()), to_string(f).data());
    }
    PhoneSample ps;
    const LineVerdict v = parse_phone_line(format_, line, opt_.line, ps);
    ++verdicts_[int(v)];
    if (v != LineVerdict::Sample) return;
    const int64_t arrival = monotonic_ns();
    Sample s;
    if (ps.has_time) {
        if (ps.phone_time_s == last_phone_s_) {
            ++duplicates_;
            return;
        }
        if (!accept_phone_time(ps.phone_time_s, arrival)) return;
        if (last_phone_s_ > -1e299) {
            const double dt = ps.phone_time_s - last_phone_s_;
            const double nominal = period_s_ > 0 ? period_s_ : 1.0 / opt_.nominal_rate_hz;
            if (dt > 1.5 * nominal && period_s_ > 0) {
                const auto missing = uint64_t(std::llround(dt / period_s_)) - 1;
                next_seq_ += missing;
                ++gaps_;
            } else if (dt > 0.5 * nominal || period_s_ == 0) {
                period_s_ = period_s_ == 0 ? dt : period_s_ + 0.02 * (dt - period_s_);
            }
        }
        last_phone_s_ = ps.phone_time_s;
        s.t_ns = clock_.map(ps.phone_time_s, arrival);
    } else {
        s.t_ns = arrival;
    }
    if (s.t_ns <= last_t_ns_) s.t_ns = last_t_ns_ + 1;  // served times never go back
    last_t_ns_ = s.t_ns;
    s.seq = next_seq_++;
    s.gyro_rad_s = ps.gyro_rad_s;
    s.has_accel = ps.has_accel;
    s.accel_m_s2 = ps.accel_m_s2;
    if (ready_len_ == ready_.size()) {  // the loop is behind by a whole ring: oldest goes
        ready_head_ = (ready_head_ + 1) % ready_.size();
        --ready_len_;
        health_.count_overruns(1);
    }
    ready_[(ready_head_ + ready_len_) % ready_.size()] = s;
    ++ready_len_;
}

void PhoneSource::on_bytes(const char* data, size_t n, bool datagram) {
    // A datagram is one or more whole lines.
    for (size_t i = 0; i < n; ++i) {
        const char c = data[i];
        if (c == '\n') {
            if (!discarding_) on_line({buf_.data(), buf_len_});
            discarding_ = false;
            buf_len_ = 0;
            continue;
        }
        if (discarding_) continue;
        if (buf_len_ == opt_.max_line_bytes) {
            ++verdicts_[int(LineVerdict::TooLong)];
            discarding_ = true;  // resynchronise at the next newline
            buf_len_ = 0;
            continue;
        }
        buf_[buf_len_++] = c;
    }
    if (datagram) {
        if (buf_len_ > 0 && !discarding_) on_line({buf_.data(), buf_len_});
        buf_len_ = 0;
        discarding_ = false;
    }
}

Result<size_t> PhoneSource::read(std::span<Sample> out) {
    epoll_event evs[8];
    const int ne = ::epoll_wait(epoll_.get(), evs, 8, 0);
    for (int i = 0; i < ne; ++i) {
        const int fd = evs[i].data.fd;
        if (fd == timer_.get()) {
            uint64_t exp;
            (void)!::read(timer_.get(), &exp, sizeof exp);
            on_retry_timer();
        } else if (fd == pending_.get()) {
            uint64_t v;
            (void)!::read(pending_.get(), &v, sizeof v);
        } else if (listen_.valid() && fd == listen_.get()) {
            sockaddr_in peer{};
            socklen_t peer_len = sizeof peer;
            UniqueFd c(
                ::accept4(listen_.get(), reinterpret_cast<sockaddr*>(&peer), &peer_len, SOCK_NONBLOCK | SOCK_CLOEXEC));
            if (!c.valid() || !allowed_peer(peer)) continue;
            if (conn_.valid()) {
                log_.notice("a new phone connection replaces the old one");
                watch(conn_.get(), false);
            }
            conn_ = std::move(c);
            adopt_connection();
            log_.notice("phone connected");
        } else if (conn_.valid() && fd == conn_.get()) {
            const bool hup = evs[i].events & (EPOLLHUP | EPOLLERR);
            // Bounded per wake-up; stop pulling while the ready ring is nearly full.
            for (int round = 0; round < 16 && ready_len_ + 512 < ready_.size(); ++round) {
                const bool udp = opt_.transport == PhoneOptions::Transport::Udp;
                const ssize_t got = udp ? receive_datagram() : ::read(conn_.get(), dgram_.data(), dgram_.size());
                if (got == -2) continue;  // from a peer not allowed
                if (got > 0) {
                    backoff_.reset();
                    on_bytes(dgram_.data(), size_t(got), udp);
                    continue;
                }
                if (got < 0 && (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR)) {
                    if (hup) drop_connection("the phone hung up");  // a tty hang-up with nothing left to read
                    break;
                }
                if (udp) break;  // a datagram socket does not hang up
                drop_connection(got == 0 ? "the phone hung up" : std::string("read: ") + std::strerror(errno));
                break;
            }
        }
    }
    size_t n = 0;
    while (n < out.size() && ready_len_ > 0) {
        out[n++] = ready_[ready_head_];
        ready_head_ = (ready_head_ + 1) % ready_.size();
        --ready_len_;
    }
    if (ready_len_ > 0) {  // more than fit: stay readable
        const uint64_t one = 1;
        (void)!::write(pending_.get(), &one, sizeof one);
    }
    return n;
}

bool PhoneSource::allowed_peer(const sockaddr_in& peer) {
    if (peer_allowed(opt_.allow, ntohl(peer.sin_addr.s_addr))) return true;
    ++refused_peers_;
    char addr[INET_ADDRSTRLEN] = "?";
    ::inet_ntop(AF_INET, &peer.sin_addr, addr, sizeof addr);
    refused_log_(monotonic_ns(), "refused %s from %s:%u: not in allow=", listen_.valid() ? "a connection" : "datagrams",
                 addr, unsigned(ntohs(peer.sin_port)));
    return false;
}

// One datagram into dgram_, with its sender checked and the kernel's drop
// count taken. Returns the length, -1 with errno set, or -2 for a refused peer.
ssize_t PhoneSource::receive_datagram() {
    sockaddr_in peer{};
    iovec iov{dgram_.data(), dgram_.size()};
    alignas(cmsghdr) char control[CMSG_SPACE(sizeof(uint32_t))];
    msghdr msg{};
    msg.msg_name = &peer;
    msg.msg_namelen = sizeof peer;
    msg.msg_iov = &iov;
    msg.msg_iovlen = 1;
    msg.msg_control = control;
    msg.msg_controllen = sizeof control;
    const ssize_t got = ::recvmsg(conn_.get(), &msg, MSG_DONTWAIT);
    if (got < 0) return got;
    for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c; c = CMSG_NXTHDR(&msg, c))
        if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SO_RXQ_OVFL) {
            uint32_t dropped = 0;
            std::memcpy(&dropped, CMSG_DATA(c), sizeof dropped);
            if (dropped > kernel_drops_) health_.count_overruns(dropped - kernel_drops_);
            kernel_drops_ = dropped;
        }
    if (!allowed_peer(peer)) return -2;
    return got;
}

SourceHealth PhoneSource::health() const {
    SourceHealth h = health_.snapshot();
    for (int v = 2; v < kLineVerdicts; ++v)
        h.extra.emplace_back("rejected_" + std::string(to_string(LineVerdict(v))), double(verdicts_[v]));
    h.extra.emplace_back("lines", double(lines_));
    h.extra.emplace_back("skipped_lines", double(verdicts_[int(LineVerdict::Skip)]));
    h.extra.emplace_back("duplicates", double(duplicates_));
    h.extra.emplace_back("refused_peers", double(refused_peers_));
    h.extra.emplace_back("kernel_drops", double(kernel_drops_));
    h.extra.emplace_back("out_of_order", double(out_of_order_));
    h.extra.emplace_back("gaps", double(gaps_));
    h.extra.emplace_back("stream_rate_hz", period_s_ > 0 ? 1.0 / period_s_ : 0.0);
    h.extra.emplace_back("clock_skew_ppm", clock_.skew_ppm());
    h.extra.emplace_back("format_" + std::string(to_string(format_)), 1);
    return h;
}

}  // namespace gyrod
