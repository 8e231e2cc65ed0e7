// ds402-master lss scan: gives node-IDs to the devices on the bus that have
// none (CiA 305 Layer Setting Services), each the node-ID of the axis whose
// LSS address it has (master/lss_configure.hpp: fastscan, configure node-ID,
// switch state global; the device then boots with its node-ID).

#include <fmt/format.h>

#include <chrono>
#include <memory>
#include <stdexcept>

#include "cli/cli11.hpp"
#include "commands.hpp"
#include "master/lss_configure.hpp"

namespace ds402_master {

namespace {

struct LssArgs {
  int timeout_ms = 25;
};

json address_json(const canopen::LssAddress& a) {
  return json{{"vendor_id", a.vendor_id},
              {"product_code", a.product_code},
              {"revision_number", a.revision_number},
              {"serial_number", a.serial_number}};
}

int cmd_lss_scan(const Context& c, const LssArgs& a) {
  if (a.timeout_ms < 1 || a.timeout_ms > 1000) {
    print_error(fmt::format("--timeout-ms {}: give 1..1000 ms", a.timeout_ms));
    return kExitBadArguments;
  }
  master::LssConfigureRequest request;
  request.step_timeout = std::chrono::milliseconds(a.timeout_ms);
  // Judged before the bus is opened: a configuration that cannot match is not a bus matter.
  try {
    request.axes = master::axis_lss_addresses(c.robot);
  } catch (const std::invalid_argument& e) {
    print_error(e.what());
    return kExitBadArguments;
  }
  if (request.axes.empty()) {
    print_error(fmt::format("no axis of {} has a serial_number: LSS finds devices by their 0x1018 identity; give "
                            "each axis the serial number of its drive",
                            c.robot.source));
    return kExitBadArguments;
  }
  Session s(c);
  // The request's axes point into the master's own copy of the configuration.
  request.axes = master::axis_lss_addresses(s.master->robot());
  const auto r = s.run<master::LssConfigureReport>(
      [&](auto done) { master::lss_configure(*s.master, std::move(request), done); });
  if (!r)
    return interrupted(c);
  json list = json::array();
  for (const auto& k : r->configured) {
    list.push_back(json{{"axis", k.axis}, {"node", k.node}, {"address", address_json(k.address)}});
    if (!c.json)
      put(fmt::format("{:6} node {:3}  {}", k.axis, k.node, master::to_string(k.address)));
  }
  const double seconds = std::chrono::duration<double>(r->duration).count();
  if (!c.json) {
    put(fmt::format("{} device(s) given a node-ID in {:.1f} s{}", r->configured.size(), seconds,
                    r->failure ? "" : "; no device without one answers the fastscan now"));
  }
  if (r->failure)
    return report_failure(c, r->failure, false,
                          json{{"configured", list},
                               {"unknown", r->unknown ? address_json(*r->unknown) : json(nullptr)},
                               {"seconds", seconds}});
  if (c.json)
    put_document(c, json{{"ok", true}, {"configured", list}, {"seconds", seconds}});
  return kExitOk;
}

}  // namespace

void add_lss(CLI::App& app, std::vector<Command>& out) {
  auto* lss = app.add_subcommand("lss", "Layer Setting Services (CiA 305): node-IDs for devices that have none");
  lss->require_subcommand(1);
  auto a = std::make_shared<LssArgs>();
  auto* scan = lss->add_subcommand(
      "scan", "find every device without a node-ID (fastscan) and give it the node-ID of the axis whose LSS "
              "address (serial_number; vendor_id, product_code, revision_number where given) it has");
  scan->add_option("--timeout-ms", a->timeout_ms,
                   "how long each fastscan step waits for answers (133 steps per device)")
      ->capture_default_str();
  out.push_back({scan, [a](const Context& c) { return cmd_lss_scan(c, *a); }});
}

}  // namespace ds402_master
