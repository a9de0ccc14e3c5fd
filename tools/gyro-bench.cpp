// gyro-bench: gyrod's latency, throughput, CPU and memory, with a bare relay
// measured in the same run as the latency baseline. Prints numbers; asserts nothing.
#include <signal.h>
#include <sys/socket.h>
#include <sys/timerfd.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gyrod/version.h>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <thread>

#include <gyrod/binary_record.h>
#include <gyrod/client.h>
#include "model/base/clock.h"
#include "model/base/file.h"
#include "tools/command_line.h"

namespace {
using gyrod::monotonic_ns;

struct Child {
    pid_t pid = -1;
    int exit_code = -1;  // when it ended on its own
    ~Child() {
        if (pid > 0) {
            ::kill(pid, SIGTERM);
            ::waitpid(pid, nullptr, 0);
        }
    }
};

// Starts gyrod on `source`, or, with `fake_iio` set, gyro-fake-iio running
// gyrod beside a fake IIO device (`fake_args`). `gyrod_pid` is gyrod's own pid.
bool start_gyrod(Child& c, const std::string& bin, const std::string& dir, const std::string& source,
                 pid_t* gyrod_pid = nullptr, const std::string& fake_iio = "",
                 const std::vector<std::string>& fake_args = {}) {
    std::vector<std::string> argv;
    if (!fake_iio.empty()) {
        argv = {fake_iio};
        argv.insert(argv.end(), fake_args.begin(), fake_args.end());
        argv.push_back("--");
    }
    for (const std::string& a :
         {bin, std::string("--source"), source, std::string("--socket"), dir + "/s", std::string("--state-dir"),
          dir + "/state", std::string("--config"), std::string("/dev/null")})
        argv.push_back(a);
    c.pid = ::fork();
    if (c.pid == 0) {
        FILE* f = std::fopen((dir + "/gyrod.log").c_str(), "w");
        if (f) ::dup2(fileno(f), 2);
        std::vector<char*> args;
        for (auto& a : argv) args.push_back(a.data());
        args.push_back(nullptr);
        ::execv(args[0], args.data());
        std::_Exit(127);
    }
    for (int i = 0; i < 200; ++i) {
        if (std::filesystem::exists(dir + "/s")) {
            if (gyrod_pid) *gyrod_pid = c.pid;
            if (gyrod_pid && !fake_iio.empty()) {  // gyrod is the fake's only child
                std::ifstream kids("/proc/" + std::to_string(c.pid) + "/task/" + std::to_string(c.pid) + "/children");
                if (!(kids >> *gyrod_pid)) return false;
            }
            return true;
        }
        int status = 0;
        if (::waitpid(c.pid, &status, WNOHANG) == c.pid) {
            c.pid = -1;
            c.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
            return false;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(25));
    }
    return false;
}

// Run time of every thread of `pid` so far (ns), from the scheduler's own
// accounting; /proc/PID/stat counts whole 10 ms ticks, too coarse at a few %.
int64_t process_cpu_ns(pid_t pid) {
    int64_t sum = 0;
    std::error_code ec;
    for (const auto& t : std::filesystem::directory_iterator("/proc/" + std::to_string(pid) + "/task", ec)) {
        std::ifstream f(t.path() / "schedstat");
        long long ns = 0;
        if (f >> ns) sum += ns;
    }
    return sum;
}

// CPU use as a percentage of one core. (No user/kernel split: on this kernel it
// is apportioned from tick samples and is noise at these loads.)
struct Usage {
    double cpu_pct = 0;
    double rss_mib = 0, rss_anon_mib = 0;  // resident in all, and gyrod's own (not shared library pages)
};

int64_t t_ns_of(const std::string& line) {
    const auto p = line.find("\"t_ns\":");
    return p == std::string::npos ? -1 : std::strtoll(line.c_str() + p + 7, nullptr, 10);
}

// A server that has just bound its path may not be listening yet.
gyrod::client::Result<gyrod::client::Connection> connect_retry(const std::string& socket) {
    for (int i = 0;; ++i) {
        auto c = gyrod::client::Connection::connect(socket);
        if (c.ok() || i == 100) return c;
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
}

// n clients watch; each records receive - t_ns for every RATE line after warm-up.
std::vector<double> latencies_us(const std::string& socket, int n, double seconds, bool send_watch) {
    std::vector<std::vector<double>> per(static_cast<size_t>(n));
    std::vector<std::thread> th;
    std::atomic<int> ready{0};
    for (int i = 0; i < n; ++i)
        th.emplace_back([&, i] {
            auto c = connect_retry(socket);
            if (!c.ok()) return;
            if (send_watch) {
                (void)c->read_line(2000);
                (void)c->send(R"({"cmd":"watch"})");
            }
            ++ready;
            const int64_t warm = monotonic_ns() + int64_t(1e9), end = warm + int64_t(seconds * 1e9);
            while (monotonic_ns() < end) {
                auto l = c->read_line(500);
                if (!l.ok()) return;
                if (!*l) continue;
                const int64_t now = monotonic_ns(), t = t_ns_of(**l);
                if (t > 0 && now > warm) per[size_t(i)].push_back(double(now - t) * 1e-3);
            }
        });
    for (auto& t : th) t.join();
    std::vector<double> all;
    for (auto& v : per) all.insert(all.end(), v.begin(), v.end());
    std::sort(all.begin(), all.end());
    return all;
}

double pct(const std::vector<double>& v, double p) {
    return v.empty() ? 0 : v[std::min(v.size() - 1, size_t(p / 100.0 * double(v.size())))];
}

// The baseline: a bare relay that writes a RATE-shaped line per 1 kHz tick to
// every connected client through a Unix socket, and does nothing else. (It
// used to send one line per wake-up, dropping the ticks a late wake-up owed:
// those are the late samples, so its tail looked better than any forwarder's.)
void relay(const std::string& path, int clients, std::atomic<bool>& stop) {
    int ls = ::socket(AF_UNIX, SOCK_STREAM, 0);
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    std::strncpy(a.sun_path, path.c_str(), sizeof a.sun_path - 1);
    ::bind(ls, reinterpret_cast<sockaddr*>(&a), sizeof a);
    ::listen(ls, 64);
    std::vector<int> fds;
    while (int(fds.size()) < clients) {
        const int fd = ::accept(ls, nullptr, nullptr);
        if (fd >= 0)
            fds.push_back(fd);
        else if (stop)
            return;
    }
    int tfd = ::timerfd_create(CLOCK_MONOTONIC, 0);
    itimerspec its{};
    its.it_interval.tv_nsec = 1000000;
    its.it_value = its.it_interval;
    uint64_t seq = 0;
    // Stamped like gyrod's sim samples: the scheduled tick, not the send time,
    // so both latencies include the timer wake-up.
    const int64_t t0 = monotonic_ns();
    ::timerfd_settime(tfd, 0, &its, nullptr);
    std::vector<char> lines;
    while (!stop) {
        uint64_t exp;
        if (::read(tfd, &exp, sizeof exp) != sizeof exp) break;
        // Every tick is a sample, a late wake-up forwards all it owes (as gyrod
        // does), in one send per client.
        lines.clear();
        for (uint64_t k = 0; k < exp; ++k, ++seq) {
            char line[400];
            const int n = std::snprintf(line, sizeof line,
                                        "{\"class\":\"RATE\",\"device\":\"relay\",\"seq\":%" PRIu64 ",\"t_ns\":%" PRId64
                                        ",\"gyro\":[0.001,0.002,0.003],\"bias\":[0.01,0.02,0.03],"
                                        "\"bias_sigma\":[1e-4,1e-4,1e-4],\"state\":\"calibrated\"}\n",
                                        seq, t0 + int64_t(seq + 1) * 1000000);
            lines.insert(lines.end(), line, line + n);
        }
        for (int fd : fds) (void)!::send(fd, lines.data(), lines.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
    }
    for (int fd : fds) ::close(fd);
    ::close(tfd);
    ::close(ls);
}

std::atomic<bool> g_relay_stop{false};
extern "C" void on_relay_term(int) { g_relay_stop = true; }

// The relay runs in a process of its own, as gyrod does, so that waking a
// client costs both the same switch between address spaces (a thread of this
// benchmark would share the clients' one, which is much cheaper on a VM).
bool start_relay(Child& c, const std::string& path, int clients) {
    c.pid = ::fork();
    if (c.pid == 0) {
        struct sigaction sa {};
        sa.sa_handler = on_relay_term;  // no SA_RESTART: the blocked accept or timer read returns
        ::sigaction(SIGTERM, &sa, nullptr);
        relay(path, clients, g_relay_stop);
        std::_Exit(0);
    }
    for (int i = 0; i < 200; ++i) {
        if (std::filesystem::exists(path)) return true;
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return false;
}

// Median per-client records per second received over `seconds`.
double throughput(const std::string& socket, int n, bool binary, double seconds) {
    std::vector<double> rates(static_cast<size_t>(n), 0.0);
    std::vector<std::thread> th;
    for (int i = 0; i < n; ++i)
        th.emplace_back([&, i] {
            auto c = connect_retry(socket);
            if (!c.ok()) return;
            (void)c->read_line(2000);
            (void)c->send(binary ? R"({"cmd":"watch","format":"binary"})" : R"({"cmd":"watch"})");
            (void)c->read_line(2000);  // WATCH ack
            // Raw reads: count newlines or 96-byte records without parsing.
            char buf[1 << 16];
            uint64_t bytes = 0, lines = 0;
            const int64_t start = monotonic_ns() + int64_t(5e8), end = start + int64_t(seconds * 1e9);
            while (monotonic_ns() < end) {
                const ssize_t got = ::recv(c->fd(), buf, sizeof buf, 0);
                if (got <= 0) break;
                if (monotonic_ns() < start) continue;
                bytes += uint64_t(got);
                if (!binary) lines += uint64_t(std::count(buf, buf + got, '\n'));
            }
            rates[size_t(i)] = double(binary ? bytes / gyrod::wire::kBinaryRecordBytes : lines) / seconds;
        });
    for (auto& t : th) t.join();
    std::sort(rates.begin(), rates.end());
    return rates[rates.size() / 2];
}

// `clients` threads that watch and read everything until `stop`.
std::vector<std::thread> drainers(const std::string& socket, int clients, std::atomic<bool>& stop, bool send_watch) {
    std::vector<std::thread> th;
    for (int i = 0; i < clients; ++i)
        th.emplace_back([&socket, &stop, send_watch] {
            auto c = connect_retry(socket);
            if (!c.ok()) return;
            if (send_watch) (void)c->send(R"({"cmd":"watch"})");
            char buf[1 << 16];
            while (!stop && ::recv(c->fd(), buf, sizeof buf, 0) > 0) {}
        });
    return th;
}

Usage usage(pid_t pid, double seconds, int clients, const std::string& socket, bool send_watch = true) {
    std::atomic<bool> stop{false};
    auto th = drainers(socket, clients, stop, send_watch);
    std::this_thread::sleep_for(std::chrono::milliseconds(1500));
    // The median over windows of about a second: on a shared VM a burst of
    // stolen time lands in whichever process was running and inflates one window.
    const int windows = std::max(1, int(std::lround(seconds)));
    std::vector<double> pct_per_window;
    for (int w = 0; w < windows; ++w) {
        const int64_t cpu0 = process_cpu_ns(pid), w0 = monotonic_ns();
        std::this_thread::sleep_for(std::chrono::duration<double>(seconds / windows));
        pct_per_window.push_back(double(process_cpu_ns(pid) - cpu0) / double(monotonic_ns() - w0) * 100.0);
    }
    std::sort(pct_per_window.begin(), pct_per_window.end());
    Usage u;
    u.cpu_pct = pct_per_window[pct_per_window.size() / 2];
    std::ifstream st("/proc/" + std::to_string(pid) + "/status");
    std::string line;
    while (std::getline(st, line))
        if (line.rfind("VmRSS:", 0) == 0)
            u.rss_mib = std::stod(line.substr(6)) / 1024.0;
        else if (line.rfind("RssAnon:", 0) == 0)
            u.rss_anon_mib = std::stod(line.substr(8)) / 1024.0;
    stop = true;
    for (auto& t : th) t.join();
    return u;
}
// 1. Latency at 1 kHz with 16 clients, gyrod against the bare relay.
bool measure_latency(const std::string& bin, const std::string& dir, double seconds, int latency_rounds,
                     nlohmann::json& out) {
    // gyrod and the bare relay take turns
    // in short rounds, so both see the same spells of machine noise. The
    // headline is the median over rounds of each round's p99 ratio, with the
    // rounds' range beside it: one pooled p99 swings with a single noisy spell.
    std::vector<double> lat_g, lat_r, round_ratios;
    {
        std::filesystem::create_directories(dir + "/lat");
        Child g;
        if (!start_gyrod(g, bin, dir + "/lat", "sim:rate=1000")) {
            std::fprintf(stderr, "gyro-bench: gyrod did not start\n");
            return false;
        }
        const double round_s = std::max(0.5, 2 * seconds / latency_rounds);
        for (int round = 0; round < latency_rounds; ++round) {
            auto g_round = latencies_us(dir + "/lat/s", 16, round_s, true);
            lat_g.insert(lat_g.end(), g_round.begin(), g_round.end());
            const std::string path = dir + "/relay" + std::to_string(round) + ".sock";
            Child r;
            if (!start_relay(r, path, 16)) continue;
            auto r_round = latencies_us(path, 16, round_s, false);
            lat_r.insert(lat_r.end(), r_round.begin(), r_round.end());
            std::sort(g_round.begin(), g_round.end());
            std::sort(r_round.begin(), r_round.end());
            if (pct(r_round, 99) > 0 && !g_round.empty()) round_ratios.push_back(pct(g_round, 99) / pct(r_round, 99));
        }
        std::sort(lat_g.begin(), lat_g.end());
        std::sort(lat_r.begin(), lat_r.end());
    }
    out["latency_us"] = {{"gyrod", {{"p50", pct(lat_g, 50)}, {"p99", pct(lat_g, 99)}, {"p99.9", pct(lat_g, 99.9)}}},
                         {"relay", {{"p50", pct(lat_r, 50)}, {"p99", pct(lat_r, 99)}, {"p99.9", pct(lat_r, 99.9)}}}};
    out["p99_ratio_pooled"] = pct(lat_r, 99) > 0 ? pct(lat_g, 99) / pct(lat_r, 99) : 0;
    out["p99_ratio_rounds"] = round_ratios;
    std::sort(round_ratios.begin(), round_ratios.end());
    out["p99_ratio"] = pct(round_ratios, 50);  // the median round
    out["p99_ratio_range"] = {round_ratios.empty() ? 0.0 : round_ratios.front(),
                              round_ratios.empty() ? 0.0 : round_ratios.back()};
    out["latency_samples"] = {{"gyrod", lat_g.size()}, {"relay", lat_r.size()}};

    return true;
}

// 2. Throughput with as-fast-as-possible input.
void measure_throughput(const std::string& bin, const std::string& dir, double seconds, nlohmann::json& out) {
    for (const bool binary : {false, true})
        for (int n : {1, 16, 64}) {
            const std::string d = dir + "/tp" + std::to_string(n) + (binary ? "b" : "j");
            std::filesystem::create_directories(d);
            Child g;
            if (!start_gyrod(g, bin, d, "sim:speed=0,accel=0,temp=0")) continue;
            out["samples_per_s"][binary ? "binary" : "json"][std::to_string(n)] =
                throughput(d + "/s", n, binary, seconds);
        }
}

bool measure_cpu(const std::string& bin, const std::string& dir, double seconds, nlohmann::json& out) {
    // 3. CPU and RSS with 4 clients: at 200 Hz and 1 kHz with a wake-up per
    // sample (a data-ready interrupt), and at 1 kHz delivered in 20 ms batches
    // as an IIO buffer does. The bare relay at 1 kHz per sample is the floor;
    // 1 kHz gyro-only (no accel or temperature to carry) shows what the whole
    // IMU in each RATE line costs.
    const std::pair<const char*, const char*> cpu_cases[] = {
        {"200hz_4clients", "sim:rate=200"},
        {"1000hz_4clients", "sim:rate=1000"},
        {"1000hz_gyro_only_4clients", "sim:rate=1000,accel=0,temp=0"},  // without accel and temp in RATE
        {"1000hz_fifo20_4clients", "sim:rate=1000,fifo=20"},
    };
    auto record = [&](const char* key, const Usage& u) {
        out["cpu_pct"][key] = u.cpu_pct;
        out["rss_mib"][key] = u.rss_mib;
        out["rss_anon_mib"][key] = u.rss_anon_mib;
    };
    for (const auto& [key, source] : cpu_cases) {
        const std::string d = dir + "/cpu-" + key;
        std::filesystem::create_directories(d);
        Child g;
        if (!start_gyrod(g, bin, d, source)) continue;
        record(key, usage(g.pid, seconds, 4, d + "/s"));
    }
    // The same at 1 kHz through the real IIO driver and libiio, from a fake
    // device (root only: it needs a private mount namespace): the default
    // 20 ms buffer, and a 1 ms buffer, about a wake-up per sample.
    const std::pair<const char*, const char*> iio_cases[] = {
        {"iio_1000hz_buffer20ms_4clients", "iio:,buffer_ms=20"},
        {"iio_1000hz_buffer1ms_4clients", "iio:,buffer_ms=1"},
    };
    // Beside this program (installed: both in bin/; a build: both in tools/),
    // else in the build tree of the gyrod measured.
    const std::string fake_iio = gyrod::data_file_beside_binary(
        "gyro-fake-iio", (std::filesystem::path(bin).parent_path().parent_path() / "tools/gyro-fake-iio").c_str());
    for (const auto& [key, source] : iio_cases) {
        if (::geteuid() != 0 || !std::filesystem::exists(fake_iio)) {
            out["skipped"][key] = ::geteuid() != 0 ? "needs root for the fake IIO device" : "no " + fake_iio;
            continue;
        }
        const std::string d = dir + "/cpu-" + key;
        std::filesystem::create_directories(d);
        Child g;
        pid_t gyrod_pid = -1;
        if (!start_gyrod(g, bin, d, source, &gyrod_pid, fake_iio, {"--sim", "sim:rate=1000"})) {
            if (g.exit_code == 77) {  // gyro-fake-iio's "cannot make a private mount namespace"
                out["skipped"][key] = "no private mount namespace for the fake IIO device";
                continue;
            }
            std::fprintf(stderr, "gyro-bench: gyrod on the fake IIO device did not start (exit %d)\n", g.exit_code);
            return false;
        }
        record(key, usage(gyrod_pid, seconds, 4, d + "/s"));
    }
    {
        const std::string path = dir + "/relay-cpu.sock";
        Child r;
        if (start_relay(r, path, 4))
            out["cpu_pct"]["relay_1000hz_4clients"] = usage(r.pid, seconds, 4, path, false).cpu_pct;
    }
    return true;
}

void print_report(const nlohmann::json& out) {
    std::printf("latency, 1 kHz, 16 JSON clients (us)   p50      p99    p99.9\n");
    for (const char* who : {"gyrod", "relay"})
        std::printf("  %-36s %8.1f %8.1f %8.1f\n", who, out["latency_us"][who]["p50"].get<double>(),
                    out["latency_us"][who]["p99"].get<double>(), out["latency_us"][who]["p99.9"].get<double>());
    std::printf("  p99 ratio gyrod / relay, median of %zu rounds %5.2f (rounds %.2f to %.2f; pooled %.2f)\n\n",
                out["p99_ratio_rounds"].size(), out["p99_ratio"].get<double>(), out["p99_ratio_range"][0].get<double>(),
                out["p99_ratio_range"][1].get<double>(), out["p99_ratio_pooled"].get<double>());
    std::printf("throughput, median per client (samples/s)   1 client   16 clients   64 clients\n");
    for (const char* f : {"json", "binary"}) {
        std::printf("  %-41s", f);
        for (const char* n : {"1", "16", "64"}) std::printf(" %11.0f", out["samples_per_s"][f].value(n, 0.0));
        std::printf("\n");
    }
    std::printf("\nwith 4 clients (CPU: median of 1 s windows)   CPU %%    RSS MiB  (anon)\n");
    auto cpu_row = [&](const char* label, const char* k) {
        std::printf("  %-38s %6.2f", label, out["cpu_pct"].value(k, 0.0));
    };
    for (const char* k : {"200hz_4clients", "1000hz_4clients", "1000hz_gyro_only_4clients", "1000hz_fifo20_4clients",
                          "iio_1000hz_buffer20ms_4clients", "iio_1000hz_buffer1ms_4clients"}) {
        if (!out["cpu_pct"].contains(k)) {
            std::printf("  gyrod %-32s skipped: %s\n", k,
                        out.contains("skipped") ? out["skipped"].value(k, "did not start").c_str() : "did not start");
            continue;
        }
        cpu_row((std::string("gyrod ") + k).c_str(), k);
        std::printf(" %10.1f %7.1f\n", out["rss_mib"].value(k, 0.0), out["rss_anon_mib"].value(k, 0.0));
    }
    cpu_row("bare relay 1000hz_4clients", "relay_1000hz_4clients");
    std::printf("\n");
    const double relay = out["cpu_pct"].value("relay_1000hz_4clients", 0.0);
    const double imu = out["cpu_pct"].value("1000hz_4clients", 0.0),
                 gyro = out["cpu_pct"].value("1000hz_gyro_only_4clients", 0.0);
    if (relay > 0 && gyro > 0)
        std::printf(
            "  1 kHz, 4 clients, CPU against the relay: whole IMU %.2f, gyro only %.2f (the new fields: x%.2f)\n",
            imu / relay, gyro / relay, imu / gyro);
}

}  // namespace

int main(int argc, char** argv) {
    gyrod::cli::App app{"gyro-bench - gyrod latency, throughput, CPU and memory"};
    app.set_version_flag("--version", std::string("gyro-bench ") + GYROD_VERSION_FULL);
    // The installed layout's gyrod (bin/../sbin), else the one this build made.
    std::string bin = gyrod::data_file_beside_binary("../sbin/gyrod", GYROD_BIN_PATH);
    double seconds = 5;
    bool json_out = false;
    app.add_option("--gyrod", bin, "gyrod binary")->capture_default_str();
    app.add_option("--seconds", seconds, "measuring time per case (s)")->capture_default_str();
    int latency_rounds = 10;
    app.add_option("--latency-rounds", latency_rounds, "alternating gyrod/relay latency rounds")
        ->capture_default_str()
        ->check(gyrod::cli::range(1, 100));
    app.add_flag("--json", json_out, "one JSON object");
    if (const gyrod::cli::Parsed parsed = app.parse(argc, argv); parsed.stop) return parsed.exit_code;
    ::signal(SIGPIPE, SIG_IGN);
    char tmpl[] = "/tmp/gyro-bench-XXXXXX";
    const std::string dir = ::mkdtemp(tmpl);
    nlohmann::json out;

    const bool ok = measure_latency(bin, dir, seconds, latency_rounds, out) &&
                    (measure_throughput(bin, dir, seconds, out), measure_cpu(bin, dir, seconds, out));
    std::filesystem::remove_all(dir);
    if (!ok) return 1;
    if (json_out)
        std::puts(out.dump(1).c_str());
    else
        print_report(out);
    return 0;
}
