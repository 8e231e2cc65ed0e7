#pragma once
// Conversion between Frame and the Linux <linux/can.h> structures, the wire
// format of SocketCAN, of the ipc: bus packets (docs/ARCHITECTURE.md) and of pcap records
// (LINKTYPE_CAN_SOCKETCAN). One place, so every transport lays frames out alike.

#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>

#include "canopen/frame.hpp"

namespace canopen::linux_can {

inline constexpr std::size_t kCanMtu = 16;    ///< sizeof(struct can_frame)
inline constexpr std::size_t kCanFdMtu = 72;  ///< sizeof(struct canfd_frame)

/// Writes `frame` as struct can_frame (classic, error and remote frames) or
/// struct canfd_frame (FD) into `out`, host byte order for can_id as the kernel
/// uses. Returns the number of bytes written (16 or 72); `out` must hold 72.
std::size_t encode(const Frame& frame, std::span<std::uint8_t, kCanFdMtu> out);

/// Reads a 16-byte can_frame or a 72-byte canfd_frame. Any other size, a
/// length field out of range, or a 72-byte packet with the RTR or error flag
/// (CAN FD has no remote frames; error frames are always struct can_frame)
/// gives nullopt: the caller treats it as a bad packet.
std::optional<Frame> decode(std::span<const std::uint8_t> packet);

/// The 32-bit can_id word with CAN_EFF_FLAG / CAN_RTR_FLAG / CAN_ERR_FLAG.
std::uint32_t can_id_word(const Frame& frame);

}  // namespace canopen::linux_can
