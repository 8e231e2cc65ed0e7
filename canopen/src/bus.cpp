#include "canopen/bus.hpp"

#include <string>

namespace canopen {

bool Filter::matches(const Frame& f) const {
  bool hit = (f.id & mask) == (id & mask);
  if (match_extended) hit = hit && (f.is_extended() == extended);
  if (match_remote) hit = hit && (f.is_remote() == remote);
  return hit != inverted;
}

std::size_t Bus::receive_many(std::span<RxFrame> out) {
  std::size_t n = 0;
  while (n < out.size()) {
    auto rx = receive();
    if (!rx) break;
    out[n++] = *rx;
  }
  return n;
}

const char* to_string(LinkState state) noexcept {
  switch (state) {
    case LinkState::Up:
      return "up";
    case LinkState::Down:
      return "down";
    case LinkState::Disconnected:
      return "disconnected";
  }
  return "unknown";
}

namespace {

class BusCategory final : public std::error_category {
 public:
  const char* name() const noexcept override { return "can-bus"; }
  std::string message(int value) const override {
    switch (static_cast<BusErrc>(value)) {
      case BusErrc::InvalidFrame:
        return "invalid CAN frame (identifier or length out of range for its format)";
      case BusErrc::FdNotSupported:
        return "CAN FD frame on an interface that is not FD-capable";
      case BusErrc::TxQueueFull:
        return "transmit queue full, frame dropped";
      case BusErrc::Disconnected:
        return "bus disconnected";
      case BusErrc::NoSuchInterface:
        return "no such CAN interface";
      case BusErrc::CanNotSupported:
        return "this kernel has no SocketCAN support";
      case BusErrc::HubNotRunning:
        return "no ipc: hub is running on this socket";
      case BusErrc::InvalidUri:
        return "invalid bus URI";
      case BusErrc::UnsafeFolder:
        return "the ipc: socket folder is not safe (another user's, or writable by others)";
      case BusErrc::PeerRefused:
        return "the ipc: peer runs as another user, and the bus is not shared with it "
               "(share it with a group: ipc:NAME?group=GROUP)";
      case BusErrc::HubFull:
        return "the ipc: hub is full and refused the connection (raise its limit: "
               "`ds402-can hub --max-clients N`, `ds402-drive-emulator --hub-max-clients N`)";
    }
    return "unknown bus error " + std::to_string(value);
  }
};

}  // namespace

const std::error_category& bus_category() noexcept {
  static const BusCategory category;
  return category;
}

std::error_code make_error_code(BusErrc e) noexcept {
  return {static_cast<int>(e), bus_category()};
}

}  // namespace canopen
