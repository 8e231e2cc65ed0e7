#include "canopen/lss.hpp"

#include "canopen/od_types.hpp"

namespace canopen {

Frame make_lss_frame(std::uint32_t cob_id, LssCs cs, std::initializer_list<std::uint8_t> bytes) {
  Frame f;
  f.id = cob_id;
  f.len = kLssFrameLength;
  f.data[0] = static_cast<std::uint8_t>(cs);
  std::size_t i = 1;
  for (const std::uint8_t b : bytes) {
    if (i >= kLssFrameLength)
      break;
    f.data[i++] = b;
  }
  return f;
}

Frame make_lss_frame_u32(std::uint32_t cob_id, LssCs cs, std::uint32_t value) {
  Frame f = make_lss_frame(cob_id, cs);
  encode(value, &f.data[1]);
  return f;
}

bool is_lss_frame(const Frame& frame, std::uint32_t cob_id) {
  return frame.id == cob_id && frame.len == kLssFrameLength && !frame.is_extended() &&
         !frame.is_remote() && !frame.is_error() && !frame.is_fd();
}

std::uint32_t lss_u32(const Frame& frame) {
  return static_cast<std::uint32_t>(load_le(&frame.data[1], 4));
}

std::string_view to_string(LssState state) {
  switch (state) {
    case LssState::Waiting:
      return "waiting";
    case LssState::Configuration:
      return "configuration";
  }
  return "unknown";
}

}  // namespace canopen
