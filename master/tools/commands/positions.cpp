// ds402-master positions: the axis positions (0x6064) and statuswords from the
// drives' TPDOs, without SDO or NMT.

#include <fmt/format.h>

#include "cli/cli11.hpp"
#include "commands.hpp"
#include "readings.hpp"

namespace ds402_master {

namespace {

int cmd_positions(const Context& c) {
  Session s(c);
  master::Failure failure;
  const auto readings = read_positions(s, c, failure);
  if (g_interrupted.load())
    return interrupted(c);
  json axes = json::array();
  for (const auto& r : readings) {
    const bool have = r.image != nullptr && r.image->has_position();
    const bool homed = have && r.image->has_mode() &&
                       master::statusword_homed(r.image->statusword, r.image->mode_display);
    json j{{"axis", r.axis->name}, {"node", r.axis->node}};
    if (have) {
      j["position_counts"] = r.image->position_actual;
      j["position_deg"] = r.axis->degrees_of(r.image->position_actual);
      j["homed"] = homed;
      j["statusword"] = fmt::format("0x{:04X}", r.image->statusword);
    } else {
      j["position_counts"] = nullptr;
    }
    axes.push_back(j);
    if (!c.json) {
      if (have) {
        put(fmt::format("{:6} node {:3}  {:>11} counts  {:>10.4f} deg  {}", r.axis->name,
                        r.axis->node, r.image->position_actual,
                        r.axis->degrees_of(r.image->position_actual),
                        homed ? "homed" : "NOT HOMED"));
      } else {
        put(fmt::format("{:6} node {:3}  no TPDO", r.axis->name, r.axis->node));
      }
    }
  }
  const int code = exit_code_of(failure.kind, false);
  if (c.json)
    put_document(c, json{{"ok", !failure}, {"axes", axes}, {"failure", failure_json(failure)}}, code,
                 failure.text());
  if (failure) {
    print_error(failure.text());
    return code;
  }
  return kExitOk;
}

}  // namespace

void add_positions(CLI::App& app, std::vector<Command>& out) {
  auto* positions =
      app.add_subcommand("positions", "axis positions from the TPDOs (no SDO, no NMT)");
  out.push_back({positions, [](const Context& c) { return cmd_positions(c); }});
}

}  // namespace ds402_master
