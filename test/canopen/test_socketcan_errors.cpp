// SocketCanBus::open() on what the kernel lacks: every failure says what is
// wrong and what to do. These run everywhere: in test_canopen on hosts without
// kernel CAN (socket(AF_CAN) fails there) and in test_socketcan inside the vcan
// VM, so each test asserts the branch the running kernel takes.

#include <sys/socket.h>
#include <unistd.h>

#include <linux/can.h>

#include <string>
#include <system_error>

#include <catch2/catch.hpp>

#include "canopen/bus.hpp"
#include "canopen/socketcan_bus.hpp"

using canopen::BusErrc;
using canopen::SocketCanBus;

namespace {

bool kernel_has_can_raw() {
  const int s = ::socket(PF_CAN, SOCK_RAW | SOCK_CLOEXEC, CAN_RAW);
  if (s < 0) return false;
  ::close(s);
  return true;
}

// The std::system_error open(interface) throws; fails the test if it throws nothing.
std::system_error open_error(const std::string& interface) {
  try {
    (void)SocketCanBus::open(interface);
  } catch (const std::system_error& e) {
    return e;
  }
  FAIL("SocketCanBus::open(\"" << interface << "\") succeeded, expected it to throw");
  return std::system_error(std::error_code{});
}

// An interface name nobody has: 15 characters, the longest Linux allows.
const std::string kMissingInterface = "ds402nosuchcan9";

}  // namespace

TEST_CASE("SocketCanBus::open names the ipc: bus when the kernel has no SocketCAN", "[socketcan]") {
  const bool has_can = kernel_has_can_raw();
  INFO("socket(AF_CAN, SOCK_RAW, CAN_RAW) " << (has_can ? "works" : "fails") << " on this kernel");
  const auto e = open_error(kMissingInterface);
  INFO("what(): " << e.what());
  const std::string what = e.what();
  if (!has_can) {
    CHECK(e.code() == BusErrc::CanNotSupported);
    CHECK_THAT(what, Catch::Contains("this kernel has no SocketCAN"));
    CHECK_THAT(what, Catch::Contains("socket(AF_CAN"));
    // The library names the URI, not an option: ds402-can takes it as an argument.
    CHECK_THAT(what, Catch::Contains("use the bus URI ipc:ds402 (the userspace bus) instead"));
    CHECK_THAT(what, !Catch::Contains("--bus"));
    CHECK_THAT(what, Catch::Contains("can_raw"));
    CHECK_FALSE(SocketCanBus::interface_available("vcan0"));
    CHECK(SocketCanBus::unavailable_reason("vcan0").find("ipc:") != std::string::npos);
  } else {
    // The same call on a kernel with CAN fails on the interface instead.
    CHECK(e.code() == BusErrc::NoSuchInterface);
  }
}

TEST_CASE("SocketCanBus::open gives the commands that create a missing vcan interface", "[socketcan]") {
  if (!kernel_has_can_raw()) {
    // The kernel check comes first, so the interface is never looked at.
    CHECK(open_error(kMissingInterface).code() == BusErrc::CanNotSupported);
    return;
  }
  const auto e = open_error(kMissingInterface);
  INFO("what(): " << e.what());
  CHECK(e.code() == BusErrc::NoSuchInterface);
  CHECK_THAT(std::string(e.what()),
             Catch::Contains("modprobe vcan; ip link add dev " + kMissingInterface +
                             " type vcan; ip link set up " + kMissingInterface));
  CHECK_FALSE(SocketCanBus::interface_available(kMissingInterface));
}

TEST_CASE("SocketCanBus::open refuses an interface that is not CAN", "[socketcan]") {
  if (!kernel_has_can_raw()) {
    CHECK(open_error("lo").code() == BusErrc::CanNotSupported);
    return;
  }
  const auto e = open_error("lo");  // the loopback interface exists on every Linux
  INFO("what(): " << e.what());
  CHECK(e.code() == BusErrc::NoSuchInterface);
  CHECK_THAT(std::string(e.what()), Catch::Contains("'lo' is not a CAN interface"));
  CHECK_FALSE(SocketCanBus::interface_available("lo"));
}

TEST_CASE("SocketCanBus::open rejects names Linux cannot have, on any kernel", "[socketcan]") {
  for (const std::string& name : {std::string{}, std::string(16, 'c'), std::string("vcan0-but-far-too-long")}) {
    INFO("interface name '" << name << "'");
    const auto e = open_error(name);
    CHECK(e.code() == BusErrc::NoSuchInterface);
    CHECK_THAT(std::string(e.what()), Catch::Contains("is not an interface name"));
    CHECK_FALSE(SocketCanBus::interface_available(name));
  }
}
