// mount= for every source type: a sensor-to-body rotation applied to the gyro
// and accel of each sample, so members of an array share one body frame. IIO
// takes mount= itself, as an override of the kernel's mount matrix.
#pragma once
#include <memory>
#include <optional>

#include "drivers/source.h"
#include "drivers/source_uri.h"

namespace gyrod {

// Takes mount=a:b:c;d:e:f;g:h:i from the URI (':' between numbers, ';' between
// rows): nullopt when absent, an error when it is not a rotation.
Result<std::optional<Mat3>> take_mount(SourceUri& uri);

class MountedSource final : public Source {
public:
    MountedSource(std::unique_ptr<Source> inner, const Mat3& sensor_to_body)
        : inner_(std::move(inner)), to_body_(sensor_to_body) {}

    Status open() override { return inner_->open(); }
    int fd() const override { return inner_->fd(); }
    Result<size_t> read(std::span<Sample> out) override;
    std::string device_id() const override { return inner_->device_id(); }
    std::vector<std::string> legacy_ids() const override { return inner_->legacy_ids(); }
    double rate_hz() const override { return inner_->rate_hz(); }
    SourceNoise noise() const override { return inner_->noise(); }
    const std::string& uri() const override { return inner_->uri(); }
    SourceHealth health() const override { return inner_->health(); }
    uint64_t generation() const override { return inner_->generation(); }
    std::string presence_path() const override { return inner_->presence_path(); }

private:
    std::unique_ptr<Source> inner_;
    Mat3 to_body_;
};

}  // namespace gyrod
