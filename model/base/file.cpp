#include "model/base/file.h"

#include <fcntl.h>
#include <limits.h>
#include <stdlib.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "model/base/unique_fd.h"

namespace gyrod {

namespace {
std::string human_size(size_t bytes) {
    if (bytes >= (size_t(1) << 20)) return std::to_string(bytes >> 20) + " MiB";
    if (bytes >= 1024) return std::to_string(bytes >> 10) + " KiB";
    return std::to_string(bytes) + " bytes";
}

const char* kind_of(mode_t mode) {
    if (S_ISDIR(mode)) return "a directory";
    if (S_ISFIFO(mode)) return "a FIFO";
    if (S_ISCHR(mode)) return "a character device";
    if (S_ISBLK(mode)) return "a block device";
    if (S_ISSOCK(mode)) return "a socket";
    return "not a regular file";
}

std::string dir_of(const std::string& path) {
    const size_t slash = path.rfind('/');
    if (slash == std::string::npos) return ".";
    return slash == 0 ? "/" : path.substr(0, slash);
}
}  // namespace

Result<std::string> read_file(const std::string& path, size_t max_bytes, const char* what) {
    const std::string where = std::string(what) + " " + path;
    UniqueFd fd(::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK | O_NOCTTY));
    if (!fd.valid()) return errno_error(where, errno);
    struct stat st {};
    if (::fstat(fd.get(), &st) != 0) return errno_error(where, errno);
    if (!S_ISREG(st.st_mode)) return make_error(EINVAL, where + ": " + kind_of(st.st_mode) + ", not a regular file");
    if (size_t(st.st_size) > max_bytes)
        return make_error(EFBIG, where + ": " + human_size(size_t(st.st_size)) + ", larger than the limit of " +
                                     human_size(max_bytes));
    std::string text;
    text.resize(size_t(st.st_size));
    size_t off = 0;
    while (off < text.size()) {
        const ssize_t n = ::read(fd.get(), text.data() + off, text.size() - off);
        if (n < 0 && errno == EINTR) continue;
        if (n < 0) return errno_error(where, errno);
        if (n == 0) break;  // shrank while we read
        off += size_t(n);
    }
    text.resize(off);
    return text;
}

bool is_regular_file(const std::string& path) {
    struct stat st {};
    return ::stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode);
}

Status write_file_atomic(const std::string& path, const std::string& contents, mode_t mode) {
    const std::string tmp = path + ".tmp";
    // A leftover temp file from a crash is ours to replace, but only as a
    // plain unlink: never opened, so a symlink planted there leads nowhere.
    UniqueFd fd(::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, mode));
    if (!fd.valid() && errno == EEXIST && ::unlink(tmp.c_str()) == 0)
        fd.reset(::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, mode));
    if (!fd.valid()) return errno_error(tmp, errno);
    auto fail = [&](const std::string& what) {
        const int e = errno;
        ::unlink(tmp.c_str());
        return errno_error(what, e);
    };
    for (size_t off = 0; off < contents.size();) {
        const ssize_t n = ::write(fd.get(), contents.data() + off, contents.size() - off);
        if (n < 0 && errno == EINTR) continue;
        if (n < 0) return fail(tmp + ": write");
        off += size_t(n);
    }
    if (::fsync(fd.get()) != 0) return fail(tmp + ": fsync");
    fd.reset();
    if (::rename(tmp.c_str(), path.c_str()) != 0) return fail(path + ": rename");
    fsync_dir(dir_of(path));
    return Ok{};
}

void fsync_dir(const std::string& dir) {
    UniqueFd fd(::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC));
    if (fd.valid()) ::fsync(fd.get());
}

}  // namespace gyrod

namespace gyrod {

std::string data_file_beside_binary(const char* beside, const char* installed) {
    char exe[4096];
    const ssize_t n = ::readlink("/proc/self/exe", exe, sizeof exe - 1);
    if (n > 0) {
        std::string dir(exe, size_t(n));
        dir = dir.substr(0, dir.rfind('/'));
        char real[4096];
        const std::string path = dir + "/" + beside;
        if (is_regular_file(path) && ::realpath(path.c_str(), real)) return real;
    }
    return installed;
}

}  // namespace gyrod
