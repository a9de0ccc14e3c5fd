// file:PATH[,speed=1|0|X][,loop=0|1][,units=rad/s|deg/s][,device=ID]
// Replays a CSV recording; the whole file is read at open, never per sample.
#pragma once
#include "drivers/csv_recording.h"
#include "drivers/source.h"
#include "model/base/unique_fd.h"

namespace gyrod {

class FileSource final : public Source {
public:
    FileSource(std::string path, double speed, bool loop, CsvImportOptions import, std::string device_id,
               std::string uri);
    Status open() override;
    int fd() const override { return fd_.get(); }
    Result<size_t> read(std::span<Sample> out) override;
    std::string device_id() const override { return device_id_; }
    double rate_hz() const override { return rec_.rate_hz; }
    const std::string& uri() const override { return uri_; }
    const ImportReport& report() const { return rec_.report; }
    // The import's row counts (kept, skipped and why) and loops played, for status.
    SourceHealth health() const override;
    std::string presence_path() const override { return path_; }

private:
    static int64_t replay_start_ns(int64_t now_ns);
    std::string path_;
    double speed_;
    bool loop_;
    CsvImportOptions import_;
    std::string device_id_, uri_;
    Recording rec_;
    UniqueFd fd_;
    size_t next_ = 0;
    uint64_t seq_ = 0;
    uint64_t loops_played_ = 0;
    int64_t start_ns_ = 0, offset_ns_ = 0;
};

}  // namespace gyrod
