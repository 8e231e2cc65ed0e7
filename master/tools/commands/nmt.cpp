// ds402-master nmt: one NMT node-control command (CiA 301 §7.2.8.3.1) to a node or all.

#include <fmt/format.h>

#include <chrono>
#include <map>
#include <memory>

#include "arguments.hpp"
#include "cli/cli11.hpp"
#include "commands.hpp"

namespace ds402_master {

namespace {

using namespace std::chrono_literals;

struct NmtArgs {
  std::string command;
  std::string target;
};

int cmd_nmt(const Context& c, const NmtArgs& a) {
  static const std::map<std::string, canopen::NmtCommand> kCommands = {
      {"start", canopen::NmtCommand::Start},
      {"stop", canopen::NmtCommand::Stop},
      {"preop", canopen::NmtCommand::EnterPreOperational},
      {"reset", canopen::NmtCommand::ResetNode},
      {"reset-comm", canopen::NmtCommand::ResetCommunication}};
  const auto it = kCommands.find(a.command);
  if (it == kCommands.end()) {
    print_error(fmt::format("nmt {}: unknown command; use start, stop, preop, reset or reset-comm",
                            a.command));
    return kExitBadArguments;
  }
  std::uint8_t node = canopen::kNmtAllNodes;
  if (a.target != "all") {
    const auto n = parse_node(c.robot, a.target);
    if (!n) {
      print_error(
          fmt::format("\"{}\" is not a node-ID 1..127, an axis name or \"all\"", a.target));
      return kExitBadArguments;
    }
    node = *n;
  }
  Session s(c);
  s.master->nmt(it->second, node);
  s.run_for(20ms);  // let the frame leave before the bus closes
  const std::string who = node == 0 ? "all nodes" : fmt::format("node {}", node);
  if (c.json)
    put_document(c, json{{"ok", true}, {"command", a.command}, {"node", node}});
  else
    put(fmt::format("NMT {} sent to {}", canopen::to_string(it->second), who));
  return kExitOk;
}

}  // namespace

void add_nmt(CLI::App& app, std::vector<Command>& out) {
  auto* nmt = app.add_subcommand("nmt", "send an NMT command");
  auto a = std::make_shared<NmtArgs>();
  nmt->add_option("command", a->command, "start, stop, preop, reset, reset-comm")->required();
  nmt->add_option("node", a->target, "node-ID, axis name or all")->required();
  out.push_back({nmt, [a](const Context& c) { return cmd_nmt(c, *a); }});
}

}  // namespace ds402_master
