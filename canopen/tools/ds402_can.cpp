// ds402-can: look at and talk to a CAN bus on any transport (SocketCAN, ipc:),
// in can-utils' formats.
//
//   ds402-can dump URI [-L] [-t a|d|z] [--decode] [--pcap FILE] [-n COUNT] [--timeout SEC]
//   ds402-can send URI ID#DATA [ID#DATA ...]
//   ds402-can hub  ipc:NAME
//
// Exit codes: 0 done, 1 a file could not be written, 2 bad arguments, 3 bus error.

#include <poll.h>
#include <signal.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <optional>
#include <string>
#include <system_error>
#include <vector>

// GCC 12 reports a false -Wnull-dereference inside CLI11's own string helpers
// (CLI::detail::split, inlined into this file); the pragma covers that header only.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wnull-dereference"
#include <CLI/CLI.hpp>
#pragma GCC diagnostic pop
#include <fmt/format.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "canopen/bus_uri.hpp"
#include "canopen/candump_format.hpp"
#include "canopen/canopen_decode.hpp"
#include "canopen/cansend_syntax.hpp"
#include "canopen/ipc_hub.hpp"
#include "canopen/pcap_writer.hpp"
#include "canopen/realtime_executor.hpp"

namespace {

using namespace canopen;

enum Exit : int { kOk = 0, kFileError = 1, kBadArguments = 2, kBusError = 3 };

// What a signal handler may touch: both stop() calls are async-signal-safe.
std::atomic<RealTimeExecutor*> g_executor{nullptr};
std::atomic<IpcHub*> g_hub{nullptr};

extern "C" void on_signal(int) {
  if (auto* ex = g_executor.load())
    ex->stop();
  if (auto* hub = g_hub.load())
    hub->stop();
}

void install_signal_handlers() {
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
}

void error(const std::string& message) {
  std::fprintf(stderr, "ds402-can: %s\n", message.c_str());
}

void put_line(const std::string& line) {
  std::fwrite(line.data(), 1, line.size(), stdout);
  std::fputc('\n', stdout);
  std::fflush(stdout);  // as candump: a reader of the pipe sees each frame at once
}

struct DumpOptions {
  std::string uri;
  bool log_format = false;
  std::string timestamp;
  bool decode = false;
  bool error_frames = false;
  std::string pcap;
  std::uint64_t count = 0;
  double timeout_s = 0;
};

struct SendOptions {
  std::string uri;
  std::vector<std::string> frames;
};

// Parses and opens a bus; prints the reason and gives the exit code on failure.
std::unique_ptr<Bus> open_or_report(const std::string& text, int& exit_code) {
  BusUri uri;
  try {
    uri = BusUri::parse(text);
    return open_bus(uri);
  } catch (const std::invalid_argument& e) {
    error(e.what());
    exit_code = kBadArguments;
  } catch (const std::system_error& e) {
    error(fmt::format("cannot open {}: {}", text, e.what()));
    exit_code = kBusError;
  }
  return nullptr;
}

int run_dump(const DumpOptions& o) {
  std::optional<CandumpTimestamp> timestamp = CandumpTimestamp::None;
  if (!o.timestamp.empty())
    timestamp = parse_candump_timestamp(o.timestamp);
  if (!timestamp) {
    error(fmt::format("unknown timestamp mode '{}': use -t a (absolute), d (delta) or z (zero)",
                      o.timestamp));
    return kBadArguments;
  }
  if (o.log_format && (o.decode || *timestamp != CandumpTimestamp::None)) {
    error(
        "-L writes candump's log format, which has its own timestamps and no room for words; "
        "drop --decode / -t, or drop -L");
    return kBadArguments;
  }
  if (o.timeout_s < 0 || !std::isfinite(o.timeout_s)) {
    error(fmt::format("--timeout {} must be a positive number of seconds", o.timeout_s));
    return kBadArguments;
  }

  int code = kOk;
  auto bus = open_or_report(o.uri, code);
  if (!bus)
    return code;
  if (o.error_frames)
    (void)bus->set_error_frames(true);

  std::unique_ptr<PcapWriter> pcap;
  if (!o.pcap.empty()) {
    try {
      pcap = std::make_unique<PcapWriter>(o.pcap);
    } catch (const std::system_error& e) {
      error(e.what());
      return kFileError;
    }
  }

  const std::string interface = bus->interface_name();
  CandumpFormatter columns(*timestamp);
  CanopenDecoder decoder;
  RealTimeExecutor executor;
  std::uint64_t received = 0;
  TimerId idle_timer = 0;
  int result = kOk;
  const auto idle =
      std::chrono::duration_cast<Duration>(std::chrono::duration<double>(o.timeout_s));

  // candump -T: end after this long without a frame.
  std::function<void()> arm_idle = [&] {
    if (o.timeout_s <= 0)
      return;
    if (idle_timer != 0)
      executor.cancel(idle_timer);
    idle_timer = executor.schedule_after(idle, [&] {
      idle_timer = 0;
      executor.stop();
    });
  };

  // The bus going away (the ipc: hub, a removed SocketCAN interface) ends the
  // dump with a bus error rather than silence.
  std::function<void()> check_hub = [&] {
    if (bus->link_state() == LinkState::Disconnected) {
      const bool ipc = BusUri::parse(o.uri).kind == BusUri::Kind::Ipc;
      error(fmt::format("{}: {} ({})", o.uri, bus->error().message(),
                        ipc ? fmt::format("the hub went away; start it again with `ds402-can hub {}`", o.uri)
                            : std::string("the interface was removed; create it again and restart the dump")));
      result = kBusError;
      executor.stop();
      return;
    }
    executor.schedule_after(std::chrono::milliseconds(200), check_hub);
  };

  executor.watch(*bus, [&](const RxFrame& rx) {
    if (o.count != 0 && received >= o.count)
      return;
    ++received;
    if (o.log_format) {
      put_line(format_candump_log(rx, interface));
    } else {
      std::string line = columns.line(rx, interface);
      if (o.decode) {
        const std::string words = decoder.describe(rx.frame);
        if (!words.empty()) {
          // Words start in one column behind the widest classic frame (8 bytes).
          const bool indent = columns.indents_standard_ids();
          const std::size_t frame_start =
              line.size() - format_candump_frame(rx.frame, indent).size();
          const std::size_t column = frame_start + (indent ? 5 : 0) + 10 + 3 * kClassicMaxLength;
          if (line.size() < column)
            line.resize(column, ' ');
          line += "   " + words;
        }
      }
      put_line(line);
    }
    if (pcap) {
      try {
        pcap->write(rx);
      } catch (const std::system_error& e) {
        error(e.what());
        result = kFileError;
        executor.stop();
      }
    }
    if (o.count != 0 && received >= o.count)
      executor.stop();
    arm_idle();
  });

  g_executor = &executor;
  install_signal_handlers();
  std::fprintf(stderr, "ds402-can: dumping %s (interface %s)\n", o.uri.c_str(), interface.c_str());
  std::fflush(stderr);
  arm_idle();
  check_hub();
  try {
    executor.run();
  } catch (const std::exception& e) {
    error(fmt::format("dump of {} failed: {}", o.uri, e.what()));
    result = kBusError;
  }
  g_executor = nullptr;
  executor.unwatch(*bus);
  if (pcap) {
    try {
      pcap->close();
    } catch (const std::system_error& e) {
      error(e.what());
      result = kFileError;
    }
  }
  std::fflush(stdout);
  return result;
}

// Waits until the bus's socket can take another packet (the hub is behind), at most `limit`.
bool wait_writable(const Bus& bus, std::chrono::milliseconds limit) {
  if (bus.fd() < 0)
    return false;
  pollfd p{bus.fd(), POLLOUT, 0};
  return ::poll(&p, 1, static_cast<int>(limit.count())) == 1 && (p.revents & POLLOUT) != 0;
}

int run_send(const SendOptions& o) {
  std::vector<Frame> frames;
  for (const auto& text : o.frames) {
    try {
      frames.push_back(parse_cansend(text));
    } catch (const std::invalid_argument& e) {
      error(e.what());
      return kBadArguments;  // nothing sent: a typo in the third frame stops all three
    }
  }
  int code = kOk;
  auto bus = open_or_report(o.uri, code);
  if (!bus)
    return code;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    std::error_code ec = bus->send(frames[i]);
    for (int retry = 0; ec == BusErrc::TxQueueFull && retry < 10; ++retry) {
      if (!wait_writable(*bus, std::chrono::milliseconds(100)))
        continue;
      ec = bus->send(frames[i]);
    }
    if (ec) {
      error(fmt::format(
          "cannot send {} on {}: {}{}", o.frames[i], o.uri, ec.message(),
          i > 0 ? fmt::format(" ({} frame{} before it were sent)", i, i == 1 ? "" : "s") : ""));
      return kBusError;
    }
  }
  return kOk;
}

