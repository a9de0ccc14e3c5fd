// sim: the paper's error model as a first-class device, paced by a timerfd
// in real time (speed=1, default), scaled (speed=4), or as fast as the
// reader pulls (speed=0, an always-readable eventfd). fifo=N delivers N
// samples per wake-up, as a device FIFO watermark or an IIO buffer does.
//
//   sim:[device=NAME][,seed=N][,boot=N][,rate=HZ][,speed=X][,fifo=N][,scenario=...]
//       [,noise=N][,bi=B][,rrw=K][,quant=Q][,repeat=R][,spread=S][,sf=..][,ma=..]
//       [,temp_slope=..][,warmup=..][,accel=0|1][,temp=0|1]
#pragma once
#include "drivers/source.h"
#include "drivers/source_uri.h"
#include "model/base/unique_fd.h"
#include "model/gyro_sim.h"

namespace gyrod {

// How samples are handed out, apart from what they contain.
struct SimPacing {
    double speed = 1;      // 1 real time, X scaled, 0 as fast as read
    int fifo_samples = 1;  // samples per wake-up (FIFO watermark), 1..1000
};

// Parses the sim: options into a simulator config (also used by gyro-sim and tests).
Result<SimConfig> sim_config_from_uri(SourceUri& uri, SimPacing* pacing_out);

class SimSource final : public Source {
public:
    SimSource(const SimConfig& config, SimPacing pacing, std::string uri);

    Status open() override;
    int fd() const override { return fd_.get(); }
    Result<size_t> read(std::span<Sample> out) override;
    std::string device_id() const override { return device_id_; }
    double rate_hz() const override { return sim_.config().rate_hz; }
    SourceNoise noise() const override {
        const auto& e = sim_.config().error;
        return {e.arw_rad_s_sqrt_hz, e.bias_instability_rad_s, e.rrw_rad_s_sqrt_s};
    }
    const std::string& uri() const override { return uri_; }

    // Ground truth of the last sample read, for tests and tools.
    const SimTruth& last_truth() const { return truth_; }
    const GyroSimulator& simulator() const { return sim_; }

private:
    GyroSimulator sim_;
    SimPacing pacing_;
    std::string uri_, device_id_;
    UniqueFd fd_;
    int64_t start_ns_ = 0;
    SimTruth truth_;
};

}  // namespace gyrod
