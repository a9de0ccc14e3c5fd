#include "drivers/file_source.h"

#include <sys/eventfd.h>
#include <sys/timerfd.h>

#include <cerrno>
#include <cstring>

#include "model/base/clock.h"
#include "model/base/log.h"

namespace gyrod {

FileSource::FileSource(std::string path, double speed, bool loop, CsvImportOptions import, std::string device_id,
                       std::string uri)
    : path_(std::move(path)),
      speed_(speed),
      loop_(loop),
      import_(import),
      device_id_(std::move(device_id)),
      uri_(std::move(uri)) {}

// Replays opened within a few seconds of each other (one gyrod's setup, a
// reload) share one start, so simultaneous recordings stay simultaneous on
// the monotonic clock at any speed: an array's members replay in step.
int64_t FileSource::replay_start_ns(int64_t now_ns) {
    static int64_t shared_ns = 0;  // the event-loop thread opens sources
    constexpr int64_t kShareWindowNs = 5'000'000'000;
    if (shared_ns == 0 || now_ns - shared_ns > kShareWindowNs) shared_ns = now_ns;
    return shared_ns;
}

Status FileSource::open() {
    auto r = read_csv_recording(path_, import_);
    if (!r.ok()) return r.error();
    rec_ = std::move(*r);
    const ImportReport& rep = rec_.report;
    if (rep.skipped_nonfinite + rep.skipped_zero_start + rep.skipped_malformed + rep.skipped_time > 0)
        Logger("file", path_)
            .info("skipped %zu non-finite, %zu all-zero start, %zu malformed, %zu out of time of %zu rows",
                  rep.skipped_nonfinite, rep.skipped_zero_start, rep.skipped_malformed, rep.skipped_time,
                  rep.data_rows);
    start_ns_ = replay_start_ns(monotonic_ns());
    offset_ns_ = start_ns_ - rec_.samples.front().t_ns;
    if (speed_ == 0) {
        fd_.reset(::eventfd(1, EFD_NONBLOCK | EFD_CLOEXEC));
    } else {
        fd_.reset(::timerfd_create(CLOCK_MONOTONIC, TFD_NONBLOCK | TFD_CLOEXEC));
        if (fd_.valid()) {
            itimerspec its{};
            its.it_interval.tv_nsec = 1000000;  // 1 ms: replay is batched per millisecond
            its.it_value = its.it_interval;
            ::timerfd_settime(fd_.get(), 0, &its, nullptr);
        }
    }
    if (!fd_.valid()) return make_error(errno, path_ + ": " + std::strerror(errno));
    return Ok{};
}

Result<size_t> FileSource::read(std::span<Sample> out) {
    if (!fd_.valid()) return make_error(EBADF, "file: not open");
    int64_t due_file_ns = INT64_MAX;
    if (speed_ != 0) {
        uint64_t exp = 0;
        (void)!::read(fd_.get(), &exp, sizeof exp);
        due_file_ns = rec_.samples.front().t_ns + int64_t(double(monotonic_ns() - start_ns_) * speed_);
    }
    size_t n = 0;
    while (n < out.size()) {
        if (next_ >= rec_.samples.size()) {
            if (!loop_) {
                if (n > 0) break;
                return make_error(ENODATA, path_ + ": end of recording");
            }
            // Loop: shift time so it keeps increasing.
            const int64_t span = rec_.samples.back().t_ns - rec_.samples.front().t_ns + int64_t(1e9 / rec_.rate_hz);
            offset_ns_ += span;
            due_file_ns -= span;
            next_ = 0;
            ++loops_played_;
        }
        const ImuSample& s = rec_.samples[next_];
        if (s.t_ns > due_file_ns) break;
        static_cast<ImuSample&>(out[n]) = s;
        out[n].t_ns = s.t_ns + offset_ns_;
        out[n].seq = seq_++;
        ++next_;
        ++n;
    }
    return n;
}

SourceHealth FileSource::health() const {
    SourceHealth h;
    const ImportReport& r = rec_.report;
    h.time_errors = r.skipped_time;
    h.extra = {{"rows", double(r.data_rows)},
               {"rows_kept", double(r.kept)},
               {"rows_skipped_nonfinite", double(r.skipped_nonfinite)},
               {"rows_skipped_zero_start", double(r.skipped_zero_start)},
               {"rows_skipped_malformed", double(r.skipped_malformed)},
               {"rows_skipped_time", double(r.skipped_time)},
               {"loops_played", double(loops_played_)}};
    return h;
}

}  // namespace gyrod
