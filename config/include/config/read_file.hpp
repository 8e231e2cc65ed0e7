#pragma once
// Reading a small file whole, bounded: what the programs read from paths a
// user gives them (the robot configuration, a study folder's manifest and
// copied robot.toml). The path may be anything: a directory, a FIFO or a
// device (/dev/zero never ends), a file too large or growing while it is read;
// each is refused before more than `max_bytes` are read, with what it is.

#include <cstddef>
#include <filesystem>
#include <string>

namespace config {

/// The whole of `file`, which must be a regular file (a symbolic link to one
/// is followed) of at most `max_bytes`. A FIFO or device is never waited on
/// (opened non-blocking, refused by its type). Returns false and sets `why`
/// to what is wrong, in words that follow the path ("is a directory", "is a
/// FIFO, not a regular file", "is larger than 4 MiB (5368709120 bytes)",
/// "cannot be read: Permission denied", "grew while it was read").
bool read_regular_file(const std::filesystem::path& file, std::size_t max_bytes, std::string& contents,
                       std::string& why);

/// The size limit for a robot configuration file (real ones are a few KiB).
inline constexpr std::size_t kMaxConfigFileBytes = std::size_t{4} << 20;

}  // namespace config
