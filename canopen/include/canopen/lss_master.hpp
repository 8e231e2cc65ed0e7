#pragma once
// The LSS master (CiA 305): one request at a time to the LSS slaves on the
// bus, each answered through a callback with an LssMasterResult.
//
// | request                   | answered when                                | status            |
// |---------------------------|----------------------------------------------|-------------------|
// | switch_state_global,      | never: the services have no answer; the      | -                 |
// | activate_bit_timing       | frame is sent at once                        |                   |
// | switch_state_selective    | 0x44, or the timeout                         | Ok / NoResponse   |
// | configure_node_id, _bit_  | the answer (error code 0: Ok, else Refused   | Ok / Refused /    |
// | timing, store_configu...  | with error_code, specific_error), or timeout | NoResponse        |
// | inquire                   | the answer (value), or the timeout           | Ok / NoResponse   |
// | identify_remote_slaves,   | the end of the timeout: several slaves may   | Ok / NoResponse   |
// | identify_non_configured   | answer, so the master always waits it out    |                   |
// | fastscan                  | the scan's end: the address of the slave it  | Ok + address /    |
// |                           | selected (now in configuration), or none     | NoResponse        |
//
// Fastscan (CiA 305): a restart (BitChecked 0x80) that every non-configured
// slave in waiting answers; then for each address part (vendor-ID, product
// code, revision, serial number) and each bit from 31 down to 0 the master
// asks "do bits 31..b of your part equal these?" with bit b guessed 0; no
// answer within the timeout means it is 1. A confirmation (BitChecked 0,
// LSSNext = the next part) moves the slaves that match the whole part on; the
// last one (LSSNext 0) selects the single slave left. Each step waits the
// whole timeout, since several slaves may answer it: 1 + 4 x 33 steps.
// To find every slave: fastscan, configure_node_id, switch_state_global
// (waiting) (the slave now has a pending node-ID and no longer takes part),
// and again until fastscan answers NoResponse.

#include <spdlog/logger.h>

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>

#include "canopen/lss.hpp"
#include "canopen/service.hpp"

namespace canopen {

enum class LssMasterStatus : std::uint8_t {
  Ok,          ///< the service succeeded
  Refused,     ///< the slave answered with an error code (error_code, specific_error)
  NoResponse,  ///< nothing came within the timeout (for fastscan: no slave found)
};

/// What a confirmed service gives back.
struct LssMasterResult {
  LssCs service = LssCs::SwitchStateGlobal;  ///< the request's command specifier
  LssMasterStatus status = LssMasterStatus::NoResponse;
  std::uint8_t error_code = 0;        ///< configure / store: byte 1 of the answer
  std::uint8_t specific_error = 0;    ///< byte 2, when error_code is 0xFF
  std::uint32_t value = 0;            ///< inquire: the value (node-ID in the low byte)
  std::optional<LssAddress> address;  ///< fastscan: the selected slave's LSS address
  TimePoint time{};                   ///< when the result was known
};

struct LssMasterConfig {
  /// How long the master waits for an answer (and, for identify and each
  /// fastscan step, for every answer). CiA 305 leaves it to the master; it
  /// must cover the slaves' reaction time and the bus time of the answers.
  Duration timeout = std::chrono::milliseconds(10);
};

class LssMaster final : public Service {
 public:
  using Handler = std::function<void(const LssMasterResult& result)>;

  explicit LssMaster(std::shared_ptr<spdlog::logger> logger, LssMasterConfig config = {});

  /// Whether a confirmed request is outstanding (a new one is then refused: false).
  bool busy() const { return pending_.has_value(); }
  /// Abandons the outstanding request without calling its handler.
  void cancel();

  // Unconfirmed services: sent at once. False (nothing sent) while busy.
  bool switch_state_global(LssState state, FrameSink& out);
  /// Every slave in configuration switches after `switch_delay_ms`, and is
  /// silent for twice that; wait before the next request.
  bool activate_bit_timing(std::uint16_t switch_delay_ms, FrameSink& out);

  // Confirmed services: false (nothing sent) while busy or for a value the
  // service cannot carry; else `done` is called exactly once, later.
  bool switch_state_selective(const LssAddress& address, TimePoint now, FrameSink& out,
                              Handler done);
  /// `node_id` 1..127, or kLssUnconfiguredNodeId to take the node-ID away.
  bool configure_node_id(std::uint8_t node_id, TimePoint now, FrameSink& out, Handler done);
  bool configure_bit_timing(std::uint8_t table_index, TimePoint now, FrameSink& out, Handler done,
                            std::uint8_t table_selector = kLssStandardBitTimingTable);
  bool store_configuration(TimePoint now, FrameSink& out, Handler done);
  /// `what`: one of LssCs::InquireVendorId .. LssCs::InquireNodeId.
  bool inquire(LssCs what, TimePoint now, FrameSink& out, Handler done);
  bool identify_remote_slaves(const LssAddressRange& range, TimePoint now, FrameSink& out,
                              Handler done);
  bool identify_non_configured(TimePoint now, FrameSink& out, Handler done);
  bool fastscan(TimePoint now, FrameSink& out, Handler done);

  /// Takes LSS answers (COB-ID 0x7E4, 8 bytes); ignores every other frame.
  void on_frame(const Frame& frame, TimePoint now, FrameSink& out) override;
  /// The timeout of the outstanding request or fastscan step.
  void on_time(TimePoint now, FrameSink& out) override;
  std::optional<TimePoint> next_deadline() const override;

 private:
  struct Pending {
    LssCs service;
    LssCs answer;   // the cs that answers it
    bool wait_all;  // identify / fastscan: several may answer; wait the timeout out
    bool answered = false;
    TimePoint deadline{};
    Handler done;
    LssMasterResult result{};
  };
  // Where a fastscan stands: the part and bit being asked, the value so far.
  struct Scan {
    bool restarted = false;  // the restart (0x80) was answered
    std::uint8_t sub = 0;
    int bit = 31;  // -1: the confirmation of `sub`
    LssAddress address{};
  };

  bool start(LssCs service, LssCs answer, bool wait_all, const Frame& request, TimePoint now,
             FrameSink& out, Handler done);
  void finish(TimePoint now);
  void fastscan_step(bool answered, TimePoint now, FrameSink& out);
  void send_fastscan(std::uint32_t id_number, std::uint8_t bit_checked, std::uint8_t sub,
                     std::uint8_t next, TimePoint now, FrameSink& out);

  LssMasterConfig config_;
  std::shared_ptr<spdlog::logger> logger_;
  std::optional<Pending> pending_;
  std::optional<Scan> scan_;
};

}  // namespace canopen
