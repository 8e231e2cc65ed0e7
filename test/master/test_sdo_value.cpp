// ds402-master sdo's values (master/tools/sdo_value.hpp): typed by the
// object's CiA 301 data type, encoded and range-checked by canopen::Value.

#include <catch2/catch.hpp>

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "sdo_value.hpp"

using canopen::DataType;
using ds402_master::decode_value;
using ds402_master::encode_value;

TEST_CASE("sdo value: an INTEGER32 object reads as a signed number, not as its bit pattern",
          "[cli][sdo]") {
  const std::array<std::uint8_t, 4> minus_24 = {0xE8, 0xFF, 0xFF, 0xFF};  // 0x6064 = -24
  const auto typed = decode_value(minus_24, DataType::Integer32);
  CHECK(typed.text == "-24");
  CHECK(typed.value.get<std::int64_t>() == -24);
  // Without a type only the size is known: unsigned, with its hex.
  const auto guessed = decode_value(minus_24, std::nullopt);
  CHECK(guessed.text == "0xFFFFFFE8 (4294967272)");
}

TEST_CASE("sdo value: each --type name is the CiA 301 type it stands for", "[cli][sdo]") {
  CHECK(ds402_master::parse_type_name("i32") == DataType::Integer32);
  CHECK(ds402_master::parse_type_name("u8") == DataType::Unsigned8);
  CHECK(ds402_master::parse_type_name("f64") == DataType::Real64);
  CHECK(ds402_master::parse_type_name("str") == DataType::VisibleString);
  CHECK(ds402_master::parse_type_name("bytes") == DataType::OctetString);
  CHECK_FALSE(ds402_master::parse_type_name("int"));
}

TEST_CASE("sdo value: encoding checks the range of the type", "[cli][sdo]") {
  std::string error;
  CHECK(encode_value("-24", DataType::Integer32, 0, error) ==
        std::vector<std::uint8_t>{0xE8, 0xFF, 0xFF, 0xFF});
  CHECK(encode_value("0x1234", DataType::Unsigned16, 0, error) ==
        std::vector<std::uint8_t>{0x34, 0x12});
  CHECK_FALSE(encode_value("300", DataType::Unsigned8, 0, error));
  CHECK_THAT(error, Catch::Contains("300") && Catch::Contains("UNSIGNED8"));
  CHECK_FALSE(encode_value("-1", DataType::Unsigned32, 0, error));
  CHECK_FALSE(encode_value("1.5", DataType::Integer16, 0, error));
  CHECK_THAT(error, Catch::Contains("is not an integer"));
  CHECK(encode_value("01 0a:FF", DataType::OctetString, 0, error) ==
        std::vector<std::uint8_t>{0x01, 0x0A, 0xFF});
  // Without a type: the object's size, signed when the text is negative.
  CHECK(encode_value("-2", std::nullopt, 2, error) == std::vector<std::uint8_t>{0xFE, 0xFF});
  CHECK_FALSE(encode_value("1", std::nullopt, 3, error));
  CHECK_THAT(error, Catch::Contains("give its type with --type"));
}
