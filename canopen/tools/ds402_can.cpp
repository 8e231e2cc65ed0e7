// ds402-can: look at and talk to a CAN bus on any transport (SocketCAN, ipc:),
// in can-utils' formats.
//
//   ds402-can dump URI[,FILTER...] [-L] [-t a|d|z] [--decode] [--pcap FILE|-] [-l] [-f FILE]
//                  [-n COUNT] [-T MSECS | --timeout SEC]
//   ds402-can send URI ID#DATA [ID#DATA ...]
//   ds402-can play FILE URI [-l N|i] [-t] [-g MSECS] [-v]
//   ds402-can hub  ipc:NAME [--max-clients N]
//   ds402-can socketcand URI [--listen 127.0.0.1:29536]
//
// Exit codes: 0 done, 1 a file could not be written (-l / -f, --pcap -), 2 bad
// arguments (a --pcap path that cannot be created included), 3 bus error.

#include <poll.h>
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <iostream>
#include <memory>
#include <sstream>
#include <optional>
#include <string>
#include <system_error>
#include <vector>

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include "canopen/bus_uri.hpp"
#include "cli/cli11.hpp"
#include "cli/conventions.hpp"
#include "canopen/candump_format.hpp"
#include "canopen/canopen_decode.hpp"
#include "canopen/cansend_syntax.hpp"
#include "canopen/ipc_hub.hpp"
#include "canopen/pcap_writer.hpp"
#include "canopen/realtime_executor.hpp"
#include "can_player.hpp"
#include "candump_filter.hpp"
#include "socketcand_bridge.hpp"
#include "socketcand_protocol.hpp"

