#pragma once
// Emergency objects (CiA 301 §7.2.7): the EMCY producer of a device and the
// EMCY consumer that decodes any node's EMCY frames.
//
// | COB-ID              | DLC | bytes 0-1          | byte 2                 | bytes 3-7 |
// |---------------------|-----|--------------------|------------------------|-----------------------|
// | 0x1014 (0x80+node)  | 8   | error code, LE     | error register 0x1001  | manufacturer-specific
// |
//
// Objects: 0x1001 error register, 0x1003 pre-defined error field (history,
// newest at sub 1; writing 0 to sub 0 clears it), 0x1014 COB-ID EMCY (bit 31 =
// not valid), 0x1015 inhibit time EMCY (UNSIGNED16, 100 µs), 0x1028 emergency
// consumer (one COB-ID per node).
//
// The producer follows the CiA 301 EMCY state machine: an error that appears
// sends its code; when the last active error clears, an "error reset" EMCY
// (code 0x0000, register as it now is) is sent. EMCY runs in Pre-operational
// and Operational only (set_active); what happens while inactive or inhibited
// is queued in order and sent later, one per inhibit time.

#include <spdlog/logger.h>

#include <array>
#include <bitset>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "canopen/nmt.hpp"
#include "canopen/service.hpp"

namespace canopen {

/// EMCY error codes (CiA 301 §7.2.7.1, table "emergency error codes"): the
/// generic codes. A device profile adds its own in the same ranges as values of
/// this type (CiA 402: `EmcyCode{0x8611}` following error) and names them
/// through an EmcyCodeNamer.
enum class EmcyCode : std::uint16_t {
  NoError = 0x0000,              ///< error reset or no error
  Generic = 0x1000,              ///< generic error
  Current = 0x2000,              ///< current, generic
  CurrentInputSide = 0x2100,     ///< current, CANopen device input side
  CurrentInside = 0x2200,        ///< current inside the CANopen device
  CurrentOutputSide = 0x2300,    ///< current, CANopen device output side
  Voltage = 0x3000,              ///< voltage, generic
  MainsVoltage = 0x3100,         ///< mains voltage
  VoltageInside = 0x3200,        ///< voltage inside the CANopen device
  OutputVoltage = 0x3300,        ///< output voltage
  Temperature = 0x4000,          ///< temperature, generic
  AmbientTemperature = 0x4100,   ///< ambient temperature
  DeviceTemperature = 0x4200,    ///< device temperature
  DeviceHardware = 0x5000,       ///< CANopen device hardware
  DeviceSoftware = 0x6000,       ///< CANopen device software, generic
  InternalSoftware = 0x6100,     ///< internal software
  UserSoftware = 0x6200,         ///< user software
  DataSet = 0x6300,              ///< data set
  AdditionalModules = 0x7000,    ///< additional modules
  Monitoring = 0x8000,           ///< monitoring, generic
  Communication = 0x8100,        ///< communication, generic
  CanOverrun = 0x8110,           ///< CAN overrun (objects lost)
  CanErrorPassive = 0x8120,      ///< CAN in error passive mode
  HeartbeatError = 0x8130,       ///< life guard error or heartbeat error
  RecoveredFromBusOff = 0x8140,  ///< recovered from bus off
  CanIdCollision = 0x8150,       ///< CAN-ID collision
  ProtocolError = 0x8200,        ///< protocol error, generic
  RpdoLengthError = 0x8210,      ///< PDO not processed due to length error
  RpdoLengthExceeded = 0x8220,   ///< PDO length exceeded
  /// DAM MPDO not processed, destination object not available
  MpdoDestinationNotAvailable = 0x8230,
  SyncDataLength = 0x8240,       ///< unexpected SYNC data length
  RpdoTimeout = 0x8250,          ///< RPDO timeout
  External = 0x9000,             ///< external error
  AdditionalFunctions = 0xF000,  ///< additional functions
  DeviceSpecific = 0xFF00,       ///< device specific, generic
};

/// Bits of the error register (CiA 301 object 0x1001). Generic is set
/// whenever any error is active.
enum class ErrorRegister : std::uint8_t {
  None = 0x00,
  Generic = 0x01,
  Current = 0x02,
  Voltage = 0x04,
  Temperature = 0x08,
  Communication = 0x10,  ///< overrun, error state
  DeviceProfile = 0x20,  ///< device profile specific
  Reserved = 0x40,       ///< always 0
  Manufacturer = 0x80,   ///< manufacturer-specific
};

constexpr ErrorRegister operator|(ErrorRegister a, ErrorRegister b) {
  return static_cast<ErrorRegister>(static_cast<std::uint8_t>(a) | static_cast<std::uint8_t>(b));
}
constexpr std::uint8_t to_byte(ErrorRegister r) {
  return static_cast<std::uint8_t>(r);
}

/// Names a profile's or manufacturer's codes; nullopt for codes it does not know.
using EmcyCodeNamer = std::function<std::optional<std::string_view>(std::uint16_t code)>;

/// The name of a generic CiA 301 code ("life guard error or heartbeat error"), if it is one.
std::optional<std::string_view> emcy_code_name(std::uint16_t code);
/// The name of the code's class from its leading digits, for any code
/// (0x2310 → "current, CANopen device output side"; 0xFF42 → "device specific").
std::string_view emcy_code_class(std::uint16_t code);
/// "generic, communication" for 0x11; "none" for 0.
std::string error_register_text(std::uint8_t error_register);

/// One EMCY frame, decoded.
struct EmcyMessage {
  std::uint8_t node = 0;
  EmcyCode code = EmcyCode::NoError;
  std::uint8_t error_register = 0;
  std::array<std::uint8_t, 5> manufacturer{};
  TimePoint time{};

