#pragma once
// The homing method table the drive's homing engine runs on. It is the
// profile's one table (cia402/homing_method.hpp), named in this namespace so
// that the engine reads in the profile's words; the emulator adds nothing to
// it (docs/HOMING.md: what each method does here).

#include "cia402/homing_method.hpp"

namespace emulator {

using cia402::FinalTransition;
using cia402::HomingFamily;
using cia402::HomingMethodInfo;
using cia402::HomingSignal;
using cia402::homing_method_info;
using cia402::implemented_homing_methods;
using cia402::is_reserved_homing_method;

}  // namespace emulator
