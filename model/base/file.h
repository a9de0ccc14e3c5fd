// Files gyrod reads and writes whole: config, state, weights, recordings.
//
// Reading: the path (a symlink is followed) must name a regular file no
// larger than `max_bytes`; a FIFO, a device or a directory is an error that
// names the file, and opening never blocks (a FIFO without a writer).
//
// Writing: a temp file beside the target, created with O_EXCL|O_NOFOLLOW (a
// symlink or a leftover at the temp path is never followed or reused), then
// fsync, rename over the target and fsync of the directory, so a crash leaves
// the old file or the new one, never a torn one.
#pragma once
#include <sys/types.h>

#include <cstddef>
#include <string>

#include "model/base/result.h"

namespace gyrod {

// `what` names the kind in errors: "config file", "state file", ...
Result<std::string> read_file(const std::string& path, size_t max_bytes, const char* what);

Status write_file_atomic(const std::string& path, const std::string& contents, mode_t mode = 0644);
// Makes a rename or unlink in `dir` durable (best effort).
void fsync_dir(const std::string& dir);

// The file at `path` is a regular file; false also when it does not exist.
bool is_regular_file(const std::string& path);

// A data file in the installed layout relative to the running binary
// (`beside`, e.g. "../share/gyrod/gyrod-cnn.json" from prefix/sbin), so a
// build tree and any prefix find theirs; else `installed`, the configured
// install path.
std::string data_file_beside_binary(const char* beside, const char* installed);

}  // namespace gyrod
