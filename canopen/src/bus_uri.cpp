#include "canopen/bus_uri.hpp"

#include <fmt/format.h>

#include <charconv>
#include <cmath>
#include <set>
#include <stdexcept>
#include <system_error>

#include "canopen/ipc_bus.hpp"
#include "canopen/ipc_hub.hpp"
#include "canopen/sim_bus.hpp"
#include "canopen/socketcan_bus.hpp"

namespace canopen {

namespace {

constexpr std::string_view kForms =
    "valid bus URIs:\n"
    "  vcan0, can0, socketcan:vcan0   Linux SocketCAN interface\n"
    "  ipc:NAME                       userspace hub at NAME.sock in $DS402_IPC_DIR, else\n"
    "                                 $XDG_RUNTIME_DIR/ds402-ipc, else /tmp/ds402-ipc-<uid>\n"
    "                                 (NAME: letters, digits, '_', '-', '.'; not starting with "
    "'.')\n"
    "  ipc:/absolute/path.sock        userspace hub at that socket path\n"
    "  ipc:NAME?group=GROUP           an ipc: bus shared with the members of GROUP\n"
    "  sim:[?bitrate=N&drop=P&corrupt=P&delay=P&delay_max_us=N&seed=N]\n"
    "                                 in-memory bus on virtual time (inside one process only)";

constexpr std::size_t kMaxInterfaceName = 15;  // IFNAMSIZ - 1
constexpr std::size_t kMaxIpcName = 64;
constexpr std::size_t kMaxGroupName = 32;  // useradd(8)
constexpr std::size_t kMaxSocketPath = 107;  // sizeof(sockaddr_un::sun_path) - 1
constexpr std::uint32_t kMaxBitrate = 8'000'000;

[[noreturn]] void fail(std::string_view text, std::string_view what) {
  throw std::invalid_argument(fmt::format("bad bus URI '{}': {}\n{}", text, what, kForms));
}

bool is_name_char(char c) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' ||
         c == '-' || c == '.';
}

std::optional<char> first_bad_char(std::string_view name) {
  for (char c : name) {
    if (!is_name_char(c))
      return c;
  }
  return std::nullopt;
}

std::string printable(char c) {
  if (c >= 0x20 && c < 0x7F)
    return fmt::format("'{}'", c);
  return fmt::format("byte 0x{:02X}", static_cast<unsigned char>(c));
}

std::string parse_interface(std::string_view text, std::string_view name) {
  if (name.empty())
    fail(text, "the SocketCAN interface name is empty (e.g. socketcan:vcan0)");
  if (name.size() > kMaxInterfaceName) {
    fail(text, fmt::format("interface name '{}' is {} characters; Linux allows at most {}", name,
                           name.size(), kMaxInterfaceName));
  }
  if (const auto c = first_bad_char(name)) {
    fail(text, fmt::format("interface name '{}' contains {}; interface names are letters, "
                           "digits, '_', '-' and '.'",
                           name, printable(*c)));
  }
  return std::string(name);
}

// The query of an ipc: URI: ?group=GROUP, nothing else.
void parse_ipc_query(std::string_view text, std::string_view query, BusUri& uri) {
  const auto eq = query.find('=');
  const std::string_view key = query.substr(0, eq);
  if (key != "group" || eq == std::string_view::npos) {
    fail(text, fmt::format("unknown ipc: option '{}'; the one option is ?group=GROUP (share the "
                           "bus with the members of GROUP)",
                           query));
  }
  const std::string_view group = query.substr(eq + 1);
  if (group.empty() || group.size() > kMaxGroupName || group.front() == '-') {
    fail(text, fmt::format("group name '{}' must be 1..{} characters, not starting with '-'",
                           group, kMaxGroupName));
  }
  if (const auto c = first_bad_char(group)) {
    fail(text, fmt::format("group name '{}' contains {}; a group name is letters, digits, '_', "
                           "'-' and '.'",
                           group, printable(*c)));
  }
  uri.ipc_access.group = std::string(group);
}

void parse_ipc(std::string_view text, std::string_view rest, BusUri& uri) {
  if (const auto q = rest.find('?'); q != std::string_view::npos) {
    parse_ipc_query(text, rest.substr(q + 1), uri);
    rest = rest.substr(0, q);
  }
  if (rest.empty())
    fail(text, "ipc: needs a NAME or an absolute socket path (e.g. ipc:ds402)");
  if (rest.front() == '/') {
    if (rest.size() > kMaxSocketPath) {
      fail(text, fmt::format("socket path is {} bytes; a Unix socket path holds at most {}",
                             rest.size(), kMaxSocketPath));
    }
    if (rest.find('\0') != std::string_view::npos)
      fail(text, "socket path contains a NUL byte");
    if (rest.back() == '/')
      fail(text, "socket path names a directory; add the socket's file name");
    uri.ipc_path = std::string(rest);
    return;
  }
  if (rest.size() > kMaxIpcName) {
    fail(text, fmt::format("ipc NAME is {} characters; at most {}", rest.size(), kMaxIpcName));
  }
  if (rest.front() == '.') {
    fail(text, fmt::format("ipc NAME '{}' starts with '.'; use ipc:/absolute/path.sock to name a "
                           "socket outside the ipc directory",
                           rest));
  }
  if (const auto c = first_bad_char(rest)) {
    fail(text, fmt::format("ipc NAME '{}' contains {}; NAME is letters, digits, '_', '-' and '.' "
                           "(for a path, write ipc:/absolute/path.sock)",
                           rest, printable(*c)));
  }
  uri.ipc_name = std::string(rest);
  uri.ipc_path = ipc_directory() + "/" + uri.ipc_name + ".sock";
  if (uri.ipc_path.size() > kMaxSocketPath) {
    fail(text, fmt::format("the socket path '{}' is longer than the {} bytes a Unix socket path "
                           "holds; set DS402_IPC_DIR to a shorter directory",
                           uri.ipc_path, kMaxSocketPath));
  }
}

template <typename T>
T parse_unsigned(std::string_view text, std::string_view key, std::string_view value) {
  T out{};
  const auto* end = value.data() + value.size();
  const auto [p, ec] = std::from_chars(value.data(), end, out);
  if (value.empty() || ec != std::errc{} || p != end) {
    fail(text, fmt::format("sim option {}='{}' is not an unsigned integer", key, value));
  }
  return out;
}

double parse_probability(std::string_view text, std::string_view key, std::string_view value) {
  double out = 0;
  const auto* end = value.data() + value.size();
  const auto [p, ec] = std::from_chars(value.data(), end, out);
  if (value.empty() || ec != std::errc{} || p != end || !std::isfinite(out)) {
    fail(text, fmt::format("sim option {}='{}' is not a number", key, value));
  }
  if (out < 0.0 || out > 1.0) {
    fail(text, fmt::format("sim option {}={} is a probability and must lie in [0, 1]", key, value));
  }
  return out;
}

void parse_sim(std::string_view text, std::string_view rest, BusUri& uri) {
  if (rest.empty())
    return;
  if (rest.front() != '?') {
    fail(text,
         fmt::format("sim: takes options as a query ('sim:?bitrate=500000'), not '{}'", rest));
  }
  rest.remove_prefix(1);
  std::set<std::string, std::less<>> seen;
  while (!rest.empty()) {
    const auto amp = rest.find('&');
    const std::string_view item = rest.substr(0, amp);
    rest = amp == std::string_view::npos ? std::string_view{} : rest.substr(amp + 1);
    if (item.empty())
      fail(text, "empty sim option (two '&' in a row, or a trailing '&')");
    const auto eq = item.find('=');
    if (eq == std::string_view::npos) {
      fail(text, fmt::format("sim option '{}' has no value; write key=value", item));
    }
    const std::string_view key = item.substr(0, eq);
    const std::string_view value = item.substr(eq + 1);
    if (!seen.insert(std::string(key)).second) {
      fail(text, fmt::format("sim option '{}' is given twice", key));
    }
    SimBusOptions& o = uri.sim;
    if (key == "bitrate") {
      o.bitrate = parse_unsigned<std::uint32_t>(text, key, value);
      if (o.bitrate == 0 || o.bitrate > kMaxBitrate) {
        fail(text, fmt::format("sim bitrate {} is out of range 1..{} bit/s", value, kMaxBitrate));
      }
    } else if (key == "drop") {
      o.drop_probability = parse_probability(text, key, value);
    } else if (key == "corrupt") {
      o.corrupt_probability = parse_probability(text, key, value);
    } else if (key == "delay") {
      o.delay_probability = parse_probability(text, key, value);
    } else if (key == "delay_max_us") {
      o.delay_max = std::chrono::microseconds(parse_unsigned<std::uint32_t>(text, key, value));
    } else if (key == "seed") {
      o.seed = parse_unsigned<std::uint64_t>(text, key, value);
    } else {
      fail(text, fmt::format("unknown sim option '{}'; the options are bitrate, drop, corrupt, "
                             "delay, delay_max_us and seed",
                             key));
    }
  }
}

}  // namespace

