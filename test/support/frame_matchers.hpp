#pragma once
// Catch2 matchers for CAN frames, so a failed check prints both frames in
// cansend syntax ("601#2F60600006000000") instead of two byte arrays:
//
//   CHECK_THAT(sent, test_support::IsFrame(0x601, {0x2F, 0x60, 0x60, 0x00, 0x06}));

#include <cstdint>
#include <algorithm>
#include <initializer_list>
#include <string>

#include <catch2/catch.hpp>

#include "canopen/cansend_syntax.hpp"
#include "canopen/frame.hpp"

namespace test_support {

class FrameMatcher final : public Catch::MatcherBase<canopen::Frame> {
 public:
  explicit FrameMatcher(canopen::Frame expected) : expected_(expected) {}

  bool match(const canopen::Frame& f) const override {
    if (f.id != expected_.id || f.len != expected_.len || f.flags != expected_.flags)
      return false;
    const auto a = f.payload();
    const auto b = expected_.payload();
    return std::equal(a.begin(), a.end(), b.begin(), b.end());
  }
  std::string describe() const override { return "is " + canopen::format_cansend(expected_); }

 private:
  canopen::Frame expected_;
};

/// A classic data frame with `id` and exactly these data bytes.
inline FrameMatcher IsFrame(std::uint32_t id, std::initializer_list<std::uint8_t> bytes) {
  return FrameMatcher(canopen::Frame::make(id, bytes));
}

}  // namespace test_support

namespace Catch {
/// Frames print in cansend syntax in Catch2's messages.
template <>
struct StringMaker<canopen::Frame> {
  static std::string convert(const canopen::Frame& f) { return canopen::format_cansend(f); }
};
}  // namespace Catch
