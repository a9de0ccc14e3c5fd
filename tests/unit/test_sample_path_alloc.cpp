// The per-sample path allocates nothing in steady state: source read,
// calibrator (with the CNN), RATE formatting and fan-out to a watching client.
#include <sys/socket.h>

#include <catch2/catch.hpp>

#include "daemon/event_loop.h"
#include "daemon/server.h"
#include "drivers/sim_source.h"
#include "model/calibrator.h"
#include "support/alloc_counter.h"
#include "support/test_support.h"

using namespace gyrod;

TEST_CASE("10 000 samples after warm-up allocate nothing", "[alloc][server]") {
    test::TempDir dir;
    EventLoop loop;
    REQUIRE(loop.init().ok());
    ServerOptions so;
    so.socket_path = dir / "s";
    Server server(so, loop, {"sim-sim0-s1"}, 200.0, [](const Request&, const ClientInfo&) { return std::string("{}\n"); });
    REQUIRE(server.listen().ok());
    auto client = client::Connection::connect(so.socket_path);
    REQUIRE(client.ok());
    REQUIRE(client->send(R"({"cmd":"watch"})").ok());
    for (int i = 0; i < 20; ++i) loop.run_once(10);

    auto src = make_source("sim:seed=1,speed=0");
    REQUIRE(src.ok());
    REQUIRE((*src)->open().ok());
    auto cnn = CnnModel::load(GYROD_WEIGHTS);
    REQUIRE(cnn.ok());
    Calibrator cal(CalibratorOptions{}, 200.0, {}, &*cnn);
    std::vector<Sample> batch(64);
    const std::string dev = json_quote("sim-sim0-s1");
    char drain[65536];
    auto run = [&](int samples) {
        int done = 0;
        while (done < samples) {
            auto r = (*src)->read(batch);
            REQUIRE(r.ok());
            for (size_t i = 0; i < *r; ++i) {
                const Sample& s = batch[i];
                cal.update(s);
                const BiasEstimate& e = cal.estimate();
                const RateRecord rec = make_rate_record(dev, s.seq, s.t_ns, s.gyro_rad_s, e);
                char plain[512], raw[512];
                const size_t np = format_rate_prefix(plain, sizeof plain - 64, rec, false);
                const size_t nr = format_rate_prefix(raw, sizeof raw - 64, rec, true);
                server.publish(0, rec, {plain, np}, {raw, nr});
            }
            server.flush();
            done += int(*r);
            while (::recv(client->fd(), drain, sizeof drain, MSG_DONTWAIT) > 0) {
            }
        }
    };
    run(2000);  // warm-up: calibration, the CNN's first window, queues touched
    REQUIRE(cal.estimate().state == CalState::Calibrated);
    const long before = test::allocation_count();
    run(10000);
    const long allocs = test::allocation_count() - before;
    INFO(allocs << " allocations over 10 000 samples");
    CHECK(allocs == 0);
}
