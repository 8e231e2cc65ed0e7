// ds402-master scan: which nodes answer an SDO read of 0x1000 (CiA 301 §7.5.2.1
// device type), with their 0x1018 identity and 0x1008 device name.

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <chrono>
#include <memory>

#include "arguments.hpp"
#include "cia402/objects.hpp"
#include "cli/cli11.hpp"
#include "commands.hpp"

namespace ds402_master {

namespace {

std::string identity_text(const canopen::od::Identity& id) {
  return fmt::format("vendor 0x{:08X} product 0x{:08X} revision 0x{:08X} serial 0x{:08X}",
                     id.vendor_id, id.product_code, id.revision_number, id.serial_number);
}

struct ScanArgs {
  std::string nodes;
  int timeout_ms = 100;
};

int cmd_scan(const Context& c, const ScanArgs& a) {
  std::vector<std::uint8_t> nodes;
  if (!a.nodes.empty()) {
    const auto set = parse_node_set(a.nodes);
    if (!set) {
      print_error(
          fmt::format("--nodes \"{}\": write node-IDs 1..127 as \"1-5\" or \"1,3,7\"", a.nodes));
      return kExitBadArguments;
    }
    nodes = *set;
  }
  Session s(c);
  const auto found = s.run<std::vector<master::ScanEntry>>([&](auto done) {
    s.master->scan(nodes, std::chrono::milliseconds(a.timeout_ms), done);
  });
  if (!found)
    return interrupted(c);
  json doc = json::array();
  for (const auto& e : *found) {
    const auto* axis = c.robot.axis_by_node(e.node);
    json j{{"node", e.node},
           {"axis", axis != nullptr ? json(axis->name) : json(nullptr)},
           {"device_type", fmt::format("0x{:08X}", e.device_type)},
           {"device_name", e.device_name}};
    j["duplicate"] = e.duplicate.empty() ? json(nullptr) : json(e.duplicate);
    if (e.identity) {
      j["identity"] = {{"vendor_id", e.identity->vendor_id},
                       {"product_code", e.identity->product_code},
                       {"revision_number", e.identity->revision_number},
                       {"serial_number", e.identity->serial_number}};
    }
    doc.push_back(j);
    if (!c.json) {
      put(fmt::format(
          "node {:3}  {:6}  device type 0x{:08X}{}  {}  \"{}\"", e.node,
          axis != nullptr ? axis->name : "-", e.device_type,
          e.device_type == cia402::od::kDeviceTypeServoDrive ? " (CiA 402 servo drive)" : "",
          e.identity ? identity_text(*e.identity) : "identity unreadable", e.device_name));
      if (!e.duplicate.empty())
        put(fmt::format("node {}: two devices answer ({})", e.node, e.duplicate));
    }
  }
  const auto duplicates = std::count_if(found->begin(), found->end(),
                                        [](const auto& e) { return !e.duplicate.empty(); });
  std::vector<std::string> missing;
  for (const auto& axis : c.robot.axes) {
    if (std::none_of(found->begin(), found->end(),
                     [&](const auto& e) { return e.node == axis.node; })) {
      missing.push_back(fmt::format("node {} ({})", axis.node, axis.name));
    }
  }
  const std::string silent =
      missing.empty() ? std::string()
                      : fmt::format("configured but silent: {}; check their power, node-IDs and "
                                    "the bus {}",
                                    fmt::join(missing, ", "), c.bus_uri);
  const std::string doubled =
      duplicates == 0 ? std::string()
                      : fmt::format("{} node-ID(s) answered by two devices; give each device its "
                                    "own node-ID (the drive's setting, or LSS)",
                                    duplicates);
  const int code = duplicates > 0 ? kExitDeviceError : missing.empty() ? kExitOk : kExitMissingNode;
  if (c.json)
    put_document(c, json{{"ok", code == kExitOk}, {"nodes", doc}}, code,
                 duplicates > 0 ? doubled : silent);
  else
    put(fmt::format("{} node(s) answered", found->size()));
  if (duplicates > 0) {
    print_error(doubled);
    return code;
  }
  if (!missing.empty()) {
    print_error(silent);
    return code;
  }
  return kExitOk;
}

}  // namespace

void add_scan(CLI::App& app, std::vector<Command>& out) {
  auto* scan = app.add_subcommand("scan", "list the nodes that answer an SDO read of 0x1000");
  auto args = std::make_shared<ScanArgs>();
  scan->add_option("--nodes", args->nodes, "node-IDs to ask, e.g. 1-5 or 1,3,7 (default 1-127)");
  scan->add_option("--timeout", args->timeout_ms, "SDO time-out per node, ms")
      ->check(CLI::Range(1, 10000));
  out.push_back({scan, [args](const Context& c) { return cmd_scan(c, *args); }});
}

}  // namespace ds402_master
