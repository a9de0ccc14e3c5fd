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

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "drivers/clock.h"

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

Result<std::pair<std::string, int>> host_port(const std::string& text, const std::string& uri) {
    const size_t colon = text.rfind(':');
    if (colon == std::string::npos) return make_error(EINVAL, "source '" + uri + "': wants HOST:PORT or :PORT");
    const std::string host = text.substr(0, colon), port = text.substr(colon + 1);
    double p = 0;
    if (!parse_double(port, p) || p < 1 || p > 65535 || p != std::floor(p))
        return make_error(EINVAL, "source '" + uri + "': port '" + port + "' is not 1..65535");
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

Result<PhoneOptions> phone_options_from_uri(SourceUri& uri) {
    PhoneOptions o;
    const std::string& s = uri.scheme();
    if (s == "serial") o.transport = PhoneOptions::Transport::Serial;
    else if (s == "udp") o.transport = PhoneOptions::Transport::Udp;
    else if (s == "tcp") o.transport = PhoneOptions::Transport::Tcp;
    else o.transport = PhoneOptions::Transport::TcpListen;
    if (o.transport == PhoneOptions::Transport::Serial) {
        o.path = uri.path();
        if (o.path.empty()) return make_error(EINVAL, "source '" + uri.text() + "': serial: wants a device path");
        if (uri.positional().size() > 1)
            return make_error(EINVAL, "source '" + uri.text() + "': unexpected '" + uri.positional()[1] + "'");
        if (!uri.positional().empty()) {
            double b = 0;
            if (!parse_double(uri.positional()[0], b) || !baud_constant(int(b)))
                return make_error(EINVAL, "source '" + uri.text() + "': baud '" + uri.positional()[0] +
                                              "' is not one of 9600 19200 38400 57600 115200 230400 460800 500000 "
                                              "921600 1000000 2000000 3000000 4000000");
            o.baud = int(b);
        }
        auto parity = uri.get_string("parity", "n");
        if (!parity.ok()) return parity.error();
        if (*parity != "n" && *parity != "e" && *parity != "o")
            return make_error(EINVAL, "source '" + uri.text() + "': parity wants n, e or o");
        o.parity = (*parity)[0];
        auto stop = uri.get_int("stop", 1, 1, 2);
        if (!stop.ok()) return stop.error();
        o.stop_bits = int(*stop);
        auto flow = uri.get_string("flow", "none");
        if (!flow.ok()) return flow.error();
        if (*flow != "none" && *flow != "rtscts" && *flow != "xonxoff")
            return make_error(EINVAL, "source '" + uri.text() + "': flow wants none, rtscts or xonxoff");
        o.flow = *flow;
    } else {
        if (!uri.positional().empty())
            return make_error(EINVAL, "source '" + uri.text() + "': unexpected '" + uri.positional()[0] + "'");
        auto hp = host_port(uri.path(), uri.text());
        if (!hp.ok()) return hp.error();
        o.host = hp->first;
        o.port = hp->second;
        if (o.transport == PhoneOptions::Transport::Tcp && o.host.empty()) o.host = "127.0.0.1";
    }
    auto fmt = uri.get_string("format", "auto");
    if (!fmt.ok()) return fmt.error();
    auto f = phone_format_from_string(*fmt);
    if (!f.ok()) return make_error(EINVAL, "source '" + uri.text() + "': " + f.error().message);
    o.format = *f;
    auto rate = uri.get_double("rate", 100, 1, 10000);
    if (!rate.ok()) return rate.error();
    o.nominal_rate_hz = *rate;
    auto units = uri.get_string("units", "rad/s");
    if (!units.ok()) return units.error();
    if (*units == "deg/s") o.line.gyro_unit_rad = M_PI / 180.0;
    else if (*units != "rad/s") return make_error(EINVAL, "source '" + uri.text() + "': units wants rad/s or deg/s");
    auto time = uri.get_string("time", "s");
    if (!time.ok()) return time.error();
    if (*time == "ms") o.line.time_unit_s = 1e-3;
    else if (*time == "ns") o.line.time_unit_s = 1e-9;
    else if (*time != "s") return make_error(EINVAL, "source '" + uri.text() + "': time wants s, ms or ns");
    auto sensors = uri.get_int("sensors", 1, 1, 16);
    if (!sensors.ok()) return sensors.error();
    o.line.hyperimu_sensors = int(*sensors);
    auto gyro = uri.get_int("gyro", 0, 0, 15);
    if (!gyro.ok()) return gyro.error();
    o.line.hyperimu_gyro_index = int(*gyro);
    auto accel = uri.get_int("accel", -1, -1, 15);
    if (!accel.ok()) return accel.error();
    o.line.hyperimu_accel_index = int(*accel);
    if (o.line.hyperimu_gyro_index >= o.line.hyperimu_sensors || o.line.hyperimu_accel_index >= o.line.hyperimu_sensors)
        return make_error(EINVAL, "source '" + uri.text() + "': gyro= and accel= must be below sensors=");
    auto ts = uri.get_int("ts", 1, 0, 1);
    if (!ts.ok()) return ts.error();
    o.line.hyperimu_timestamp = *ts != 0;
    auto dev = uri.get_string("device", "");
    if (!dev.ok()) return dev.error();
    o.device_name = *dev;
    if (auto st = uri.finish(); !st.ok()) return st.error();
    return o;
}

PhoneSource::PhoneSource(PhoneOptions options, std::string uri)
    : opt_(std::move(options)), uri_(std::move(uri)), format_(opt_.format) {
    std::string name = opt_.device_name;
    if (name.empty()) {
        switch (opt_.transport) {
            case PhoneOptions::Transport::Serial: name = "serial" + opt_.path; break;
            case PhoneOptions::Transport::Udp: name = "udp-" + std::to_string(opt_.port); break;
            case PhoneOptions::Transport::Tcp: name = "tcp-" + opt_.host + "-" + std::to_string(opt_.port); break;
            case PhoneOptions::Transport::TcpListen: name = "tcp-listen-" + std::to_string(opt_.port); break;
        }
    }
    device_id_ = "phone-" + name;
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
        return make_error(errno, std::string("phone: epoll/timerfd/eventfd: ") + std::strerror(errno));
    watch(timer_.get(), true);
    watch(pending_.get(), true);
    using T = PhoneOptions::Transport;
    if (opt_.transport == T::Udp || opt_.transport == T::TcpListen) {
        auto addr = resolve(opt_.host, opt_.port, true);
        if (!addr.ok()) return addr.error();
        const bool udp = opt_.transport == T::Udp;
        UniqueFd s(::socket(AF_INET, (udp ? SOCK_DGRAM : SOCK_STREAM) | SOCK_NONBLOCK | SOCK_CLOEXEC, 0));
        if (!s.valid()) return make_error(errno, std::string("phone: socket: ") + std::strerror(errno));
        const int one = 1;
        ::setsockopt(s.get(), SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
        if (::bind(s.get(), reinterpret_cast<const sockaddr*>(&*addr), sizeof *addr) != 0)
            return make_error(errno, uri_ + ": bind to port " + std::to_string(opt_.port) + ": " + std::strerror(errno));
        if (!udp && ::listen(s.get(), 4) != 0) return make_error(errno, uri_ + ": listen: " + std::strerror(errno));
        if (udp) {
            conn_ = std::move(s);
            watch(conn_.get(), true);
        } else {
            listen_ = std::move(s);
            watch(listen_.get(), true);
            health_.connected = false;
            health_.last_error = "waiting for a phone to connect";
        }
        return Ok{};
    }
    if (opt_.transport == T::Serial && ::access(opt_.path.c_str(), F_OK) != 0)
        return make_error(errno, uri_ + ": " + opt_.path + ": " + std::strerror(errno));
    if (auto st = connect_now(); !st.ok()) {
        if (opt_.transport == T::Serial) return st;  // a wrong tty is a startup error
        std::fprintf(stderr, "gyrod: warning: %s: %s; retrying\n", device_id_.c_str(), st.error().message.c_str());
        schedule_retry();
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
    last_phone_s_ = -1e300;
    if (!health_.connected) ++health_.reconnects;
    health_.connected = true;
}

void PhoneSource::schedule_retry() {
    itimerspec its{};
    its.it_value.tv_sec = time_t(backoff_s_);
    its.it_value.tv_nsec = long((backoff_s_ - double(its.it_value.tv_sec)) * 1e9);
    ::timerfd_settime(timer_.get(), 0, &its, nullptr);
    backoff_s_ = std::min(backoff_s_ * 2, opt_.retry_max_s);
}

void PhoneSource::drop_connection(const std::string& why) {
    if (conn_.valid()) {
        watch(conn_.get(), false);
        conn_.reset();
    }
    if (health_.connected || health_.last_error != why)
        std::fprintf(stderr, "gyrod: warning: %s: %s; serving on, %s\n", device_id_.c_str(), why.c_str(),
                     opt_.transport == PhoneOptions::Transport::TcpListen ? "waiting for the phone" : "reconnecting");
    health_.connected = false;
    health_.last_error = why;
    if (opt_.transport != PhoneOptions::Transport::TcpListen) schedule_retry();
}

void PhoneSource::on_line(std::string_view line) {
    ++lines_;
    if (format_ == PhoneFormat::Auto) {
        const PhoneFormat f = detect_phone_format(line);
        if (f == PhoneFormat::Auto) {
            if (lines_ > 20) {  // undecidable: say so once, keep trying
                if (lines_ == 21) std::fprintf(stderr, "gyrod: warning: %s: cannot tell the stream's format yet\n", device_id_.c_str());
            }
            return;
        }
        format_ = f;
        std::fprintf(stderr, "gyrod: %s: format auto-detected as %.*s\n", device_id_.c_str(), int(to_string(f).size()),
                     to_string(f).data());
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
        if (ps.phone_time_s < last_phone_s_) {
            ++out_of_order_;
            return;
        }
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
        ++health_.overruns;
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
            if (!conn_.valid()) {
                if (auto st = connect_now(); !st.ok()) drop_connection(st.error().message);
                else std::fprintf(stderr, "gyrod: %s: connected\n", device_id_.c_str());
            }
        } else if (fd == pending_.get()) {
            uint64_t v;
            (void)!::read(pending_.get(), &v, sizeof v);
        } else if (listen_.valid() && fd == listen_.get()) {
            UniqueFd c(::accept4(listen_.get(), nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC));
            if (!c.valid()) continue;
            if (conn_.valid()) {
                std::fprintf(stderr, "gyrod: %s: a new phone connection replaces the old one\n", device_id_.c_str());
                watch(conn_.get(), false);
            }
            conn_ = std::move(c);
            adopt_connection();
            std::fprintf(stderr, "gyrod: %s: phone connected\n", device_id_.c_str());
        } else if (conn_.valid() && fd == conn_.get()) {
            const bool hup = evs[i].events & (EPOLLHUP | EPOLLERR);
            // Bounded per wake-up; stop pulling while the ready ring is nearly full.
            for (int round = 0; round < 16 && ready_len_ + 512 < ready_.size(); ++round) {
                const bool udp = opt_.transport == PhoneOptions::Transport::Udp;
                const ssize_t got = ::read(conn_.get(), dgram_.data(), dgram_.size());
                if (got > 0) {
                    backoff_s_ = 0.1;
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

SourceHealth PhoneSource::health() const {
    SourceHealth h = health_;
    for (int v = 2; v < kLineVerdicts; ++v)
        h.extra.emplace_back("rejected_" + std::string(to_string(LineVerdict(v))), double(verdicts_[v]));
    h.extra.emplace_back("lines", double(lines_));
    h.extra.emplace_back("skipped_lines", double(verdicts_[int(LineVerdict::Skip)]));
    h.extra.emplace_back("duplicates", double(duplicates_));
    h.extra.emplace_back("out_of_order", double(out_of_order_));
    h.extra.emplace_back("gaps", double(gaps_));
    h.extra.emplace_back("stream_rate_hz", period_s_ > 0 ? 1.0 / period_s_ : 0.0);
    h.extra.emplace_back("clock_skew_ppm", clock_.skew_ppm());
    h.extra.emplace_back("format_" + std::string(to_string(format_)), 1);
    return h;
}

}  // namespace gyrod
