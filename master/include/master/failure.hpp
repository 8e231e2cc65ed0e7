#pragma once
// How a master operation failed: a kind (which the ds402-master program maps
// to its exit code), the node it concerns, what happened, and what to do next.

#include <cstdint>
#include <string>
#include <string_view>

namespace master {

enum class FailureKind : std::uint8_t {
  None,
  BusError,           ///< the bus could not be used (send refused, hub gone)
  MissingNode,        ///< no boot-up / no answer / no TPDO from a configured node
  WrongDevice,        ///< 0x1000 or 0x1018 does not match the configuration
  SdoFailed,          ///< an SDO transfer was aborted (code and object in the message)
  StateTimeout,       ///< the drive did not reach the requested CiA 402 state in time
  DriveFault,         ///< the drive is in Fault (0x603F and the EMCY in the message)
  HomingError,        ///< the drive reported a homing error (statusword bit 13)
  HomingTimeout,      ///< homing did not finish within its time-out
  HomingInterrupted,  ///< the drive reports homing interrupted / not started
  NodeReset,          ///< the node sent a boot-up during the operation (reset, power loss)
  NodeLost,           ///< heartbeat or TPDOs of the node stopped
  Halted,             ///< stopped by the master because another axis failed
  BadArgument,        ///< a request that cannot be carried out as given
  DuplicateNode,      ///< two devices answer as one node-ID (two boot-ups, two SDO answers)
};

std::string_view to_string(FailureKind kind);

struct Failure {
  FailureKind kind = FailureKind::None;
  std::uint8_t node = 0;  ///< 0: not one node
  std::string message;    ///< what was wrong, with the values
  std::string hint;       ///< what to do next

  explicit operator bool() const { return kind != FailureKind::None; }
  /// "message; hint".
  std::string text() const;
};

}  // namespace master
