// ds402-master status: the CiA 402 state (0x6041), mode (0x6061), position
// (0x6064), error code (0x603F) and NMT state of every axis.

#include <fmt/format.h>

#include <chrono>

#include "cli/cli11.hpp"
#include "commands.hpp"
#include "readings.hpp"

namespace ds402_master {

namespace {

using namespace std::chrono_literals;

int cmd_status(const Context& c) {
  Session s(c);
  listen_for(s, 250ms);
  const auto status =
      s.run<std::vector<master::NodeStatus>>([&](auto done) { s.master->status(done); });
  if (!status)
    return interrupted(c);
  json doc = json::array();
  master::Failure first;
  for (const auto& n : *status) {
    if (n.failure && !first)
      first = n.failure;
    json j{{"node", n.node}, {"axis", n.axis}, {"answered", n.answered}};
    if (n.answered) {
      j["statusword"] = fmt::format("0x{:04X}", n.statusword);
      j["state"] = n.state ? std::string(cia402::to_string(*n.state)) : "unknown";
      j["mode"] = n.mode_display;
      j["homed"] = n.homed;
      j["position_counts"] = n.position_counts;
      j["position_deg"] = n.position_deg;
      j["error_code"] = fmt::format("0x{:04X}", n.error_code);
      j["error"] = n.error_text;
    }
    j["nmt"] = n.nmt_state ? json(std::string(canopen::to_string(*n.nmt_state))) : json(nullptr);
    if (n.failure)
      j["failure"] = failure_json(n.failure);
    doc.push_back(j);
    if (!c.json) {
      if (!n.answered) {
        put(fmt::format("{:6} node {:3}  no answer: {}", n.axis, n.node, n.failure.text()));
        continue;
      }
      put(fmt::format(
          "{:6} node {:3}  {:22}  sw 0x{:04X}  mode {:2}  {}  {:>11} counts  {:>10.4f} deg  NMT {} "
          " "
          "error {}",
          n.axis, n.node, n.state ? cia402::to_string(*n.state) : "unknown", n.statusword,
          n.mode_display, n.homed ? "homed    " : "not homed", n.position_counts, n.position_deg,
          n.nmt_state ? canopen::to_string(*n.nmt_state) : "no heartbeat", n.error_text));
    }
  }
  const int code = exit_code_of(first.kind, false);
  if (c.json)
    put_document(c, json{{"ok", !first}, {"axes", doc}}, code, first.text());
  if (first) {
    print_error(first.text());
    return code;
  }
  return kExitOk;
}

}  // namespace

void add_status(CLI::App& app, std::vector<Command>& out) {
  auto* status =
      app.add_subcommand("status", "CiA 402 state, mode, position and error code of every axis");
  out.push_back({status, [](const Context& c) { return cmd_status(c); }});
}

}  // namespace ds402_master
