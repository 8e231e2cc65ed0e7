// The controlword commands of cia402/drive_state.hpp: the values a master
// writes and the bit patterns a drive decodes (IEC 61800-7-201, table "Device
// control commands"), one definition for both.

#include <catch2/catch.hpp>

#include "cia402/drive_state.hpp"

using cia402::DriveCommand;

TEST_CASE("controlword: the words a master writes", "[402][controlword]") {
  CHECK(cia402::controlword_for(DriveCommand::Shutdown) == 0x0006);
  CHECK(cia402::controlword_for(DriveCommand::SwitchOn) == 0x0007);
  CHECK(cia402::controlword_for(DriveCommand::EnableOperation) == 0x000F);
  CHECK(cia402::kControlwordEnableOperation == 0x000F);
  CHECK(cia402::kControlwordHomingStart == 0x001F);
  // Halt in profile velocity, and halt of a running homing with bit 4 kept high.
  CHECK(cia402::with_halt(cia402::kControlwordEnableOperation) == 0x010F);
  CHECK(cia402::with_halt(cia402::kControlwordHomingStart) == 0x011F);
}

TEST_CASE("controlword: every command decodes from the word written for it", "[402][controlword]") {
  for (const auto c : {DriveCommand::Shutdown, DriveCommand::SwitchOn, DriveCommand::SwitchOnAndEnable,
                       DriveCommand::EnableOperation, DriveCommand::DisableVoltage, DriveCommand::QuickStop,
                       DriveCommand::DisableOperation, DriveCommand::FaultReset}) {
    INFO(cia402::to_string(c));
    CHECK(cia402::is_command(cia402::controlword_for(c), c));
  }
  // The x bits do not matter: bit 4 (homing start) and bit 8 (halt) with enable operation.
  CHECK(cia402::is_command(0x011F, DriveCommand::EnableOperation));
  CHECK_FALSE(cia402::is_command(0x000F, DriveCommand::Shutdown));
  CHECK_FALSE(cia402::is_command(0x0006, DriveCommand::EnableOperation));
  // Bit 1 low is disable voltage whatever bits 0, 2, 3 say; bit 2 low with bit 1 high is quick stop.
  CHECK(cia402::is_command(0x000D, DriveCommand::DisableVoltage));
  CHECK(cia402::is_command(0x000B, DriveCommand::QuickStop));
  CHECK_FALSE(cia402::is_command(0x000B, DriveCommand::EnableOperation));
}
