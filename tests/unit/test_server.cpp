// The socket server in-process, with real Unix sockets: drop-oldest queues,
// partial sends that never tear a record, decimation, and the request limit.
#include <sys/socket.h>

#include <atomic>
#include <cmath>

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <gyrod/binary_record.h>
#include <gyrod/client.h>
#include "daemon/event_loop.h"
#include "daemon/protocol.h"
#include "daemon/server.h"
#include "support/test_support.h"

using namespace gyrod;

namespace {
// The wall clock as the server reads it: the real one plus a step the test sets.
std::atomic<int64_t> g_realtime_step_ns{0};
int64_t stepped_clock_ns(clockid_t clock) {
    return clock_ns(clock) + (clock == CLOCK_REALTIME ? g_realtime_step_ns.load() : 0);
}

struct ServerRig {
    test::TempDir dir;
    EventLoop loop;
    ServerOptions opt;
    std::unique_ptr<Server> server;
    std::string device_json = json_quote("dev-a");
    int handled = 0;

    explicit ServerRig(double rate_hz = 100, size_t max_request_bytes = 4096) {
        REQUIRE(loop.init().ok());
        opt.socket_path = dir / "s";
        opt.max_request_bytes = max_request_bytes;
        server = std::make_unique<Server>(
            opt, loop,
            [this](const Request&, const ClientInfo&) {
                ++handled;
                return std::string("{\"class\":\"STATUS\"}\n");
            },
            stepped_clock_ns);
        server->set_device(0, "dev-a");
        server->set_device(1, "dev-b");
        server->set_max_rate(rate_hz);
        REQUIRE(server->listen().ok());
    }
    void turn(int times = 3) {
        for (int i = 0; i < times; ++i) loop.run_once(0);
    }
    client::Connection connect() {
        auto c = client::Connection::connect(opt.socket_path);
        REQUIRE(c.ok());
        turn();
        auto v = c->read_line(1000);
        REQUIRE((v.ok() && *v));
        CHECK(client::line_class(**v) == "VERSION");
        return std::move(*c);
    }
    std::string reply(client::Connection& c, const std::string& request) {
        REQUIRE(c.send(request).ok());
        for (int i = 0; i < 50; ++i) {
            turn();
            auto line = c.read_line(10);
            REQUIRE(line.ok());
            if (*line) return **line;
        }
        FAIL("no reply to " << request);
        return {};
    }
    // One sample of device 0: gyro x carries the sequence number.
    void publish(uint64_t seq, int64_t t_ns) {
        BiasEstimate e;
        e.state = CalState::Calibrated;
        RateInput in;
        in.device_json = in.frame_json = device_json;
        in.seq = seq;
        in.t_ns = t_ns;
        in.raw_rad_s = Vec3(double(seq), 0, 0);
        server->publish(0, make_rate_record(in, e));
    }
    // One sample with the whole IMU: accel, temperature and white noise.
    void publish_imu(uint64_t seq, int64_t t_ns, const Vec3& accel, double temp_c, double noise_rad_s) {
        BiasEstimate e;
        e.state = CalState::Calibrated;
        e.sigma_rad_s = Vec3(3e-4, 4e-4, 0);
        RateInput in;
        in.device_json = device_json;
        in.frame_json = frame_json;
        in.seq = seq;
        in.t_ns = t_ns;
        in.raw_rad_s = Vec3(double(seq), 0, 0);
        in.noise_rad_s = noise_rad_s;
        in.has_accel = in.has_temp = true;
        in.accel_m_s2 = accel;
        in.temp_c = temp_c;
        server->publish(0, make_rate_record(in, e));
    }
    std::string frame_json = json_quote("imu_link");
};
}  // namespace