BusUri BusUri::parse(std::string_view text) {
  if (text.empty())
    fail(text, "empty");
  BusUri uri;
  const auto colon = text.find(':');
  if (colon == std::string_view::npos) {
    uri.kind = Kind::SocketCan;
    uri.interface = parse_interface(text, text);
    return uri;
  }
  const std::string_view scheme = text.substr(0, colon);
  const std::string_view rest = text.substr(colon + 1);
  if (scheme == "socketcan") {
    uri.kind = Kind::SocketCan;
    uri.interface = parse_interface(text, rest);
  } else if (scheme == "ipc") {
    uri.kind = Kind::Ipc;
    parse_ipc(text, rest, uri);
  } else if (scheme == "sim") {
    uri.kind = Kind::Sim;
    parse_sim(text, rest, uri);
  } else {
    fail(text,
         fmt::format("unknown scheme '{}:'; the schemes are socketcan:, ipc: and sim:", scheme));
  }
  return uri;
}

std::string BusUri::to_string() const {
  switch (kind) {
    case Kind::SocketCan:
      return "socketcan:" + interface;
    case Kind::Ipc:
      return "ipc:" + ipc_path +
             (ipc_access.group.empty() ? std::string() : "?group=" + ipc_access.group);
    case Kind::Sim: {
      const SimBusOptions defaults;
      std::string query;
      auto add = [&](std::string_view key, const auto& value) {
        query += query.empty() ? '?' : '&';
        query += fmt::format("{}={}", key, value);
      };
      if (sim.bitrate != defaults.bitrate)
        add("bitrate", sim.bitrate);
      if (sim.drop_probability != defaults.drop_probability)
        add("drop", sim.drop_probability);
      if (sim.corrupt_probability != defaults.corrupt_probability) {
        add("corrupt", sim.corrupt_probability);
      }
      if (sim.delay_probability != defaults.delay_probability)
        add("delay", sim.delay_probability);
      if (sim.delay_max != defaults.delay_max)
        add("delay_max_us", sim.delay_max.count());
      if (sim.seed != defaults.seed)
        add("seed", sim.seed);
      return "sim:" + query;
    }
  }
  return {};
}

