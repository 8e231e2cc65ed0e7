// read_eds_file: the one part of EDS reading that touches the file system,
// kept out of eds_reader.cpp so that the protocol core (canopen_core) opens
// no file; this is canopen_io's.

#include <fstream>
#include <sstream>

#include "canopen/eds.hpp"

namespace canopen {

Eds read_eds_file(const std::filesystem::path& path, std::optional<std::uint8_t> node_id) {
  std::ifstream in(path, std::ios::binary);
  if (!in)
    throw EdsError(path.string(), 0,
                   "cannot open the file for reading; check the path and permissions");
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad())
    throw EdsError(path.string(), 0, "reading the file failed");
  return parse_eds(text.str(), node_id, path.filename().string());
}

}  // namespace canopen