TEST_CASE("server: a full queue drops its oldest records, and partial sends never tear one", "[server]") {
    ServerRig rig;  // 100 Hz, 1 s of queue: 100 records
    auto c = rig.connect();
    CHECK(client::line_class(rig.reply(c, R"({"cmd":"watch"})")) == "WATCH");
    // Far more than the socket buffer and the queue hold; the client reads nothing meanwhile.
    const uint64_t published = 20000;
    for (uint64_t seq = 0; seq < published; ++seq) {
        rig.publish(seq, int64_t(seq) * 10'000'000);
        if (seq % 64 == 0) rig.server->flush();  // as the daemon does after each batch: partial sends happen
    }
    rig.server->flush();
    REQUIRE(rig.server->total_drops() > 0);
    std::vector<uint64_t> seqs;
    uint64_t last_drops = 0;
    for (int idle = 0; idle < 20;) {
        rig.turn();
        auto line = c.read_line(20);
        REQUIRE(line.ok());
        if (!*line) {
            ++idle;
            continue;
        }
        idle = 0;
        auto r = client::parse_rate(**line);
        INFO(**line);
        REQUIRE(r);  // a whole record, never a torn one
        CHECK(r->gyro[0] == double(r->seq));
        seqs.push_back(r->seq);
        last_drops = r->drops;
    }
    REQUIRE(!seqs.empty());
    for (size_t i = 1; i < seqs.size(); ++i) CHECK(seqs[i] > seqs[i - 1]);
    // The newest records survive: the queue's tail is the last ones published, without a hole.
    CHECK(seqs.back() == published - 1);
    size_t tail = 1;
    while (tail < seqs.size() && seqs[seqs.size() - 1 - tail] == published - 1 - tail) ++tail;
    CHECK(tail >= 90);  // the queue (100 records) less a hole after a record sent in part
    CHECK(last_drops == rig.server->total_drops());
    CHECK(seqs.size() + last_drops == published);
}

TEST_CASE("server: a decimated watch averages each period", "[server]") {
    ServerRig rig;
    auto c = rig.connect();
    const auto ack = nlohmann::json::parse(rig.reply(c, R"({"cmd":"watch","rate":10})"));
    CHECK(ack["rate"].get<double>() == 10);
    for (uint64_t seq = 0; seq < 100; ++seq) rig.publish(seq, int64_t(seq) * 10'000'000);  // 1 s at 100 Hz
    rig.server->flush();
    rig.turn();
    std::vector<client::Rate> lines;
    for (int i = 0; i < 20; ++i) {
        auto line = c.read_line(20);
        REQUIRE(line.ok());
        if (!*line) break;
        if (auto r = client::parse_rate(**line)) lines.push_back(*r);
    }
    REQUIRE(lines.size() == 10);
    for (size_t k = 0; k < lines.size(); ++k) {
        // Ten samples per 100 ms: the mean of seq 10k .. 10k+9.
        CHECK(lines[k].gyro[0] == Approx(10.0 * double(k) + 4.5));
        CHECK(lines[k].seq == 10 * k + 9);
    }
}

TEST_CASE("server: a RATE line carries accel, temperature, gyro_sigma and frame, and absent ones are absent",
          "[server][imu]") {
    ServerRig rig;
    auto c = rig.connect();
    CHECK(client::line_class(rig.reply(c, R"({"cmd":"watch"})")) == "WATCH");
    rig.publish_imu(1, 1'000'000, Vec3(0.1, -0.2, 9.81), 31.25, 4e-3);
    rig.publish(2, 2'000'000);  // a sample without accel or temperature
    rig.server->flush();
    rig.turn();
    std::vector<nlohmann::json> lines;
    for (int i = 0; i < 10 && lines.size() < 2; ++i) {
        auto line = c.read_line(20);
        REQUIRE(line.ok());
        if (*line && client::line_class(**line) == "RATE") lines.push_back(nlohmann::json::parse(**line));
    }
    REQUIRE(lines.size() == 2);
    const auto& full = lines[0];
    CHECK(full["accel"][2].get<double>() == Approx(9.81));
    CHECK(full["accel"][0].get<double>() == Approx(0.1));
    CHECK(full["temp_c"].get<double>() == Approx(31.25));
    CHECK(full["frame"] == "imu_link");
    // The bias sigma and one sample's white noise, in quadrature.
    CHECK(full["gyro_sigma"][0].get<double>() == Approx(std::hypot(3e-4, 4e-3)).epsilon(1e-3));
    CHECK(full["gyro_sigma"][2].get<double>() == Approx(4e-3).epsilon(1e-3));
    const auto& bare = lines[1];
    CHECK_FALSE(bare.contains("accel"));
    CHECK_FALSE(bare.contains("temp_c"));
    CHECK(bare.contains("gyro_sigma"));
    CHECK(bare["frame"] == "dev-a");
}

