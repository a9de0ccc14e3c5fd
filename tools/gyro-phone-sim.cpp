// gyro-phone-sim: plays a sim: scenario (or a recording) out as a phone app
// would, in any of the formats gyrod reads, over a pty, UDP or TCP. For tests
// and for trying gyrod without a phone:
//
//   gyro-phone-sim --format hyperimu --to pty:/tmp/phone0 &
//   gyrod --source serial:/tmp/phone0,115200,format=hyperimu ...
//
// --to pty:LINK          a pty whose slave is symlinked at LINK (gyrod: serial:LINK)
// --to udp:HOST:PORT     datagrams, one line each (gyrod: udp::PORT)
// --to tcp:HOST:PORT     connects, as HyperIMU does (gyrod: tcp-listen::PORT)
// --to tcp-listen::PORT  accepts gyrod (gyrod: tcp:127.0.0.1:PORT)
//
// A phone's clock runs at --skew-ppm and lines leave late by a half-normal
// --jitter-ms; --garbage-pct inserts bad lines; --unplug-at/--unplug-for drops
// the link mid-stream. --truth writes, per valid sample, its true CLOCK_MONOTONIC
// time, rate and bias.
#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <pty.h>
#include <signal.h>
#include <sys/socket.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include <gyrod/version.h>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <string>

#include "drivers/csv_recording.h"
#include "drivers/sim_source.h"
#include "drivers/source_uri.h"
#include "model/base/clock.h"
#include "model/base/rng.h"
#include "tools/command_line.h"

