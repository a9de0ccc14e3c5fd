// A slow filesystem for one process, as an LD_PRELOAD shim: open() of a path
// that contains $GYROD_SLOW_OPEN_MATCH first sleeps $GYROD_SLOW_OPEN_S
// seconds, as a stuck NFS mount or a dying SD card would; only the first
// $GYROD_SLOW_OPEN_TIMES such opens, when that is set. The system tests
// use it to show that gyrod's event loop never waits on a file. And
// listen() first sleeps $GYROD_SLOW_LISTEN_S seconds, which holds open the
// moment between a socket's bind and its listen. And an open() of a path that
// contains $GYROD_FAIL_OPEN_MATCH fails with errno $GYROD_FAIL_OPEN_ERRNO, the
// first $GYROD_FAIL_OPEN_TIMES times (a failing disk, out of descriptors).
// Both open and open64 are defined here, so the header must not make one the other.
#undef _FILE_OFFSET_BITS
#include <dlfcn.h>
#include <fcntl.h>
#include <sys/socket.h>

#include <atomic>
#include <cerrno>
#include <cstdarg>
#include <cstdlib>
#include <cstring>
#include <ctime>

namespace {

void sleep_s(double s) {
    timespec ts{time_t(s), long((s - double(time_t(s))) * 1e9)};
    while (nanosleep(&ts, &ts) != 0) {}
}

void maybe_wait(const char* path) {
    const char* match = getenv("GYROD_SLOW_OPEN_MATCH");
    const char* seconds = getenv("GYROD_SLOW_OPEN_S");
    if (!path || !match || !*match || !seconds || !strstr(path, match)) return;
    static std::atomic<long> opened{0};
    const char* times = getenv("GYROD_SLOW_OPEN_TIMES");
    if (times && opened.fetch_add(1) >= atol(times)) return;
    sleep_s(atof(seconds));
}

// True (errno set) when this open is to fail.
bool fails(const char* path) {
    const char* match = getenv("GYROD_FAIL_OPEN_MATCH");
    const char* code = getenv("GYROD_FAIL_OPEN_ERRNO");
    if (!path || !match || !*match || !code || !strstr(path, match)) return false;
    static std::atomic<long> failed{0};
    const char* times = getenv("GYROD_FAIL_OPEN_TIMES");
    if (times && failed.fetch_add(1) >= atol(times)) return false;
    errno = atoi(code);
    return true;
}

mode_t mode_of(int flags, va_list ap) { return (flags & (O_CREAT | O_TMPFILE)) ? va_arg(ap, mode_t) : 0; }

template <class F>
F real(const char* name) {
    return reinterpret_cast<F>(dlsym(RTLD_NEXT, name));
}
}  // namespace

extern "C" {

int open(const char* path, int flags, ...) {
    va_list ap;
    va_start(ap, flags);
    const mode_t mode = mode_of(flags, ap);
    va_end(ap);
    maybe_wait(path);
    if (fails(path)) return -1;
    return real<int (*)(const char*, int, ...)>("open")(path, flags, mode);
}

int open64(const char* path, int flags, ...) {
    va_list ap;
    va_start(ap, flags);
    const mode_t mode = mode_of(flags, ap);
    va_end(ap);
    maybe_wait(path);
    if (fails(path)) return -1;
    return real<int (*)(const char*, int, ...)>("open64")(path, flags, mode);
}

int openat(int dir, const char* path, int flags, ...) {
    va_list ap;
    va_start(ap, flags);
    const mode_t mode = mode_of(flags, ap);
    va_end(ap);
    maybe_wait(path);
    if (fails(path)) return -1;
    return real<int (*)(int, const char*, int, ...)>("openat")(dir, path, flags, mode);
}

int listen(int fd, int backlog) noexcept {
    if (const char* seconds = getenv("GYROD_SLOW_LISTEN_S")) sleep_s(atof(seconds));
    return real<int (*)(int, int)>("listen")(fd, backlog);
}
}  // extern "C"