TEST_CASE("server: binary version 2 carries the whole IMU, and version 1 stays 96 bytes", "[server][imu]") {
    ServerRig rig;
    auto v1 = rig.connect();
    auto v2 = rig.connect();
    CHECK(client::line_class(rig.reply(v1, R"({"cmd":"watch","format":"binary"})")) == "WATCH");
    const auto ack = nlohmann::json::parse(rig.reply(v2, R"({"cmd":"watch","format":"binary","version":2})"));
    CHECK(ack["version"] == 2);
    rig.publish_imu(7, 5'000'000, Vec3(1.5, 2.5, -9.75), 40.5, 1e-3);
    rig.publish(8, 6'000'000);
    rig.server->flush();
    rig.turn();
    auto one = v1.read_bytes(2 * wire::kBinaryRecordBytes, 500);
    REQUIRE((one.ok() && *one));
    wire::BinaryRateV2 r;
    REQUIRE(wire::decode_binary_rate_any((*one)->data(), wire::kBinaryRecordBytes, r));
    CHECK(r.seq == 7);
    CHECK_FALSE(r.has_accel);  // version 1 has no room for it
    auto two = v2.read_bytes(2 * wire::kBinaryRecordV2Bytes, 500);
    REQUIRE((two.ok() && *two));
    REQUIRE(wire::binary_record_size((*two)->data(), (*two)->size()) == wire::kBinaryRecordV2Bytes);
    REQUIRE(wire::decode_binary_rate_any((*two)->data(), wire::kBinaryRecordV2Bytes, r));
    CHECK(r.seq == 7);
    CHECK(r.has_accel);
    CHECK(r.has_temp);
    CHECK(r.accel[0] == 1.5);
    CHECK(r.accel[2] == -9.75);
    CHECK(r.temp_c == 40.5f);
    CHECK(r.raw[0] == 7.0);
    CHECK(r.gyro_sigma[0] == Approx(std::hypot(3e-4, 1e-3)).epsilon(1e-5));
    REQUIRE(wire::decode_binary_rate_any((*two)->data() + wire::kBinaryRecordV2Bytes, wire::kBinaryRecordV2Bytes, r));
    CHECK(r.seq == 8);
    CHECK_FALSE(r.has_accel);
    CHECK_FALSE(r.has_temp);
    CHECK(std::isnan(r.accel[0]));  // absent is NaN on the wire, never a zero that looks real
    CHECK(std::isnan(r.temp_c));
    // And the v1 reader refuses a v2 record rather than misread it.
    wire::BinaryRate old;
    CHECK_FALSE(wire::decode_binary_rate((*two)->data(), wire::kBinaryRecordV2Bytes, old));
    // A version for JSON lines, or one that does not exist, is an error.
    CHECK(client::line_class(rig.reply(v1, R"({"cmd":"watch","version":2})")) == "ERROR");
    CHECK(client::line_class(rig.reply(v1, R"({"cmd":"watch","format":"binary","version":3})")) == "ERROR");
}

TEST_CASE("server: a decimated record averages accel and temperature, and its white noise by sqrt(n)",
          "[server][imu]") {
    ServerRig rig;
    auto c = rig.connect();
    CHECK(client::line_class(rig.reply(c, R"({"cmd":"watch","rate":10})")) == "WATCH");
    for (uint64_t seq = 0; seq < 10; ++seq)
        rig.publish_imu(seq, int64_t(seq) * 10'000'000, Vec3(double(seq), 0, 9.8), 20.0 + double(seq), 0.01);
    rig.server->flush();
    rig.turn();
    auto line = c.read_line(200);
    REQUIRE((line.ok() && *line));
    const auto j = nlohmann::json::parse(**line);
    REQUIRE(j["class"] == "RATE");
    CHECK(j["accel"][0].get<double>() == Approx(4.5));
    CHECK(j["temp_c"].get<double>() == Approx(24.5));
    CHECK(j["gyro_sigma"][2].get<double>() == Approx(0.01 / std::sqrt(10.0)).epsilon(1e-3));
}