std::string BusUri::display() const {
  if (kind == Kind::Ipc && !ipc_name.empty()) {
    return "ipc:" + ipc_name +
           (ipc_access.group.empty() ? std::string() : "?group=" + ipc_access.group);
  }
  return to_string();
}

std::string_view bus_uri_forms() {
  return kForms;
}

std::unique_ptr<Bus> open_bus(const BusUri& uri, SimBus* sim) {
  switch (uri.kind) {
    case BusUri::Kind::SocketCan:
      return SocketCanBus::open(uri.interface);
    case BusUri::Kind::Ipc:
      try {
        return IpcBus::connect(uri.ipc_path, uri.ipc_access);
      } catch (const std::system_error& e) {
        if (e.code() != make_error_code(BusErrc::HubNotRunning))
          throw;
        // Say it in terms of the URI the user wrote, with both ways to get a hub.
        throw std::system_error(
            e.code(), fmt::format("nothing serves {} ({}); start a hub with `ds402-can hub {}`, "
                                  "or start the drive emulator on {}, which serves the hub itself",
                                  uri.ipc_path, uri.display(), uri.display(), uri.display()));
      }
    case BusUri::Kind::Sim:
      if (sim == nullptr) {
        throw std::invalid_argument(fmt::format(
            "{} is an in-memory bus that exists only inside one process; a program that talks to "
            "other processes needs ipc:NAME or a SocketCAN interface\n{}",
            uri.to_string(), kForms));
      }
      return sim->attach("sim0");
  }
  throw std::invalid_argument("bus URI of unknown kind");
}

}  // namespace canopen
