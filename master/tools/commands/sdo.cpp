// ds402-master sdo read / write: one SDO upload or download (CiA 301 §7.2.4.3)
// of an object of a node. The value's type is --type, else the object's type
// in the drive's EDS (--eds, else the installed ds402-drive.eds that
// ds402-drive-emulator --write-eds wrote at build time), else guessed from
// the size (sdo_value.hpp).

#include <fmt/format.h>

#include <memory>

#include "arguments.hpp"
#include "canopen/eds.hpp"
#include "config/data_files.hpp"
#include "cli/cli11.hpp"
#include "commands.hpp"
#include "sdo_value.hpp"

namespace ds402_master {

namespace {

struct SdoArgs {
  std::string node;
  std::string address;
  std::string value;
  std::string type;
  std::string eds;
};

/// The type of `a` in the EDS (`given`, else the installed drive EDS); nullopt
/// when no EDS lists it. A given EDS that cannot be read is an error.
std::optional<canopen::DataType> type_from_eds(const Context& c, const std::string& given,
                                               std::uint8_t node, ObjectAddress a,
                                               std::string& error) {
  std::string path = given;
  if (path.empty()) {
    const auto file = config::data_file("ds402-drive.eds");
    if (!file)
      return std::nullopt;
    path = file->string();
  }
  try {
    const canopen::Eds eds = canopen::read_eds_file(path, node);
    for (const auto& object : eds.objects) {
      if (object.index != a.index)
        continue;
      for (const auto& entry : object.entries) {
        if (entry.sub_index == a.sub)
          return entry.spec.type;
      }
    }
  } catch (const canopen::EdsError& e) {
    if (!given.empty())
      error = fmt::format("--eds {}: {}; give a readable EDS", given, e.what());
    else
      c.logger->warn("the drive EDS {} is unusable ({}); the value's type is guessed from its "
                     "size",
                     path, e.what());
  }
  return std::nullopt;
}

int cmd_sdo(const Context& c, bool write, const SdoArgs& a) {
  const auto node = parse_node(c.robot, a.node);
  if (!node) {
    print_error(fmt::format("\"{}\" is not a node-ID 1..127 or an axis name", a.node));
    return kExitBadArguments;
  }
  const auto address = parse_address(a.address);
  if (!address) {
    print_error(
        fmt::format("\"{}\" is not an object address; write INDEX[:SUB], the index in hex "
                    "(6041, 0x6041), the sub-index decimal (6099:1)",
                    a.address));
    return kExitBadArguments;
  }
  std::optional<canopen::DataType> type;
  if (!a.type.empty()) {
    type = parse_type_name(a.type);
    if (!type) {
      print_error(fmt::format("--type {}: unknown; use one of {}", a.type, type_names()));
      return kExitBadArguments;
    }
  }
  if (!type) {
    std::string error;
    type = type_from_eds(c, a.eds, *node, *address, error);
    if (!error.empty()) {
      print_error(error);
      return kExitBadArguments;
    }
  }
  Session s(c);
  const std::string where =
      fmt::format("node {} 0x{:04X}:{:02X}", *node, address->index, address->sub);
  const auto fail = [&](const canopen::SdoResult& r) {
    const std::string hint =
        r.timed_out()
            ? fmt::format("check that node {} is powered and on the bus {}", *node, c.bus_uri)
        : canopen::to_sdo_abort(r.error) == canopen::SdoAbort::LengthMismatch ||
                canopen::to_sdo_abort(r.error) == canopen::SdoAbort::LengthTooHigh ||
                canopen::to_sdo_abort(r.error) == canopen::SdoAbort::LengthTooLow
            ? "give the object's type with --type"
            : "check the index, sub-index and value against the drive's object dictionary";
    master::Failure f{
        r.timed_out() ? master::FailureKind::MissingNode : master::FailureKind::SdoFailed, *node,
        fmt::format("{}: {}", where, r.error.message()), hint};
    return report_failure(c, f, false);
  };
  struct Copy {
    canopen::SdoResult result;
    std::vector<std::uint8_t> data;
  };
  const auto transfer = [&](auto start) -> std::optional<Copy> {
    return s.run<Copy>([&](auto done) {
      start([done](const canopen::SdoResult& r) {
        Copy copy{r, {r.data.begin(), r.data.end()}};
        copy.result.data = {};
        done(copy);
      });
    });
  };
  if (!write) {
    const auto r =
        transfer([&](auto cb) { s.master->sdo_read(*node, address->index, address->sub, cb); });
    if (!r)
      return interrupted(c);
    if (!r->result)
      return fail(r->result);
    const DecodedValue v = decode_value(r->data, type);
    const std::string type_name = type ? std::string(canopen::data_type_name(*type)) : "";
    if (c.json) {
      put_document(c, json{{"ok", true},
                           {"node", *node},
                           {"index", fmt::format("0x{:04X}", address->index)},
                           {"sub", address->sub},
                           {"type", type ? json(type_name) : json(nullptr)},
                           {"value", v.value},
                           {"bytes", hex_bytes(r->data)}});
    } else {
      put(fmt::format("{} = {}{}", where, v.text, type ? fmt::format("  [{}]", type_name) : ""));
    }
    return kExitOk;
  }
  // Without a type (--type, the EDS), the object's own size (read first) decides the encoding.
  std::size_t size = 4;
  if (!type) {
    const auto r =
        transfer([&](auto cb) { s.master->sdo_read(*node, address->index, address->sub, cb); });
    if (!r)
      return interrupted(c);
    if (r->result && !r->data.empty() && r->data.size() <= 8)
      size = r->data.size();
  }
  std::string error;
  const auto bytes = encode_value(a.value, type, size, error);
  if (!bytes) {
    print_error(fmt::format("{}: {}", where, error));
    return kExitBadArguments;
  }
  const auto w = transfer(
      [&](auto cb) { s.master->sdo_write(*node, address->index, address->sub, *bytes, cb); });
  if (!w)
    return interrupted(c);
  if (!w->result)
    return fail(w->result);
  if (c.json) {
    put_document(c, json{{"ok", true},
             {"node", *node},
             {"index", fmt::format("0x{:04X}", address->index)},
             {"sub", address->sub},
             {"bytes", hex_bytes(*bytes)}});
  } else {
    put(fmt::format("{} written: {}", where, hex_bytes(*bytes)));
  }
  return kExitOk;
}

}  // namespace

void add_sdo(CLI::App& app, std::vector<Command>& out) {
  auto* sdo = app.add_subcommand("sdo", "read or write an object of a node");
  sdo->require_subcommand(1);
  auto a = std::make_shared<SdoArgs>();
  auto* read = sdo->add_subcommand("read", "SDO upload");
  read->add_option("node", a->node, "node-ID or axis name")->required();
  read->add_option("index", a->address, "INDEX[:SUB], index hex, sub-index decimal (6099:1)")
      ->required();
  read->add_option("--type", a->type,
                   "the value's type (default: the object's type in the EDS, else by its size)")
      ->type_name("{" + type_names() + "}");
  read->add_option("--eds", a->eds,
                   "the device's EDS, for the objects' types (default: the installed "
                   "ds402-drive.eds)");
  auto* write = sdo->add_subcommand("write", "SDO download");
  write->add_option("node", a->node, "node-ID or axis name")->required();
  write->add_option("index", a->address, "INDEX[:SUB]")->required();
  write
      ->add_option("value", a->value,
                   "the value (decimal, 0x hex, text for str, hex bytes for bytes)")
      ->required();
  write->add_option("--type", a->type,
                    "the value's type (default: the object's type in the EDS, else its size, "
                    "read first)")
      ->type_name("{" + type_names() + "}");
  write->add_option("--eds", a->eds,
                    "the device's EDS, for the objects' types (default: the installed "
                    "ds402-drive.eds)");
  out.push_back({read, [a](const Context& c) { return cmd_sdo(c, false, *a); }});
  out.push_back({write, [a](const Context& c) { return cmd_sdo(c, true, *a); }});
}

}  // namespace ds402_master
