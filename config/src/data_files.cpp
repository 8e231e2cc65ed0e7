#include "config/data_files.hpp"

#include <dlfcn.h>

#include <cstdlib>
#include <system_error>

#include <fmt/format.h>

#include "config/config_error.hpp"

namespace config {

namespace {

/// The file of the binary that holds this function: a shared library when the
/// config library is linked into one (libgetabspos.so), else the program.
std::filesystem::path own_binary() {
  std::error_code ec;
  Dl_info info{};
  if (dladdr(reinterpret_cast<void*>(&own_binary), &info) != 0 && info.dli_fname != nullptr) {
    // For the main program glibc may report argv[0] (a bare name); /proc/self/exe is exact.
    const std::filesystem::path so(info.dli_fname);
    const auto exe = std::filesystem::read_symlink("/proc/self/exe", ec);
    if (so.has_parent_path() && std::filesystem::is_regular_file(so, ec) &&
        !(ec = {}, std::filesystem::equivalent(so, exe, ec)) && !ec) {
      return std::filesystem::absolute(so, ec);
    }
    if (!exe.empty())
      return exe;
  }
  return std::filesystem::read_symlink("/proc/self/exe", ec);
}

}  // namespace

std::optional<std::filesystem::path> installed_data_dir() {
  const auto binary = own_binary();
  if (binary.empty())
    return std::nullopt;
  std::error_code ec;
  const auto dir = binary.parent_path().parent_path() / "share" / "ds402";
  if (std::filesystem::is_directory(dir, ec))
    return dir;
  return std::nullopt;
}

std::optional<std::filesystem::path> data_file(std::string_view name) {
  std::error_code ec;
  if (const auto dir = installed_data_dir()) {
    if (std::filesystem::exists(*dir / name, ec))
      return *dir / name;
    return std::nullopt;  // an installed tree uses its own files only
  }
  for (const char* dir : {DS402_SOURCE_EXAMPLES_DIR, DS402_BUILD_DATA_DIR}) {
    const auto file = std::filesystem::path(dir) / name;
    if (std::filesystem::exists(file, ec))
      return file;
  }
  return std::nullopt;
}

std::string robot_config_path(std::string_view given) {
  if (!given.empty())
    return std::string(given);
  if (const char* env = std::getenv("DS402_CONFIG"); env != nullptr && *env != '\0')
    return env;
  if (const auto file = data_file("robot.toml"))
    return file->string();
  throw ConfigError(
      "robot.toml", 0, "",
      fmt::format("no robot configuration found: none given with --config, DS402_CONFIG is not "
                  "set, and there is no share/ds402/robot.toml beside the installed program "
                  "({}); give one with --config FILE or DS402_CONFIG=FILE",
                  own_binary().string()));
}

}  // namespace config