  bool is_reset() const { return code == EmcyCode::NoError; }
  std::uint16_t code_value() const { return static_cast<std::uint16_t>(code); }
};

/// "node 3 EMCY 0x8130 life guard error or heartbeat error; error register 0x11
/// (generic, communication); manufacturer 03 00 00 00 00". `namer` is asked first.
std::string describe(const EmcyMessage& message, const EmcyCodeNamer& namer = {});

/// Decodes an EMCY payload (8 bytes) as coming from `node`; nullopt if it is
/// not an 8-byte classic data frame.
std::optional<EmcyMessage> decode_emcy(const Frame& frame, std::uint8_t node);
/// Decodes an EMCY of the pre-defined connection set (COB-ID 0x081..0x0FF).
std::optional<EmcyMessage> decode_emcy(const Frame& frame);
/// The EMCY frame for `message` on `cob_id_emcy` (0x1014 layout).
Frame make_emcy_frame(std::uint32_t cob_id_emcy, const EmcyMessage& message);

/// An error condition the application reports to the producer.
struct EmcyError {
  EmcyCode code = EmcyCode::NoError;
  ErrorRegister register_bits = ErrorRegister::None;  ///< besides Generic, which is always set
  std::array<std::uint8_t, 5> manufacturer{};
  std::uint16_t history_info = 0;  ///< 0x1003 entry bits 31..16 (manufacturer-specific)
};

struct EmcyProducerOptions {
  std::uint8_t history_capacity = 8;    ///< 0x1003 sub-entries (0..254; 0 = no history)
  std::size_t queue_capacity = 16;      ///< EMCYs waiting for inhibit / NMT state; more are dropped
  bool reset_on_partial_clear = false;  ///< also send 0x0000 when one of several errors clears
};

class EmcyProducer final : public Service {
 public:
  /// COB-ID EMCY defaults to 0x80 + node_id (valid); inhibit time 0. Starts
  /// inactive (see set_active): EMCYs raised before the boot-up wait for it.
  EmcyProducer(std::uint8_t node_id, EmcyProducerOptions options,
               std::shared_ptr<spdlog::logger> logger);

  // --- parameters ---------------------------------------------------------
  /// 0x1014. InvalidValue if the CAN-ID does not fit its format or is
  /// restricted, or (Remote) if bits 29..0 change while both old and new
  /// value are valid (bit 31 clear). With bit 31 set nothing is sent and
  /// nothing is queued; errors are still tracked in 0x1001 and 0x1003.
  ParamStatus set_cob_id(std::uint32_t value, ParamWrite how = ParamWrite::Remote);
  std::uint32_t cob_id() const { return cob_id_.value; }
  /// 0x1015, in units of 100 µs. Always Ok; applies from the next EMCY on.
  ParamStatus set_inhibit_time(std::uint16_t hundred_us);
  std::uint16_t inhibit_time() const { return inhibit_100us_; }
  /// NMT state allows EMCY (Pre-operational, Operational) or not. Becoming
  /// active at `now` sends what was queued, from `now` on.
  void set_active(bool active, TimePoint now);

  // --- errors -------------------------------------------------------------
  /// An error appeared: it goes to 0x1001 and to the top of 0x1003, and its
  /// EMCY is sent (or queued). False, and nothing happens, if `error.code` is
  /// NoError or already active.
  bool raise(const EmcyError& error, TimePoint now, FrameSink& out);
  /// An error went away. When it was the last one, an error-reset EMCY
  /// (0x0000, register 0x00) is sent. False if the code was not active.
  bool clear(EmcyCode code, TimePoint now, FrameSink& out);
  /// Clears every active error (one error-reset EMCY if there were any).
  void clear_all(TimePoint now, FrameSink& out);
  bool is_active(EmcyCode code) const;
  std::span<const EmcyCode> active_errors() const { return active_codes_; }
  /// 0x1001: the bits of the active errors, Generic if any.
  std::uint8_t error_register() const;