TEST_CASE("server: WATCH gives the clock offsets, and a wall-clock step sends a CLOCK line", "[server][clock]") {
    g_realtime_step_ns = 0;
    ServerRig rig;
    auto c = rig.connect();
    const int64_t before = clock_ns(CLOCK_REALTIME) - clock_ns(CLOCK_MONOTONIC);
    const auto ack = nlohmann::json::parse(rig.reply(c, R"({"cmd":"watch"})"));
    const int64_t after = clock_ns(CLOCK_REALTIME) - clock_ns(CLOCK_MONOTONIC);
    const int64_t offset = ack["clock"]["realtime_offset_ns"].get<int64_t>();
    // Between two reads of our own (the machine's wall clock is not touched).
    CHECK(std::llabs(offset - (before + after) / 2) < 50'000'000);
    CHECK(ack["clock"].contains("boottime_offset_ns"));
    // Nothing moved: no CLOCK line.
    rig.server->housekeeping(clock_ns(CLOCK_MONOTONIC));
    rig.turn();
    auto none = c.read_line(50);
    REQUIRE(none.ok());
    CHECK_FALSE(*none);
    // An injected step of the wall clock by +3600.5 s, as NTP or an RTC would make.
    g_realtime_step_ns = 3'600'500'000'000;
    rig.server->housekeeping(clock_ns(CLOCK_MONOTONIC));
    rig.turn();
    auto line = c.read_line(200);
    REQUIRE((line.ok() && *line));
    const auto clock = nlohmann::json::parse(**line);
    REQUIRE(clock["class"] == "CLOCK");
    const int64_t stepped = clock["clock"]["realtime_offset_ns"].get<int64_t>();
    CHECK(std::llabs(stepped - offset - 3'600'500'000'000) < 50'000'000);
    // A record after it is put on the new wall clock by t_ns + the new offset.
    const int64_t t_ns = clock_ns(CLOCK_MONOTONIC);
    rig.publish(1, t_ns);
    rig.server->flush();
    rig.turn();
    auto rate = c.read_line(200);
    REQUIRE((rate.ok() && *rate));
    const auto r = client::parse_rate(**rate);
    REQUIRE(r);
    const int64_t wall = r->t_ns + stepped;
    CHECK(std::llabs(wall - (clock_ns(CLOCK_REALTIME) + g_realtime_step_ns.load())) < 1'000'000'000);
    g_realtime_step_ns = 0;
}

TEST_CASE("server: an over-long request gets an ERROR and the connection stays usable", "[server]") {
    ServerRig rig(100, 64);
    auto c = rig.connect();
    const auto err = rig.reply(c, std::string(100, 'x'));
    CHECK(client::line_class(err) == "ERROR");
    CHECK(err.find("request longer than 64 bytes refused") != std::string::npos);
    CHECK(client::line_class(rig.reply(c, R"({"cmd":"status"})")) == "STATUS");
    CHECK(rig.handled == 1);
    CHECK(client::line_class(rig.reply(c, R"({"cmd":"watch","device":"nope"})")) == "ERROR");
}

TEST_CASE("server: clients are counted and each gets only its device", "[server]") {
    ServerRig rig;
    auto a = rig.connect();
    auto b = rig.connect();
    CHECK(rig.server->client_count() == 2);
    rig.reply(a, R"({"cmd":"watch","device":"dev-b"})");
    rig.reply(b, R"({"cmd":"watch","device":"dev-a"})");
    bool plain = false, raw = false;
    rig.server->wanted_formats(0, plain, raw);
    CHECK(plain);
    CHECK_FALSE(raw);
    rig.publish(1, 1'000'000);
    rig.server->flush();
    rig.turn();
    auto got_b = b.read_line(100);
    REQUIRE((got_b.ok() && *got_b));
    CHECK(client::parse_rate(**got_b));
    auto got_a = a.read_line(50);
    REQUIRE(got_a.ok());
    CHECK_FALSE(*got_a);  // dev-a's sample is not for a
}
