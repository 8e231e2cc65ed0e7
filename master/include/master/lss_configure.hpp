#pragma once
// Node-IDs for the devices that have none (CiA 305 Layer Setting Services):
// lss_configure finds them one at a time by fastscan and gives each the
// node-ID of the axis whose LSS address (0x1018: vendor-ID, product code,
// revision number, serial number) it has. An axis is matched by its
// serial_number in the robot configuration, and by its vendor_id,
// product_code and revision_number where given (a part not given matches any
// value).
//
// Per device: fastscan leaves it in the configuration state; configure
// node-ID; switch state global (waiting), upon which it resets communication
// with its node-ID and boots up (CiA 305: an unconfigured device given a
// node-ID). Having one now it takes no part in the next fastscan, and the
// run ends when no device answers the fastscan's restart and none answers
// identify non-configured remote slave either (one that does was lost by a
// step whose answer came late: the scan runs again, up to three times, then
// the run fails, FailureKind::MissingNode). A device whose
// address no axis has is named and left without a node-ID (it would be found
// by every later scan), and the run fails: FailureKind::WrongDevice.
//
// Each fastscan step waits the whole step timeout (several devices may
// answer): 1 + 4 x 33 steps per device found, one more scan's restart and
// the identify at the end. The devices' boot-ups come while the next device is scanned; a
// bring-up afterwards (Master::bring_up) resets and checks them as usual.

#include <optional>
#include <string>
#include <vector>

#include "canopen/lss.hpp"
#include "canopen/time.hpp"
#include "cia402/robot_config.hpp"
#include "master/failure.hpp"
#include "master/master.hpp"

namespace master {

/// What the configuration says of an axis's LSS address; unset parts match any value.
struct AxisLssAddress {
  const cia402::AxisSettings* axis = nullptr;
  std::uint32_t serial_number = 0;
  std::optional<std::uint32_t> vendor_id;
  std::optional<std::uint32_t> product_code;
  std::optional<std::uint32_t> revision_number;

  bool matches(const canopen::LssAddress& a) const;
  /// Whether one device could match both.
  bool overlaps(const AxisLssAddress& other) const;
};

/// The LSS addresses of the axes that have a serial_number. Throws
/// std::invalid_argument naming both axes when one device could match two.
std::vector<AxisLssAddress> axis_lss_addresses(const cia402::RobotSettings& robot);

/// "vendor 0x... product 0x... revision 0x... serial 0x...".
std::string to_string(const canopen::LssAddress& address);

struct LssConfigured {
  canopen::LssAddress address;
  std::string axis;
  std::uint8_t node = 0;
};

struct LssConfigureReport {
  std::vector<LssConfigured> configured;  ///< in the order found
  std::optional<canopen::LssAddress> unknown;  ///< a device no axis matches (failure is WrongDevice)
  Failure failure;
  canopen::Duration duration{};
};

struct LssConfigureRequest {
  std::vector<AxisLssAddress> axes;  ///< axis_lss_addresses(master.robot())
  canopen::Duration step_timeout = std::chrono::milliseconds(25);
};

/// Runs on `master`'s executor and bus; `done` is called exactly once.
void lss_configure(Master& master, LssConfigureRequest request, Master::Done<LssConfigureReport> done);

}  // namespace master
