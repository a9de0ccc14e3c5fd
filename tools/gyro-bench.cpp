// gyro-bench: gyrod's latency, throughput, CPU and memory, with a bare relay
// measured in the same run as the latency baseline. Prints numbers; asserts nothing.
#include <signal.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/timerfd.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cinttypes>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "daemon/client.h"
#include "drivers/clock.h"

namespace {
using gyrod::monotonic_ns;

struct Child {
    pid_t pid = -1;
    ~Child() {
        if (pid > 0) {
            ::kill(pid, SIGTERM);
            ::waitpid(pid, nullptr, 0);
        }
    }
};

bool start_gyrod(Child& c, const std::string& bin, const std::string& dir, const std::string& source) {
    c.pid = ::fork();
    if (c.pid == 0) {
        FILE* f = std::fopen((dir + "/gyrod.log").c_str(), "w");
        if (f) ::dup2(fileno(f), 2);
        ::execl(bin.c_str(), bin.c_str(), "--source", source.c_str(), "--socket", (dir + "/s").c_str(), "--state-dir",
                (dir + "/state").c_str(), "--config", "/dev/null", static_cast<char*>(nullptr));
        std::_Exit(127);
    }
    for (int i = 0; i < 200; ++i) {
        if (std::filesystem::exists(dir + "/s")) return true;
        std::this_thread::sleep_for(std::chrono::milliseconds(25));
    }
    return false;
}

// This thread's user and kernel CPU time, ns.
struct CpuNs {
    int64_t user = 0, sys = 0;
};
CpuNs thread_cpu_ns() {
    rusage ru{};
    ::getrusage(RUSAGE_THREAD, &ru);
    auto ns = [](const timeval& tv) { return int64_t(tv.tv_sec) * 1'000'000'000 + int64_t(tv.tv_usec) * 1000; };
    return {ns(ru.ru_utime), ns(ru.ru_stime)};
}

// CPU use as a percentage of one core, split so the kernel's share (syscalls,
// wake-ups) shows apart from gyrod's own work.
struct Usage {
    double cpu_pct = 0, user_pct = 0, sys_pct = 0;
    double rss_mib = 0, rss_anon_mib = 0;  // resident in all, and gyrod's own (not shared library pages)
};

int64_t t_ns_of(const std::string& line) {
    const auto p = line.find("\"t_ns\":");
    return p == std::string::npos ? -1 : std::strtoll(line.c_str() + p + 7, nullptr, 10);
}

// n clients watch; each records receive - t_ns for every RATE line after warm-up.
std::vector<double> latencies_us(const std::string& socket, int n, double seconds, bool send_watch) {
    std::vector<std::vector<double>> per(static_cast<size_t>(n));
    std::vector<std::thread> th;
    std::atomic<int> ready{0};
    for (int i = 0; i < n; ++i)
        th.emplace_back([&, i] {
            auto c = gyrod::client::Connection::connect(socket);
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
// every connected client through a Unix socket, and does nothing else.
// `usage_out`, if given, gets the relay thread's CPU use while serving.
void relay(const std::string& path, int clients, std::atomic<bool>& stop, Usage* usage_out = nullptr) {
    int ls = ::socket(AF_UNIX, SOCK_STREAM, 0);
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    std::strncpy(a.sun_path, path.c_str(), sizeof a.sun_path - 1);
    ::bind(ls, reinterpret_cast<sockaddr*>(&a), sizeof a);
    ::listen(ls, 64);
    std::vector<int> fds;
    while (int(fds.size()) < clients) fds.push_back(::accept(ls, nullptr, nullptr));
    int tfd = ::timerfd_create(CLOCK_MONOTONIC, 0);
    itimerspec its{};
    its.it_interval.tv_nsec = 1000000;
    its.it_value = its.it_interval;
    uint64_t seq = 0;
    // Stamped like gyrod's sim samples: the scheduled tick, not the send time,
    // so both latencies include the timer wake-up.
    const int64_t t0 = monotonic_ns();
    ::timerfd_settime(tfd, 0, &its, nullptr);
    const CpuNs cpu0 = thread_cpu_ns();
    while (!stop) {
        uint64_t exp;
        if (::read(tfd, &exp, sizeof exp) != sizeof exp) break;
        char line[400];
        const int n = std::snprintf(line, sizeof line,
                                    "{\"class\":\"RATE\",\"device\":\"relay\",\"seq\":%" PRIu64 ",\"t_ns\":%" PRId64
                                    ",\"gyro\":[0.001,0.002,0.003],\"bias\":[0.01,0.02,0.03],"
                                    "\"bias_sigma\":[1e-4,1e-4,1e-4],\"state\":\"calibrated\"}\n",
                                    seq, t0 + int64_t(seq + 1) * 1000000);
        seq += exp;
        for (int fd : fds) (void)!::send(fd, line, size_t(n), MSG_NOSIGNAL | MSG_DONTWAIT);
    }
    if (usage_out) {
        const CpuNs cpu1 = thread_cpu_ns();
        const double wall_ns = double(monotonic_ns() - t0);
        usage_out->user_pct = double(cpu1.user - cpu0.user) / wall_ns * 100.0;
        usage_out->sys_pct = double(cpu1.sys - cpu0.sys) / wall_ns * 100.0;
        usage_out->cpu_pct = usage_out->user_pct + usage_out->sys_pct;
    }
    for (int fd : fds) ::close(fd);
    ::close(tfd);
    ::close(ls);
}

// Median per-client records per second received over `seconds`.
double throughput(const std::string& socket, int n, bool binary, double seconds) {
    std::vector<double> rates(static_cast<size_t>(n), 0.0);
    std::vector<std::thread> th;
    for (int i = 0; i < n; ++i)
        th.emplace_back([&, i] {
            auto c = gyrod::client::Connection::connect(socket);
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
            rates[size_t(i)] = double(binary ? bytes / 96 : lines) / seconds;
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
            auto c = gyrod::client::Connection::connect(socket);
            if (!c.ok()) return;
            if (send_watch) (void)c->send(R"({"cmd":"watch"})");
            char buf[1 << 16];
            while (!stop && ::recv(c->fd(), buf, sizeof buf, 0) > 0) {
            }
        });
    return th;
}

Usage usage(pid_t pid, double seconds, int clients, const std::string& socket) {
    auto ticks = [pid] {
        std::ifstream f("/proc/" + std::to_string(pid) + "/stat");
        std::string s((std::istreambuf_iterator<char>(f)), {});
        const auto close = s.rfind(')');
        std::istringstream in(s.substr(close + 2));
        std::string tok;
        std::pair<long long, long long> user_sys{0, 0};
        for (int i = 3; i <= 15 && in >> tok; ++i) {
            if (i == 14) user_sys.first = std::stoll(tok);
            if (i == 15) user_sys.second = std::stoll(tok);
        }
        return user_sys;
    };
    std::atomic<bool> stop{false};
    auto th = drainers(socket, clients, stop, true);
    std::this_thread::sleep_for(std::chrono::milliseconds(1500));
    const auto t0 = ticks();
    const int64_t w0 = monotonic_ns();
    std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
    const auto t1 = ticks();
    const double wall = double(monotonic_ns() - w0) * 1e-9;
    Usage u;
    const double tick_s = 1.0 / double(::sysconf(_SC_CLK_TCK));
    u.user_pct = double(t1.first - t0.first) * tick_s / wall * 100.0;
    u.sys_pct = double(t1.second - t0.second) * tick_s / wall * 100.0;
    u.cpu_pct = u.user_pct + u.sys_pct;
    std::ifstream st("/proc/" + std::to_string(pid) + "/status");
    std::string line;
    while (std::getline(st, line))
        if (line.rfind("VmRSS:", 0) == 0) u.rss_mib = std::stod(line.substr(6)) / 1024.0;
        else if (line.rfind("RssAnon:", 0) == 0) u.rss_anon_mib = std::stod(line.substr(8)) / 1024.0;
    stop = true;
    for (auto& t : th) t.join();
    return u;
}
}  // namespace

int main(int argc, char** argv) {
    CLI::App app{"gyro-bench - gyrod latency, throughput, CPU and memory"};
    std::string bin = GYROD_BIN_PATH;
    double seconds = 5;
    bool json_out = false;
    app.add_option("--gyrod", bin, "gyrod binary")->capture_default_str();
    app.add_option("--seconds", seconds, "measuring time per case (s)")->capture_default_str();
    int latency_rounds = 4;
    app.add_option("--latency-rounds", latency_rounds, "alternating gyrod/relay latency rounds")
        ->capture_default_str()
        ->check(CLI::Range(1, 100));
    app.add_flag("--json", json_out, "one JSON object");
    CLI11_PARSE(app, argc, argv);
    ::signal(SIGPIPE, SIG_IGN);
    char tmpl[] = "/tmp/gyro-bench-XXXXXX";
    const std::string dir = ::mkdtemp(tmpl);
    nlohmann::json out;

    // 1. Latency at 1 kHz with 16 clients. gyrod and the bare relay take turns
    // in short rounds, so both see the same spells of machine noise; the
    // percentiles are over all rounds pooled.
    std::vector<double> lat_g, lat_r;
    {
        std::filesystem::create_directories(dir + "/lat");
        Child g;
        if (!start_gyrod(g, bin, dir + "/lat", "sim:rate=1000")) { std::fprintf(stderr, "gyro-bench: gyrod did not start\n"); return 1; }
        const double round_s = std::max(0.5, 2 * seconds / latency_rounds);
        for (int round = 0; round < latency_rounds; ++round) {
            auto g_round = latencies_us(dir + "/lat/s", 16, round_s, true);
            lat_g.insert(lat_g.end(), g_round.begin(), g_round.end());
            std::atomic<bool> stop{false};
            const std::string path = dir + "/relay" + std::to_string(round) + ".sock";
            std::thread r(relay, path, 16, std::ref(stop), nullptr);
            while (!std::filesystem::exists(path)) std::this_thread::sleep_for(std::chrono::milliseconds(5));
            auto r_round = latencies_us(path, 16, round_s, false);
            lat_r.insert(lat_r.end(), r_round.begin(), r_round.end());
            stop = true;
            r.join();
        }
        std::sort(lat_g.begin(), lat_g.end());
        std::sort(lat_r.begin(), lat_r.end());
    }
    out["latency_us"] = {{"gyrod", {{"p50", pct(lat_g, 50)}, {"p99", pct(lat_g, 99)}, {"p99.9", pct(lat_g, 99.9)}}},
                         {"relay", {{"p50", pct(lat_r, 50)}, {"p99", pct(lat_r, 99)}, {"p99.9", pct(lat_r, 99.9)}}}};
    out["p99_ratio"] = pct(lat_r, 99) > 0 ? pct(lat_g, 99) / pct(lat_r, 99) : 0;
    out["latency_samples"] = {{"gyrod", lat_g.size()}, {"relay", lat_r.size()}};

    // 2. Throughput with as-fast-as-possible input.
    for (const bool binary : {false, true})
        for (int n : {1, 16, 64}) {
            const std::string d = dir + "/tp" + std::to_string(n) + (binary ? "b" : "j");
            std::filesystem::create_directories(d);
            Child g;
            if (!start_gyrod(g, bin, d, "sim:speed=0,accel=0,temp=0")) continue;
            out["samples_per_s"][binary ? "binary" : "json"][std::to_string(n)] = throughput(d + "/s", n, binary, seconds);
        }

    // 3. CPU and RSS with 4 clients: at 200 Hz and 1 kHz with a wake-up per
    // sample (a data-ready interrupt), and at 1 kHz delivered in 20 ms batches
    // as an IIO buffer does. The bare relay at 1 kHz per sample is the floor.
    const std::pair<const char*, const char*> cpu_cases[] = {
        {"200hz_4clients", "sim:rate=200"},
        {"1000hz_4clients", "sim:rate=1000"},
        {"1000hz_fifo20_4clients", "sim:rate=1000,fifo=20"},
    };
    for (const auto& [key, source] : cpu_cases) {
        const std::string d = dir + "/cpu-" + key;
        std::filesystem::create_directories(d);
        Child g;
        if (!start_gyrod(g, bin, d, source)) continue;
        const Usage u = usage(g.pid, seconds, 4, d + "/s");
        out["cpu_pct"][key] = u.cpu_pct;
        out["cpu_user_pct"][key] = u.user_pct;
        out["cpu_sys_pct"][key] = u.sys_pct;
        out["rss_mib"][key] = u.rss_mib;
        out["rss_anon_mib"][key] = u.rss_anon_mib;
    }
    {
        std::atomic<bool> stop{false}, drain_stop{false};
        const std::string path = dir + "/relay-cpu.sock";
        Usage relay_cpu;
        std::thread r(relay, path, 4, std::ref(stop), &relay_cpu);
        while (!std::filesystem::exists(path)) std::this_thread::sleep_for(std::chrono::milliseconds(5));
        auto th = drainers(path, 4, drain_stop, false);
        std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
        stop = true;
        r.join();
        drain_stop = true;
        for (auto& t : th) t.join();
        out["cpu_pct"]["relay_1000hz_4clients"] = relay_cpu.cpu_pct;
        out["cpu_user_pct"]["relay_1000hz_4clients"] = relay_cpu.user_pct;
        out["cpu_sys_pct"]["relay_1000hz_4clients"] = relay_cpu.sys_pct;
    }
    std::filesystem::remove_all(dir);

    if (json_out) {
        std::puts(out.dump(1).c_str());
        return 0;
    }
    std::printf("latency, 1 kHz, 16 JSON clients (us)   p50      p99    p99.9\n");
    for (const char* who : {"gyrod", "relay"})
        std::printf("  %-36s %8.1f %8.1f %8.1f\n", who, out["latency_us"][who]["p50"].get<double>(),
                    out["latency_us"][who]["p99"].get<double>(), out["latency_us"][who]["p99.9"].get<double>());
    std::printf("  p99 ratio gyrod / relay                %8.2f\n\n", out["p99_ratio"].get<double>());
    std::printf("throughput, median per client (samples/s)   1 client   16 clients   64 clients\n");
    for (const char* f : {"json", "binary"}) {
        std::printf("  %-41s", f);
        for (const char* n : {"1", "16", "64"})
            std::printf(" %11.0f", out["samples_per_s"][f].value(n, 0.0));
        std::printf("\n");
    }
    std::printf("\nwith 4 clients                     CPU %%    user %%  kernel %%    RSS MiB  (anon)\n");
    auto cpu_row = [&](const char* label, const char* k) {
        std::printf("  %-32s %6.2f %8.2f %9.2f", label, out["cpu_pct"].value(k, 0.0), out["cpu_user_pct"].value(k, 0.0),
                    out["cpu_sys_pct"].value(k, 0.0));
    };
    for (const char* k : {"200hz_4clients", "1000hz_4clients", "1000hz_fifo20_4clients"}) {
        cpu_row((std::string("gyrod ") + k).c_str(), k);
        std::printf(" %10.1f %7.1f\n", out["rss_mib"].value(k, 0.0), out["rss_anon_mib"].value(k, 0.0));
    }
    cpu_row("bare relay 1000hz_4clients", "relay_1000hz_4clients");
    std::printf("\n");
    return 0;
}