namespace {

using namespace canopen;

enum Exit : int { kOk = 0, kFileError = 1, kBadArguments = 2, kBusError = 3 };

// What a signal handler may touch: both stop() calls are async-signal-safe.
std::atomic<RealTimeExecutor*> g_executor{nullptr};
std::atomic<IpcHub*> g_hub{nullptr};
std::atomic<socketcand::SocketcandBridge*> g_bridge{nullptr};

ds402::cli::Common g_common{"ds402-can"};  // --log-level, set once by main

extern "C" void on_signal(int) {
  if (auto* ex = g_executor.load())
    ex->stop();
  if (auto* hub = g_hub.load())
    hub->stop();
  if (auto* bridge = g_bridge.load())
    bridge->stop();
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
  bool log_file = false;     // -l: candump-YYYY-MM-DD_HHMMSS.log
  std::string log_file_name; // -f FILE
  std::uint64_t count = 0;
  double timeout_s = 0;
  std::optional<std::uint64_t> timeout_ms;  // -T, candump's
};

struct PlayOptions {
  std::string file;
  std::string uri;
  std::string loops = "1";
  bool ignore_timestamps = false;
  double gap_ms = 1.0;
  bool verbose = false;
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

// candump -l's file name: candump-YYYY-MM-DD_HHMMSS.log, local time, in the working folder.
std::string candump_log_file_name() {
  const std::time_t now = std::time(nullptr);
  std::tm local{};
  localtime_r(&now, &local);
  char name[64];
  std::strftime(name, sizeof name, "candump-%Y-%m-%d_%H%M%S.log", &local);
  return name;
}

// `--pcap -`: the capture on stdout, flushed per packet, for `| wireshark -k -i -`.
// Returns false when the reader went away (EPIPE), which ends the dump normally.
bool put_pcap_stdout(const std::uint8_t* bytes, std::size_t size) {
  if (std::fwrite(bytes, 1, size, stdout) != size || std::fflush(stdout) != 0) {
    if (errno == EPIPE)
      return false;
    throw std::system_error(errno, std::generic_category(), "cannot write the pcap to stdout");
  }
  return true;
}

int run_dump(const DumpOptions& given) {
  // URI[,FILTER...] as candump takes it; from here on o.uri is the bus alone.
  CandumpArgument argument;
  try {
    argument = parse_candump_argument(given.uri);
  } catch (const std::invalid_argument& e) {
    error(e.what());
    return kBadArguments;
  }
  DumpOptions o = given;
  o.uri = argument.uri;
  if (o.error_frames && !argument.error_mask)
    argument.error_mask = kExtendedIdMask;  // -e: every error class (CAN_ERR_MASK)
  if (o.timeout_ms) {
    if (o.timeout_s != 0) {
      error("-T MSECS and --timeout SEC say the same thing; give one");
      return kBadArguments;
    }
    o.timeout_s = static_cast<double>(*o.timeout_ms) / 1000.0;
  }
  const bool pcap_stdout = o.pcap == "-";
  if (pcap_stdout && (o.log_format || o.decode || !o.timestamp.empty())) {
    error("--pcap - writes the capture to stdout, which leaves no room for text; drop -L / "
          "--decode / -t, or write the pcap to a file");
    return kBadArguments;
  }
  if (!o.log_file_name.empty())
    o.log_file = true;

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
  if (argument.error_mask)
    (void)bus->set_error_frames(true);
  if (!argument.join && !argument.filters.empty())
    (void)bus->set_filters(argument.filters);  // joined filters are applied below, frame by frame

  std::unique_ptr<std::FILE, int (*)(std::FILE*)> log_file(nullptr, std::fclose);
  std::string log_file_name;
  if (o.log_file) {
    log_file_name = o.log_file_name.empty() ? candump_log_file_name() : o.log_file_name;
    log_file.reset(std::fopen(log_file_name.c_str(), "w"));
    if (!log_file) {
      error(fmt::format("cannot create the log file {}: {}", log_file_name, std::strerror(errno)));
      return kFileError;
    }
    std::fprintf(stderr, "ds402-can: Enabling Logfile '%s'\n", log_file_name.c_str());
  }
  if (pcap_stdout) {
    ::signal(SIGPIPE, SIG_IGN);  // a reader that goes away ends the dump (EPIPE), not the process
    const auto header = pcap_global_header();
    try {
      if (!put_pcap_stdout(header.data(), header.size()))
        return kOk;
    } catch (const std::system_error& e) {
      error(e.what());
      return kFileError;
    }
  }

  std::unique_ptr<PcapWriter> pcap;
  if (!o.pcap.empty() && !pcap_stdout) {
    try {
      pcap = std::make_unique<PcapWriter>(o.pcap);
    } catch (const std::system_error& e) {
      error(fmt::format("{}; give a writable path to --pcap", e.what()));
      return kBadArguments;  // a path the user gave: a bad argument (README's exit codes)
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
    if (!argument.passes(rx.frame))
      return;
    ++received;
    if (log_file) {
      // candump -l: the log format into the file; nothing on stdout (candump's -s 2).
      const std::string line = format_candump_log(rx, interface) + "\n";
      if (std::fputs(line.c_str(), log_file.get()) < 0 || std::fflush(log_file.get()) != 0) {
        error(fmt::format("cannot write the log file {}: {}", log_file_name, std::strerror(errno)));
        result = kFileError;
        executor.stop();
      }
    } else if (pcap_stdout) {
      const auto record = pcap_record(rx);
      try {
        if (!put_pcap_stdout(record.data(), record.size()))
          executor.stop();  // the reader went away: the end of the capture, not an error
      } catch (const std::system_error& e) {
        error(e.what());
        result = kFileError;
        executor.stop();
      }
    } else if (o.log_format) {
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

int run_hub(const std::string& text, std::size_t max_clients) {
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
  auto logger = ds402::cli::make_logger(g_common, "hub");
  try {
    IpcHub::Options options;
    options.socket_path = uri.ipc_path;
    options.max_clients = max_clients;
    options.access = uri.ipc_access;
    IpcHub hub(std::move(options), logger);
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
  } catch (const std::invalid_argument& e) {
    g_hub = nullptr;
    error(fmt::format("hub on {}: {}", uri.display(), e.what()));
    return kBadArguments;
  }
  return kOk;
}

// canplayer -l: a number of passes, or 'i' for passes until SIGINT.
std::optional<std::uint64_t> parse_loops(const std::string& text) {
  if (text == "i")
    return 0;  // 0: without end
  std::uint64_t n = 0;
  const auto [p, ec] = std::from_chars(text.data(), text.data() + text.size(), n);
  if (text.empty() || ec != std::errc{} || p != text.data() + text.size() || n == 0)
    return std::nullopt;
  return n;
}

int run_play(const PlayOptions& o) {
  const auto loops = parse_loops(o.loops);
  if (!loops) {
    error(fmt::format("-l '{}' is not a number of passes (1, 2, ...) or i (until SIGINT)", o.loops));
    return kBadArguments;
  }
  if (o.gap_ms < 0 || !std::isfinite(o.gap_ms)) {
    error(fmt::format("-g {} must be a positive number of milliseconds", o.gap_ms));
    return kBadArguments;
  }
  std::ostringstream all;
  if (o.file == "-") {
    all << std::cin.rdbuf();
  } else {
    std::ifstream in(o.file, std::ios::binary);
    if (!in) {
      error(fmt::format("cannot read the log {}: {}", o.file, std::strerror(errno)));
      return kFileError;
    }
    all << in.rdbuf();
  }
  const std::string text = all.str();
  PlayScript script;
  try {
    script = make_play_script(
        text, o.ignore_timestamps,
        std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::duration<double, std::milli>(o.gap_ms)));
  } catch (const std::invalid_argument& e) {
    error(fmt::format("{}: {} (nothing sent)", o.file, e.what()));
    return kBadArguments;
  }
  if (script.error_frames_skipped != 0) {
    std::fprintf(stderr, "ds402-can: %s: %llu error frames left out (no transport sends them)\n",
                 o.file.c_str(), static_cast<unsigned long long>(script.error_frames_skipped));
  }
  if (script.steps.empty())
    return kOk;

  int code = kOk;
  auto bus = open_or_report(o.uri, code);
  if (!bus)
    return code;
  const std::string interface = bus->interface_name();

  RealTimeExecutor executor;
  int result = kOk;
  std::size_t next = 0;
  std::uint64_t pass = 1;
  TimePoint pass_start = executor.now();
  std::function<void()> send_next = [&] {
    const PlayStep& step = script.steps[next];
    std::error_code ec = bus->send(step.frame);
    for (int retry = 0; ec == BusErrc::TxQueueFull && retry < 10; ++retry) {
      if (wait_writable(*bus, std::chrono::milliseconds(100)))
        ec = bus->send(step.frame);
    }
    if (ec) {
      error(fmt::format("cannot send {} on {}: {}", format_cansend(step.frame), o.uri, ec.message()));
      result = kBusError;
      executor.stop();
      return;
    }
    if (o.verbose)
      put_line(format_candump_log(RxFrame{step.frame, std::chrono::nanoseconds(0)}, interface));
    if (++next == script.steps.size()) {
      if (*loops != 0 && pass == *loops) {
        executor.stop();
        return;
      }
      ++pass;
      next = 0;
      pass_start = executor.now();  // canplayer: each pass starts its timing afresh
    }
    executor.schedule_at(pass_start + script.steps[next].at, send_next);
  };
  executor.schedule_at(pass_start + script.steps[0].at, send_next);
  g_executor = &executor;
  install_signal_handlers();
  try {
    executor.run();
  } catch (const std::exception& e) {
    error(fmt::format("play on {} failed: {}", o.uri, e.what()));
    result = kBusError;
  }
  g_executor = nullptr;
  return result;
}

int run_socketcand(const std::string& uri_text, const std::string& listen_text) {
  socketcand::ListenAddress listen;
  try {
    listen = socketcand::ListenAddress::parse(listen_text);
  } catch (const std::invalid_argument& e) {
    error(e.what());
    return kBadArguments;
  }
  int code = kOk;
  auto bus = open_or_report(uri_text, code);
  if (!bus)
    return code;
  auto logger = ds402::cli::make_logger(g_common, "socketcand");
  const std::string name = bus->interface_name();
  try {
    socketcand::SocketcandBridge bridge(*bus, name, listen, logger);
    if (!listen.loopback()) {
      logger->warn("listening on {}: anyone who reaches that address can read and send on {} "
                   "(socketcand has no authentication)", listen.host, uri_text);
    }
    g_bridge = &bridge;
    install_signal_handlers();
    std::printf("ds402-can socketcand: %s as bus '%s' on %s:%u\n", uri_text.c_str(), name.c_str(),
                listen.host.c_str(), static_cast<unsigned>(bridge.port()));
    std::fflush(stdout);
    bridge.run();
    g_bridge = nullptr;
    const auto st = bridge.stats();
    logger->info("stopped: {} clients, {} frames to the bus, {} from it, {} not carried "
                 "(remote/error/FD), {} dropped for slow clients",
                 st.clients, st.to_bus, st.from_bus, st.not_carried, st.dropped);
  } catch (const std::system_error& e) {
    g_bridge = nullptr;
    error(fmt::format("socketcand on {}: {}", uri_text, e.what()));
    return kBusError;
  }
  return kOk;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Dump, send and serve CAN traffic in can-utils' formats, on SocketCAN or ipc:."};
  ds402::cli::add_conventions(app, g_common);
  app.require_subcommand(1);
  app.footer(std::string(bus_uri_forms()));

  DumpOptions dump_options;
  auto* dump = app.add_subcommand("dump", "Print every frame on the bus, as candump does.");
  dump->add_option("uri", dump_options.uri, "the bus (vcan0, ipc:NAME, ...) and its filters")->required();
  dump->add_flag("-L,--log", dump_options.log_format,
                 "candump's log format '(time) iface 123#DEADBEEF', as canplayer / log2asc read");
  dump->add_option("-t,--timestamp", dump_options.timestamp,
                   "timestamps: a absolute, d delta, z since the first frame");
  dump->add_flag("--decode", dump_options.decode, "add what each frame means in CANopen");
  dump->add_flag("-e,--error-frames", dump_options.error_frames, "also show CAN error frames");
  dump->add_option("--pcap", dump_options.pcap, "also write a pcap file for Wireshark; - for stdout");
  dump->add_option("-n,--count", dump_options.count, "end after COUNT frames");
  dump->add_option("--timeout", dump_options.timeout_s,
                   "end after SEC seconds without a frame");
  dump->add_option("-T", dump_options.timeout_ms,
                   "end after MSECS milliseconds without a frame (candump's -T)");
  dump->add_flag("-l", dump_options.log_file,
                 "log to candump-YYYY-MM-DD_HHMMSS.log in -L format, nothing on stdout (candump's -l)");
  dump->add_option("-f,--log-file", dump_options.log_file_name, "log to FILE, as -l (candump's -f)");
  dump->footer(
      "URI may carry candump's filters: URI,<id>:<mask>,<id>~<mask>,#<error_mask>,j\n"
      "  (hex; 8-digit ids are extended), e.g. ipc:demo,580:780 (SDO responses only).\n"
      "--pcap - streams the capture to stdout: ds402-can dump ipc:demo --pcap - | wireshark -k -i -");

  SendOptions send_options;
  auto* send = app.add_subcommand("send", "Send frames in cansend's syntax, in order.");
  send->add_option("uri", send_options.uri, "the bus (vcan0, ipc:NAME, ...)")->required();
  send->add_option("frames", send_options.frames, "ID#DATA ... (see below)")->required();
  send->footer(std::string(cansend_syntax_help()));

  PlayOptions play_options;
  auto* play = app.add_subcommand("play", "Replay a candump -L log with its timing, as canplayer does.");
  play->add_option("-I,file", play_options.file, "the log (candump -l / -L, python-can's .log); - for stdin")
      ->required();
  play->add_option("uri", play_options.uri, "the bus every frame goes to (vcan0, ipc:NAME, ...)")->required();
  play->add_option("-l", play_options.loops, "passes through the log: a number, or i until SIGINT");
  play->add_flag("-t", play_options.ignore_timestamps, "ignore the timestamps: one frame every -g ms");
  play->add_option("-g", play_options.gap_ms, "with -t, milliseconds between frames (default 1)");
  play->add_flag("-v", play_options.verbose, "print each frame sent, in -L format");

  std::string socketcand_uri;
  std::string socketcand_listen = fmt::format("127.0.0.1:{}", socketcand::kDefaultPort);
  auto* socketcand_cmd = app.add_subcommand(
      "socketcand", "Serve the bus to socketcand clients (python-can interface='socketcand').");
  socketcand_cmd->add_option("uri", socketcand_uri, "the bus (ipc:NAME, vcan0, ...)")->required();
  socketcand_cmd->add_option("--listen", socketcand_listen,
                             "HOST:PORT to listen on (default loopback 127.0.0.1:29536; port 0: any free)");

  std::string hub_uri;
  std::size_t hub_max_clients = IpcHub::kDefaultMaxClients;
  auto* hub = app.add_subcommand("hub", "Serve an ipc: bus until SIGINT / SIGTERM.");
  hub->add_option("uri", hub_uri, "ipc:NAME or ipc:/absolute/path.sock (?group=GROUP: shared with a group)")
      ->required();
  hub->add_option("--max-clients", hub_max_clients,
                  "clients served at once; one more is refused with a message that names this option")
      ->check(CLI::Range(std::size_t{1}, std::size_t{1} << 20))
      ->capture_default_str();

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return ds402::cli::exit_of_parse_error(app, e, g_common, argc, argv);
  }

  try {
    if (dump->parsed())
      return run_dump(dump_options);
    if (send->parsed())
      return run_send(send_options);
    if (hub->parsed())
      return run_hub(hub_uri, hub_max_clients);
    if (play->parsed())
      return run_play(play_options);
    if (socketcand_cmd->parsed())
      return run_socketcand(socketcand_uri, socketcand_listen);
  } catch (const std::exception& e) {
    // Anything not foreseen above still ends with a message, never an abort.
    error(e.what());
    return kBusError;
  }
  return kBadArguments;
}