namespace {
using gyrod::monotonic_ns;

volatile sig_atomic_t g_stop = 0;
void on_stop(int) { g_stop = 1; }

void sleep_until(int64_t t_ns) {
    timespec ts{};
    ts.tv_sec = t_ns / 1'000'000'000;
    ts.tv_nsec = t_ns % 1'000'000'000;
    while (::clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {}
}

struct Link {
    std::string kind, target;  // pty/udp/tcp/tcp-listen, and the rest
    int fd = -1, listen_fd = -1;
    sockaddr_in peer{};
    uint64_t dropped = 0;

    bool open() {
        if (kind == "pty") {
            int master = -1, slave = -1;
            termios raw{};
            ::cfmakeraw(&raw);
            char name[256];
            if (::openpty(&master, &slave, name, &raw, nullptr) != 0) return false;
            ::fcntl(master, F_SETFL, O_NONBLOCK);
            ::close(slave);  // gyrod opens it by name
            ::unlink(target.c_str());
            if (::symlink(name, target.c_str()) != 0) return false;
            fd = master;
            std::fprintf(stderr, "gyro-phone-sim: pty %s at %s\n", name, target.c_str());
            return true;
        }
        const size_t colon = target.rfind(':');
        const std::string host = target.substr(0, colon);
        const int port = std::atoi(target.c_str() + colon + 1);
        peer.sin_family = AF_INET;
        peer.sin_port = htons(uint16_t(port));
        peer.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
        if (!host.empty()) ::inet_pton(AF_INET, host.c_str(), &peer.sin_addr);
        if (kind == "udp") {
            fd = ::socket(AF_INET, SOCK_DGRAM, 0);
            return fd >= 0;
        }
        if (kind == "tcp") {
            for (int i = 0; i < 200; ++i) {  // gyrod may not be listening yet
                fd = ::socket(AF_INET, SOCK_STREAM, 0);
                if (::connect(fd, reinterpret_cast<sockaddr*>(&peer), sizeof peer) == 0) return true;
                ::close(fd);
                fd = -1;
                ::usleep(50000);
            }
            return false;
        }
        if (kind == "tcp-listen") {
            if (listen_fd < 0) {
                listen_fd = ::socket(AF_INET, SOCK_STREAM, 0);
                const int one = 1;
                ::setsockopt(listen_fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
                peer.sin_addr.s_addr = htonl(INADDR_ANY);
                if (::bind(listen_fd, reinterpret_cast<sockaddr*>(&peer), sizeof peer) != 0 ||
                    ::listen(listen_fd, 1) != 0)
                    return false;
                std::fprintf(stderr, "gyro-phone-sim: listening on port %d\n", port);
            }
            fd = ::accept(listen_fd, nullptr, nullptr);
            return fd >= 0;
        }
        return false;
    }
    void close_hard() {
        if (fd < 0) return;
        if (kind == "tcp" || kind == "tcp-listen") {  // a reset, as a phone leaving wifi does
            linger l{1, 0};
            ::setsockopt(fd, SOL_SOCKET, SO_LINGER, &l, sizeof l);
        }
        ::close(fd);
        fd = -1;
        if (kind == "pty") ::unlink(target.c_str());  // as udev removes an unplugged tty's node and links
    }
    void send(const std::string& line) {
        if (fd < 0) return;
        ssize_t n;
        if (kind == "udp")
            n = ::sendto(fd, line.data(), line.size(), 0, reinterpret_cast<sockaddr*>(&peer), sizeof peer);
        else if (kind == "pty")
            n = ::write(fd, line.data(), line.size());
        else
            n = ::send(fd, line.data(), line.size(), MSG_NOSIGNAL);
        if (n != ssize_t(line.size())) ++dropped;
    }
};

std::string garbage_line(gyrod::Rng& rng, const std::string& valid) {
    switch (rng.next_u64() % 6) {
        case 0: {  // binary noise, never a newline
            std::string g;
            for (int i = 0; i < 40; ++i) {
                char c = char(rng.next_u64() % 256);
                g += c == '\n' ? '\x01' : c;
            }
            return g + "\n";
        }
        case 1: return valid.substr(0, valid.size() / 2) + "\n";  // truncated
        case 2: return std::string(3000, '7') + "\n";             // over-long
        case 3: {                                                 // NaN in a field
            std::string g = valid;
            const size_t c = g.find(',');
            return c == std::string::npos ? "nan\n" : g.substr(0, c + 1) + "nan" + g.substr(g.find(',', c + 1));
        }
        case 4: return "1,2,3,4,5,6,7,8,9,10,11\n";  // wrong field count
        default: {                                   // absurd magnitude
            std::string g = valid;
            const size_t c = g.rfind(',');
            return g.substr(0, c + 1) + "999.0\n";
        }
    }
}
struct Args {
    std::string sim = "sim:", file, format = "hyperimu", to, truth_path;
    double seconds = 30, skew_ppm = 0, jitter_ms = 0, garbage_pct = 0, unplug_at = -1, unplug_for = 1;
    double dup_pct = 0, reorder_pct = 0;
    uint64_t seed = 1;
};

void add_args(gyrod::cli::App& app, Args& a) {
    app.add_option("--sim", a.sim, "sim: URI to play (its rate is the phone's)")->capture_default_str();
    app.add_option("--file", a.file, "a recording to play instead (CSV, as file: reads)");
    app.add_option("--format", a.format, "hyperimu, sensorstream, phyphox or csv")->capture_default_str();
    app.add_option("--to", a.to, "pty:LINK, udp:HOST:PORT, tcp:HOST:PORT or tcp-listen::PORT")->required();
    app.add_option("--seconds", a.seconds, "how long to stream (s)")->capture_default_str();
    app.add_option("--skew-ppm", a.skew_ppm, "phone clock rate error (ppm)")->capture_default_str();
    app.add_option("--jitter-ms", a.jitter_ms, "send delay, half-normal sigma (ms)")->capture_default_str();
    app.add_option("--garbage-pct", a.garbage_pct, "bad lines inserted, percent of valid ones")->capture_default_str();
    app.add_option("--dup-pct", a.dup_pct, "lines sent twice, percent")->capture_default_str();
    app.add_option("--reorder-pct", a.reorder_pct, "lines held back and sent after the next one, percent")
        ->capture_default_str();
    app.add_option("--unplug-at", a.unplug_at, "drop the link at this time (s); < 0 never")->capture_default_str();
    app.add_option("--unplug-for", a.unplug_for, "and bring it back after this long (s)")->capture_default_str();
    app.add_option("--truth", a.truth_path, "write t_ns,gx,gy,gz,bx,by,bz per valid sample sent");
    app.add_option("--seed", a.seed, "garbage and jitter seed")->capture_default_str();
}

// The samples to play: a recording, or the simulator generating them live.
struct Samples {
    std::vector<gyrod::ImuSample> recorded;
    std::unique_ptr<gyrod::GyroSimulator> gen;
    double rate_hz = 200;
};

gyrod::Status load_samples(const Args& a, Samples& out) {
    if (!a.file.empty()) {
        auto r = gyrod::read_csv_recording(a.file);
        if (!r.ok()) return r.error();
        out.recorded = std::move(r->samples);
        out.rate_hz = r->rate_hz;
        return gyrod::Ok{};
    }
    auto uri = gyrod::SourceUri::parse(a.sim);
    if (!uri.ok()) return uri.error();
    auto cfg = gyrod::sim_config_from_uri(*uri, nullptr);
    if (!cfg.ok()) return cfg.error();
    out.gen = std::make_unique<gyrod::GyroSimulator>(*cfg);
    out.rate_hz = cfg->rate_hz;
    return gyrod::Ok{};
}

// One sample as the app writes it.
std::string format_line(const std::string& format, double phone_s, const gyrod::ImuSample& s) {
    char line[256];
    const gyrod::Vec3& g = s.gyro_rad_s;
    const gyrod::Vec3& a = s.accel_m_s2;
    if (format == "hyperimu")
        std::snprintf(line, sizeof line, "%.0f,%.6f,%.6f,%.6f\n", phone_s * 1e3, g.x(), g.y(), g.z());
    else if (format == "sensorstream")
        std::snprintf(line, sizeof line, "%.5f, 3, %.4f,%.4f,%.4f, 4, %.6f,%.6f,%.6f, 5, 12.1,-3.0,40.2\n", phone_s,
                      a.x(), a.y(), a.z(), g.x(), g.y(), g.z());
    else if (format == "phyphox") {
        std::snprintf(line, sizeof line, "%.6f;%.6f;%.6f;%.6f\n", phone_s, g.x(), g.y(), g.z());
        for (char* p = line; *p; ++p)
            if (*p == '.') *p = ',';  // the European variant: ';' separator, decimal comma
    } else
        std::snprintf(line, sizeof line, "%.6f,%.6f,%.6f,%.6f,%.4f,%.4f,%.4f\n", phone_s, g.x(), g.y(), g.z(), a.x(),
                      a.y(), a.z());
    return line;
}

void send_header(const std::string& format, Link& link) {
    if (format == "hyperimu") {
        link.send("@ HyperIMU stream, sensors: gyroscope\n");
        link.send("timestamp,gyro_x,gyro_y,gyro_z\n");
    } else if (format == "phyphox") {
        link.send("\"Time (s)\";\"Gyroscope x (rad/s)\";\"Gyroscope y (rad/s)\";\"Gyroscope z (rad/s)\"\n");
    }
}

// The stream's faults as a phone link has them: garbage, reordered and duplicated lines.
struct Faults {
    Faults(const Args& args, gyrod::Rng& r) : a(args), rng(r) {}
    const Args& a;
    gyrod::Rng& rng;
    uint64_t garbage = 0, duplicated = 0, reordered = 0;
    std::string held;  // a line held back to arrive out of order

    void send(Link& link, const std::string& line) {
        if (a.garbage_pct > 0 && rng.uniform() * 100 < a.garbage_pct) {
            link.send(garbage_line(rng, line));
            ++garbage;
        }
        if (!held.empty()) {  // the newer line overtakes the held one
            link.send(line);
            link.send(held);
            held.clear();
        } else if (a.reorder_pct > 0 && rng.uniform() * 100 < a.reorder_pct) {
            held = line;
            ++reordered;
        } else {
            link.send(line);
        }
        if (a.dup_pct > 0 && rng.uniform() * 100 < a.dup_pct) {
            link.send(line);
            ++duplicated;
        }
    }
};

// Plays every sample at its time (with jitter and skew), unplugging once if asked. Exit code.
int stream(const Args& a, Samples& in, Link& link, std::ofstream& truth) {
    gyrod::Rng rng(a.seed);
    auto normal = [&] {  // Box-Muller
        const double u1 = std::max(rng.uniform(), 1e-12), u2 = rng.uniform();
        return std::sqrt(-2 * std::log(u1)) * std::cos(2 * M_PI * u2);
    };
    const int64_t t0 = monotonic_ns() + 200'000'000;
    if (in.gen) in.gen->set_t0_ns(t0);
    // Phone clocks: HyperIMU stamps Unix ms, Sensorstream seconds since boot, the others from 0.
    const double phone_epoch_s = a.format == "hyperimu" ? 1.7e9 : a.format == "sensorstream" ? 86523.0 : 0.0;
    send_header(a.format, link);
    const auto total = uint64_t(a.seconds * in.rate_hz);
    int64_t last_send = 0;
    bool unplugged = false, replugged = false;
    Faults faults(a, rng);
    for (uint64_t i = 0; i < total && (in.gen || i < in.recorded.size()) && !g_stop; ++i) {
        gyrod::ImuSample s;
        gyrod::SimTruth t;
        if (in.gen)
            in.gen->next(s, t);
        else
            s = in.recorded[i];
        const int64_t t_true = in.gen ? s.t_ns : t0 + int64_t(double(i) / in.rate_hz * 1e9);
        const double phone_s = phone_epoch_s + double(t_true - t0) * 1e-9 * (1 + a.skew_ppm * 1e-6);
        int64_t send_at = t_true + (a.jitter_ms > 0 ? int64_t(std::abs(normal()) * a.jitter_ms * 1e6) : 0);
        send_at = std::max(send_at, last_send);  // a stream keeps its order
        last_send = send_at;
        sleep_until(send_at);
        const double since_start = double(monotonic_ns() - t0) * 1e-9;
        if (a.unplug_at >= 0 && !unplugged && since_start >= a.unplug_at) {
            std::fprintf(stderr, "gyro-phone-sim: unplugged\n");
            link.close_hard();
            unplugged = true;
        }
        if (unplugged && !replugged) {
            if (since_start < a.unplug_at + a.unplug_for) continue;  // samples taken while unplugged are lost
            if (!link.open()) {
                std::fprintf(stderr, "gyro-phone-sim: cannot reopen %s\n", a.to.c_str());
                return 1;
            }
            std::fprintf(stderr, "gyro-phone-sim: plugged back in\n");
            replugged = true;
        }
        faults.send(link, format_line(a.format, phone_s, s));
        if (truth.is_open()) {
            const gyrod::Vec3& g = s.gyro_rad_s;
            truth << t_true << ',' << g.x() << ',' << g.y() << ',' << g.z() << ',' << t.bias_rad_s.x() << ','
                  << t.bias_rad_s.y() << ',' << t.bias_rad_s.z() << '\n';
            truth.flush();  // a reader may look at any moment
        }
    }
    std::fprintf(stderr,
                 "gyro-phone-sim: done, %llu garbage lines, %llu duplicated, %llu reordered, %llu writes dropped\n",
                 (unsigned long long)faults.garbage, (unsigned long long)faults.duplicated,
                 (unsigned long long)faults.reordered, (unsigned long long)link.dropped);
    return 0;
}
}  // namespace

int main(int argc, char** argv) {
    gyrod::cli::App app{"gyro-phone-sim - a phone streaming sim: data as sensor apps do"};
    app.set_version_flag("--version", std::string("gyro-phone-sim ") + GYROD_VERSION_FULL);
    Args a;
    add_args(app, a);
    if (const gyrod::cli::Parsed parsed = app.parse(argc, argv); parsed.stop) return parsed.exit_code;
    ::signal(SIGPIPE, SIG_IGN);
    ::signal(SIGTERM, on_stop);  // stop between lines, so the truth file is complete
    ::signal(SIGINT, on_stop);
    Link link;
    const size_t colon = a.to.find(':');
    if (colon == std::string::npos) {
        std::fprintf(stderr, "gyro-phone-sim: --to wants KIND:TARGET\n");
        return 2;
    }
    link.kind = a.to.substr(0, colon);
    link.target = a.to.substr(colon + 1);
    if (a.format != "hyperimu" && a.format != "sensorstream" && a.format != "phyphox" && a.format != "csv") {
        std::fprintf(stderr, "gyro-phone-sim: unknown format '%s'\n", a.format.c_str());
        return 2;
    }
    Samples samples;
    if (auto st = load_samples(a, samples); !st.ok()) {
        std::fprintf(stderr, "gyro-phone-sim: %s\n", st.error().message.c_str());
        return a.file.empty() ? 2 : 1;
    }
    if (!link.open()) {
        std::fprintf(stderr, "gyro-phone-sim: cannot open %s: %s\n", a.to.c_str(), std::strerror(errno));
        return 1;
    }
    std::ofstream truth;
    if (!a.truth_path.empty()) truth.open(a.truth_path);
    const int code = stream(a, samples, link, truth);
    link.close_hard();
    return code;
}