int run_hub(const std::string& text) {
  BusUri uri;
  try {
    uri = BusUri::parse(text);
  } catch (const std::invalid_argument& e) {
    error(e.what());
    return kBadArguments;
  }
  if (uri.kind != BusUri::Kind::Ipc) {
    error(fmt::format("a hub serves an ipc: bus, not {} (e.g. ds402-can hub ipc:ds402)",
                      uri.to_string()));
    return kBadArguments;
  }
  auto logger = spdlog::stderr_color_mt("hub");
  try {
    IpcHub hub(IpcHub::Options{uri.ipc_path}, logger);
    g_hub = &hub;
    install_signal_handlers();
    std::printf("ds402-can hub: listening on %s (%s)\n", hub.socket_path().c_str(),
                uri.display().c_str());
    std::fflush(stdout);
    hub.run();
    g_hub = nullptr;
    const auto stats = hub.stats();
    logger->info("stopped after {} frames from {} connections, {} dropped", stats.frames,
                 stats.connects, stats.dropped);
  } catch (const std::system_error& e) {
    g_hub = nullptr;
    error(fmt::format("hub on {}: {}", uri.display(), e.what()));
    return kBusError;
  }
  return kOk;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Dump, send and serve CAN traffic in can-utils' formats, on SocketCAN or ipc:."};
  app.require_subcommand(1);
  app.footer(std::string(bus_uri_forms()));

  DumpOptions dump_options;
  auto* dump = app.add_subcommand("dump", "Print every frame on the bus, as candump does.");
  dump->add_option("uri", dump_options.uri, "the bus (vcan0, ipc:NAME, ...)")->required();
  dump->add_flag("-L,--log", dump_options.log_format,
                 "candump's log format '(time) iface 123#DEADBEEF', as canplayer / log2asc read");
  dump->add_option("-t,--timestamp", dump_options.timestamp,
                   "timestamps: a absolute, d delta, z since the first frame");
  dump->add_flag("--decode", dump_options.decode, "add what each frame means in CANopen");
  dump->add_flag("-e,--error-frames", dump_options.error_frames, "also show CAN error frames");
  dump->add_option("--pcap", dump_options.pcap, "also write a pcap file for Wireshark");
  dump->add_option("-n,--count", dump_options.count, "end after COUNT frames");
  dump->add_option("--timeout", dump_options.timeout_s,
                   "end after SEC seconds without a frame (as candump -T)");

  SendOptions send_options;
  auto* send = app.add_subcommand("send", "Send frames in cansend's syntax, in order.");
  send->add_option("uri", send_options.uri, "the bus (vcan0, ipc:NAME, ...)")->required();
  send->add_option("frames", send_options.frames, "ID#DATA ... (see below)")->required();
  send->footer(std::string(cansend_syntax_help()));

  std::string hub_uri;
  auto* hub = app.add_subcommand("hub", "Serve an ipc: bus until SIGINT / SIGTERM.");
  hub->add_option("uri", hub_uri, "ipc:NAME or ipc:/absolute/path.sock")->required();

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? kOk : kBadArguments;
  }

  try {
    if (dump->parsed())
      return run_dump(dump_options);
    if (send->parsed())
      return run_send(send_options);
    if (hub->parsed())
      return run_hub(hub_uri);
  } catch (const std::exception& e) {
    // Anything not foreseen above still ends with a message, never an abort.
    error(e.what());
    return kBusError;
  }
  return kBadArguments;
}
