// Bus URIs: the forms of bus_uri.hpp, good and bad.

#include <stdlib.h>
#include <unistd.h>

#include <array>
#include <catch2/catch.hpp>
#include <string>
#include <system_error>

#include "canopen/bus_uri.hpp"

using namespace canopen;

namespace {

std::string uri_error(const std::string& text) {
  try {
    (void)BusUri::parse(text);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "(no error)";
}

// Sets DS402_IPC_DIR for one scope (tests run one TEST_CASE per process under CTest).
class IpcDirScope {
 public:
  explicit IpcDirScope(const char* dir) {
    if (const char* old = ::getenv("DS402_IPC_DIR"))
      old_ = old;
    if (dir != nullptr) {
      ::setenv("DS402_IPC_DIR", dir, 1);
    } else {
      ::unsetenv("DS402_IPC_DIR");
    }
  }
  ~IpcDirScope() {
    if (old_.empty()) {
      ::unsetenv("DS402_IPC_DIR");
    } else {
      ::setenv("DS402_IPC_DIR", old_.c_str(), 1);
    }
  }
  IpcDirScope(const IpcDirScope&) = delete;
  IpcDirScope& operator=(const IpcDirScope&) = delete;

 private:
  std::string old_;
};

}  // namespace

TEST_CASE("uri: SocketCAN interfaces, bare or with socketcan:", "[uri]") {
  for (const char* text : {"vcan0", "can0", "socketcan:vcan0", "socketcan:can_1.x-y"}) {
    INFO(text);
    const auto uri = BusUri::parse(text);
    CHECK(uri.kind == BusUri::Kind::SocketCan);
  }
  CHECK(BusUri::parse("vcan0").interface == "vcan0");
  CHECK(BusUri::parse("socketcan:can0").interface == "can0");
  CHECK(BusUri::parse("vcan0").to_string() == "socketcan:vcan0");
  CHECK(BusUri::parse("socketcan:can0") == BusUri::parse("can0"));
  CHECK(BusUri::parse("abcdefghijklmno").interface.size() == 15);  // IFNAMSIZ - 1
}

TEST_CASE("uri: ipc:NAME resolves against DS402_IPC_DIR", "[uri]") {
  {
    IpcDirScope dir(nullptr);
    ::unsetenv("XDG_RUNTIME_DIR");  // one TEST_CASE per process: nothing to restore
    const auto uri = BusUri::parse("ipc:ds402");
    const std::string folder = "/tmp/ds402-ipc-" + std::to_string(::geteuid());
    CHECK(uri.kind == BusUri::Kind::Ipc);
    CHECK(uri.ipc_path == folder + "/ds402.sock");
    CHECK(uri.ipc_name == "ds402");
    CHECK(uri.to_string() == "ipc:" + folder + "/ds402.sock");
    CHECK(uri.display() == "ipc:ds402");
    CHECK(uri.ipc_access == IpcAccess{});
  }
  {
    IpcDirScope dir("/run/user/1000/buses");
    CHECK(BusUri::parse("ipc:robot-1_a.b").ipc_path == "/run/user/1000/buses/robot-1_a.b.sock");
  }
}

TEST_CASE("uri: ipc:/absolute/path.sock names the socket directly", "[uri]") {
  const auto uri = BusUri::parse("ipc:/var/run/ds402/bus.sock");
  CHECK(uri.kind == BusUri::Kind::Ipc);
  CHECK(uri.ipc_path == "/var/run/ds402/bus.sock");
  CHECK(uri.ipc_name.empty());
  CHECK(uri.display() == "ipc:/var/run/ds402/bus.sock");
  CHECK(BusUri::parse(uri.to_string()) == uri);
}

TEST_CASE("uri: ?group=GROUP shares an ipc: bus with a group", "[uri]") {
  IpcDirScope dir("/run/ds402");
  const auto named = BusUri::parse("ipc:demo?group=robots");
  CHECK(named.ipc_path == "/run/ds402/demo.sock");
  CHECK(named.ipc_access.group == "robots");
  CHECK(named.display() == "ipc:demo?group=robots");
  CHECK(named.to_string() == "ipc:/run/ds402/demo.sock?group=robots");
  CHECK(BusUri::parse(named.to_string()).ipc_access == named.ipc_access);
  const auto path = BusUri::parse("ipc:/srv/bus.sock?group=cell_2.x-y");
  CHECK(path.ipc_path == "/srv/bus.sock");
  CHECK(path.ipc_access.group == "cell_2.x-y");
  CHECK(BusUri::parse(path.to_string()) == path);
}

TEST_CASE("uri: sim: with and without query options", "[uri]") {
  const auto plain = BusUri::parse("sim:");
  CHECK(plain.kind == BusUri::Kind::Sim);
  CHECK(plain.sim == SimBusOptions{});
  CHECK(plain.to_string() == "sim:");

  const auto uri = BusUri::parse(
      "sim:?bitrate=500000&drop=0.01&corrupt=0.001&delay=0.5&delay_max_us=250&seed=42");
  CHECK(uri.sim.bitrate == 500'000);
  CHECK(uri.sim.drop_probability == 0.01);
  CHECK(uri.sim.corrupt_probability == 0.001);
  CHECK(uri.sim.delay_probability == 0.5);
  CHECK(uri.sim.delay_max == std::chrono::microseconds(250));
  CHECK(uri.sim.seed == 42);
  CHECK(uri.to_string() ==
        "sim:?bitrate=500000&drop=0.01&corrupt=0.001&delay=0.5&delay_max_us=250&seed=42");
  CHECK(BusUri::parse(uri.to_string()) == uri);

  // Only non-default options are spelled out, in a fixed order.
  CHECK(BusUri::parse("sim:?seed=7&bitrate=250000").to_string() == "sim:?bitrate=250000&seed=7");
  CHECK(BusUri::parse("sim:?drop=1").sim.drop_probability == 1.0);
  CHECK(BusUri::parse("sim:?drop=0").sim.drop_probability == 0.0);
}

TEST_CASE("uri: bad URIs name the bad part and list the valid forms", "[uri]") {
  struct Case {
    const char* text;
    const char* says;
  };
  const std::array cases = {
      Case{"", "empty"},
      Case{"tcp:localhost", "unknown scheme 'tcp:'"},
      Case{"socketcan:", "interface name is empty"},
      Case{"abcdefghijklmnop", "16 characters"},
      Case{"vcan 0", "contains ' '"},
      Case{"socketcan:can/0", "contains '/'"},
      Case{"ipc:", "needs a NAME"},
      Case{"ipc:../etc/passwd", "starts with '.'"},
      Case{"ipc:.hidden", "starts with '.'"},
      Case{"ipc:a/b", "contains '/'"},
      Case{"ipc:bus name", "contains ' '"},
      Case{"ipc:/tmp/", "names a directory"},
      Case{"ipc:demo?grp=robots", "unknown ipc: option 'grp=robots'"},
      Case{"ipc:demo?group", "unknown ipc: option 'group'"},
      Case{"ipc:demo?group=", "must be 1..32 characters"},
      Case{"ipc:demo?group=-x", "not starting with '-'"},
      Case{"ipc:demo?group=a b", "contains ' '"},
      Case{"ipc:/tmp/a.sock?group=aaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaaa", "must be 1..32 characters"},
      Case{"sim:bitrate=500000", "as a query"},
      Case{"sim:?bitrate", "has no value"},
      Case{"sim:?bitrate=fast", "bitrate='fast' is not an unsigned integer"},
      Case{"sim:?bitrate=0", "out of range"},
      Case{"sim:?bitrate=9000000", "out of range"},
      Case{"sim:?bitrate=-1", "not an unsigned integer"},
      Case{"sim:?drop=1.5", "must lie in [0, 1]"},
      Case{"sim:?drop=-0.1", "must lie in [0, 1]"},
      Case{"sim:?drop=nan", "not a number"},
      Case{"sim:?corrupt=x", "corrupt='x' is not a number"},
      Case{"sim:?seed=1&seed=2", "'seed' is given twice"},
      Case{"sim:?seed=1&&drop=0", "empty sim option"},
      Case{"sim:?jitter=3", "unknown sim option 'jitter'"},
      Case{"sim:?delay_max_us=1e3", "not an unsigned integer"},
  };
  for (const auto& c : cases) {
    INFO("uri '" << c.text << "'");
    const std::string what = uri_error(c.text);
    CHECK_THAT(what, Catch::Contains(c.says));
    CHECK_THAT(what, Catch::Contains(std::string("'") + c.text + "'"));
    CHECK_THAT(what, Catch::Contains("ipc:/absolute/path.sock"));  // the forms are listed
  }
  const std::string too_long = "ipc:/" + std::string(120, 'x');
  CHECK_THAT(uri_error(too_long), Catch::Contains("at most 107"));
  CHECK_THAT(uri_error("ipc:" + std::string(65, 'n')), Catch::Contains("at most 64"));
  {
    IpcDirScope dir(("/" + std::string(100, 'd')).c_str());
    CHECK_THAT(uri_error("ipc:ds402"), Catch::Contains("set DS402_IPC_DIR to a shorter directory"));
  }
}

TEST_CASE("uri: the forms text lists every form", "[uri]") {
  const std::string forms(bus_uri_forms());
  for (const char* form : {"vcan0", "socketcan:", "ipc:NAME", "DS402_IPC_DIR", "XDG_RUNTIME_DIR",
                           "/tmp/ds402-ipc-<uid>", "?group=GROUP", "ipc:/absolute",
                           "sim:", "bitrate", "drop", "corrupt", "delay_max_us", "seed"}) {
    INFO(form);
    CHECK_THAT(forms, Catch::Contains(form));
  }
}

TEST_CASE("uri: sim: cannot be opened without an in-process SimBus", "[uri]") {
  try {
    (void)open_bus(BusUri::parse("sim:"));
    FAIL("no error");
  } catch (const std::invalid_argument& e) {
    CHECK_THAT(e.what(), Catch::Contains("inside one process"));
    CHECK_THAT(e.what(), Catch::Contains("ipc:NAME"));
  }
}

TEST_CASE("uri: ipc: without a hub says how to start one", "[uri]") {
  char dir_template[] = "/tmp/ds402-uri-test-XXXXXX";
  const char* dir = ::mkdtemp(dir_template);
  REQUIRE(dir != nullptr);
  IpcDirScope scope(dir);
  try {
    (void)open_bus(BusUri::parse("ipc:nobody-home"));
    FAIL("no error");
  } catch (const std::system_error& e) {
    CHECK(e.code() == make_error_code(BusErrc::HubNotRunning));
    CHECK_THAT(e.what(), Catch::Contains(std::string(dir) + "/nobody-home.sock"));
    CHECK_THAT(e.what(), Catch::Contains("`ds402-can hub ipc:nobody-home`"));
    CHECK_THAT(e.what(), Catch::Contains("drive emulator"));
  }
  ::rmdir(dir);
}
