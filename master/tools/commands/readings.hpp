#pragma once
// Listening to the drives' TPDOs (positions, accuracy, status): what the
// process image has heard from each configured axis.

#include <vector>

#include "context.hpp"
#include "master/process_image.hpp"

namespace ds402_master {

struct Reading {
  const cia402::AxisSettings* axis;
  const master::DriveImage* image;
};

/// Listens for `d` so that heartbeats and TPDOs are heard.
void listen_for(Session& s, canopen::Duration d);

/// Listens until every axis has sent TPDO1 and TPDO2, or the loss deadline
/// passes; `failure` names the silent axes (MissingNode).
std::vector<Reading> read_positions(Session& s, const Context& c, master::Failure& failure);

}  // namespace ds402_master
