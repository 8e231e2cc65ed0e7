#pragma once
// Private parts of the Master shared by its source files: per-node state,
// statusword watches, the typed SDO helpers and the operation runs.

#include <fmt/format.h>

#include <array>
#include <memory>
#include <set>
#include <type_traits>

#include "canopen/od_types.hpp"
#include "cia402/objects.hpp"
#include "master/master.hpp"

namespace master {

struct Master::NodeState {
  std::uint8_t node = 0;
  std::unique_ptr<canopen::SdoClient> sdo;
  std::optional<std::uint16_t> controlword;  ///< the last one written
  /// 0x607C as the master last wrote it (confirmed), until the node boots
  /// up again: HomingRun writes 0x607C only when its offset differs.
  std::optional<std::int32_t> home_offset;
  std::optional<canopen::EmcyMessage> last_emcy;
  /// Why two devices answer as this node-ID (two boot-ups for one reset,
  /// twice; heartbeats of two producers), in words; empty: none seen.
  std::string duplicate;
};

struct Master::Watch {
  std::uint8_t node = 0;
  Predicate predicate;
  WatchDone done;
  canopen::TimerId timer = 0;
};

template <class T>
void Master::read_value(std::uint8_t node, std::uint16_t index, std::uint8_t sub,
                        std::function<void(const Failure&, T)> done) {
  sdo(node).upload(executor_.now(), driver_.sink(), index, sub,
                   [this, index, sub, done = std::move(done)](const canopen::SdoResult& r) {
                     std::error_code ec;
                     const T v = r.value<T>(ec);
                     if (ec) {
                       canopen::SdoResult copy = r;
                       copy.error = ec;
                       done(sdo_failure(copy, fmt::format("reading 0x{:04X}:{:02X}", index, sub)),
                            T{});
                       return;
                     }
                     done(Failure{}, v);
                   });
  driver_.poke();
}

template <class T>
void Master::write_value(std::uint8_t node, std::uint16_t index, std::uint8_t sub, T value,
                         FailureDone done) {
  sdo(node).download_value(
      executor_.now(), driver_.sink(), index, sub, value,
      [this, node, index, sub, value, done = std::move(done)](const canopen::SdoResult& r) {
        if (index == cia402::od::k607c_home_offset) {
          if constexpr (std::is_same_v<T, std::int32_t>)
            node_state(node).home_offset = r ? std::optional<std::int32_t>(value) : std::nullopt;
          else
            node_state(node).home_offset.reset();
        }
        if (!r) {
          done(sdo_failure(r, fmt::format("writing {} to 0x{:04X}:{:02X}", value, index, sub)));
          return;
        }
        done(Failure{});
      });
  driver_.poke();
}

/// Output degrees of a count on `axis` (0 if the axis is unknown).
inline double degrees_of(const cia402::AxisSettings* axis, std::int64_t counts) {
  return axis != nullptr ? axis->degrees_of(counts) : 0.0;
}

/// "1.500 s".
inline std::string seconds_text(canopen::Duration d) {
  return fmt::format("{:.3f} s", std::chrono::duration<double>(d).count());
}

}  // namespace master
