#pragma once
// candump's interface argument with filters (can-utils candump.c, its -h text):
//
//   URI[,FILTER[,FILTER...]]
//     <can_id>:<can_mask>   pass when <received_can_id> & mask == can_id & mask
//     <can_id>~<can_mask>   pass when <received_can_id> & mask != can_id & mask
//     #<error_mask>         error frames of these classes (CAN_ERR_* bits of the
//                           error frame's id, <linux/can/error.h>); turns them on
//     j | J                 join: a frame must pass every filter, not just one
//
//   Values are hex. An id written with 8 digits is extended (CAN_EFF_FLAG);
//   in the mask, 80000000 (CAN_EFF_FLAG) and 40000000 (CAN_RTR_FLAG) compare
//   the frame format and the remote flag, as the kernel's CAN_RAW_FILTER does;
//   CAN_ERR_FLAG in a mask is ignored, as candump does.
//   Examples: "vcan0,123:7FF" only 0x123; "ipc:demo,0~700" all but ids 0x000-0x0FF;
//   "ipc:demo,700~780" all but heartbeats (0x700-0x77F); "ipc:demo,#FFFFFFFF" all errors.

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "canopen/bus.hpp"

namespace canopen {

inline constexpr std::uint32_t kCanEffFlag = 0x80000000;  ///< CAN_EFF_FLAG
inline constexpr std::uint32_t kCanRtrFlag = 0x40000000;  ///< CAN_RTR_FLAG
inline constexpr std::uint32_t kCanErrFlag = 0x20000000;  ///< CAN_ERR_FLAG

struct CandumpArgument {
  std::string uri;
  std::vector<Filter> filters;             ///< empty: every frame passes
  std::optional<std::uint32_t> error_mask; ///< set by "#mask": which error classes pass
  bool join = false;                       ///< "j": all filters must pass (default: any)

  /// Whether a received frame passes, as candump with these filters shows it:
  /// error frames by error_mask alone, the rest by the filters (any, or all when joined).
  bool passes(const Frame& frame) const;
};

/// Splits "URI,FILTER,..." and parses the filters; throws std::invalid_argument
/// naming the filter that is wrong and what the forms are.
CandumpArgument parse_candump_argument(std::string_view text);

}  // namespace canopen