  // --- 0x1003 pre-defined error field -------------------------------------
  /// sub 0: number of errors recorded.
  std::uint8_t history_count() const { return static_cast<std::uint8_t>(history_.size()); }
  /// sub `subindex` (1 = newest): error code in bits 15..0, history_info in
  /// 31..16; nullopt past history_count() or for sub 0.
  std::optional<std::uint32_t> history_entry(std::uint8_t subindex) const;
  /// A write to sub 0: 0 clears the history, anything else is InvalidValue
  /// (CiA 301).
  ParamStatus write_history_count(std::uint8_t value);
  std::uint8_t history_capacity() const { return options_.history_capacity; }

  // --- queue --------------------------------------------------------------
  std::size_t queued() const { return queue_.size(); }
  std::uint32_t dropped() const { return dropped_; }  ///< EMCYs lost to a full queue

  void on_frame(const Frame&, TimePoint, FrameSink&) override {}
  /// Sends the next queued EMCY when the inhibit time has passed.
  void on_time(TimePoint now, FrameSink& out) override;
  std::optional<TimePoint> next_deadline() const override;

 private:
  struct Pending {
    EmcyCode code = EmcyCode::NoError;
    std::uint8_t error_register = 0;
    std::array<std::uint8_t, 5> manufacturer{};
  };
  bool can_send() const { return active_ && !cob_id_.invalid() && is_usable_cob_id(cob_id_); }
  bool inhibited(TimePoint now) const;
  void submit(const Pending& p, TimePoint now, FrameSink& out);
  void send(const Pending& p, TimePoint now, FrameSink& out);

  std::uint8_t node_id_;
  EmcyProducerOptions options_;
  CobIdEntry cob_id_;
  std::uint16_t inhibit_100us_ = 0;
  bool active_ = false;
  TimePoint active_since_{};
  std::optional<TimePoint> last_sent_;
  std::vector<EmcyCode> active_codes_;
  std::vector<ErrorRegister> active_bits_;  ///< register bits of active_codes_[i]
  std::deque<std::uint32_t> history_;
  std::deque<Pending> queue_;
  std::uint32_t dropped_ = 0;
  std::shared_ptr<spdlog::logger> logger_;
};

class EmcyConsumer final : public Service {
 public:
  using EmcyHandler = std::function<void(const EmcyMessage& message)>;

  /// Consumes the pre-defined connection set: node n's EMCY on 0x80 + n.
  /// Starts inactive (see set_active).
  explicit EmcyConsumer(std::shared_ptr<spdlog::logger> logger);

  /// 0x1028 sub `node`: the COB-ID on which node `node` sends EMCY; bit 31
  /// set = not consumed. SubindexDoesNotExist unless node is 1..127;
  /// InvalidValue if a valid entry's CAN-ID is unusable.
  ParamStatus set_consumer_cob_id(std::uint8_t node, std::uint32_t value);
  std::optional<std::uint32_t> consumer_cob_id(std::uint8_t node) const;

  void set_active(bool active) { active_ = active; }
  void on_emcy(EmcyHandler handler) { on_emcy_ = std::move(handler); }
  /// For the profile's codes in describe(); the generic names are the fallback.
  void set_code_namer(EmcyCodeNamer namer) { namer_ = std::move(namer); }
  std::string describe(const EmcyMessage& message) const {
    return canopen::describe(message, namer_);
  }
  /// EMCY frames of a consumed COB-ID that were not 8 bytes long.
  std::uint32_t malformed() const { return malformed_; }

  void on_frame(const Frame& frame, TimePoint now, FrameSink& out) override;
  void on_time(TimePoint, FrameSink&) override {}
  std::optional<TimePoint> next_deadline() const override { return std::nullopt; }

 private:
  std::array<CobIdEntry, 128> cob_ids_{};  ///< [node], 0 unused
  /// The 11-bit CAN-IDs some valid entry of cob_ids_ consumes: every frame on
  /// the bus comes here, almost all of them no EMCY.
  std::bitset<kStandardIdMask + 1> standard_ids_;
  void index_cob_ids();
  bool active_ = false;
  std::uint32_t malformed_ = 0;
  EmcyHandler on_emcy_;
  EmcyCodeNamer namer_;
  std::shared_ptr<spdlog::logger> logger_;
};

}  // namespace canopen
