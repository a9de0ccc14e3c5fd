// Whole-file reads refuse what is not a regular file or is too large, and
// never block; atomic writes never follow a link planted at the temp path.
#include <sys/stat.h>
#include <unistd.h>

#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>

#include "model/base/file.h"
#include "support/test_support.h"

using namespace gyrod;

TEST_CASE("read_file: regular files under the limit, through a symlink too", "[file]") {
    test::TempDir dir;
    std::ofstream(dir / "a.conf") << "x = 1\n";
    auto r = read_file(dir / "a.conf", 1024, "config file");
    REQUIRE(r.ok());
    CHECK(*r == "x = 1\n");
    std::filesystem::create_symlink(dir / "a.conf", dir / "link.conf");
    CHECK(read_file(dir / "link.conf", 1024, "config file").ok());
    auto big = read_file(dir / "a.conf", 3, "config file");
    REQUIRE_FALSE(big.ok());
    CHECK(big.error().code == EFBIG);
    CHECK(big.error().message.find("config file " + (dir / "a.conf")) != std::string::npos);
    auto missing = read_file(dir / "nope", 1024, "state file");
    REQUIRE_FALSE(missing.ok());
    CHECK(missing.error().code == ENOENT);
}

TEST_CASE("read_file: a FIFO, a directory and a device are refused at once, naming the file", "[file]") {
    test::TempDir dir;
    REQUIRE(::mkfifo((dir / "fifo").c_str(), 0600) == 0);  // no writer: a plain open would block forever
    auto fifo = read_file(dir / "fifo", 1024, "state file");
    REQUIRE_FALSE(fifo.ok());
    CHECK(fifo.error().message.find("a FIFO, not a regular file") != std::string::npos);
    CHECK(fifo.error().message.find(dir / "fifo") != std::string::npos);
    auto d = read_file(dir.path(), 1024, "recording");
    REQUIRE_FALSE(d.ok());
    CHECK(d.error().message.find("a directory") != std::string::npos);
    auto dev = read_file("/dev/zero", 1024, "weight file");
    REQUIRE_FALSE(dev.ok());
    CHECK(dev.error().message.find("a character device") != std::string::npos);
}

TEST_CASE("write_file_atomic replaces the file and never follows a link at the temp path", "[file]") {
    test::TempDir dir;
    const std::string target = dir / "d.state", victim = dir / "victim";
    std::ofstream(victim) << "keep me\n";
    REQUIRE(write_file_atomic(target, "one\n", 0600).ok());
    CHECK(test::read_file(target) == "one\n");
    struct stat st {};
    REQUIRE(::stat(target.c_str(), &st) == 0);
    CHECK((st.st_mode & 0777) == 0600);
    std::filesystem::create_symlink(victim, target + ".tmp");
    REQUIRE(write_file_atomic(target, "two\n", 0600).ok());
    CHECK(test::read_file(target) == "two\n");
    CHECK(test::read_file(victim) == "keep me\n");
    CHECK_FALSE(std::filesystem::exists(target + ".tmp"));
    CHECK_FALSE(write_file_atomic(dir / "no-such-dir/x", "y", 0600).ok());
}
