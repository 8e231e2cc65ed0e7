// The SDO server ratio's two helpers, on a SocketCAN interface (the vcan VM,
// test/bench/vcan-sdo-ratio.sh), written on raw sockets so that neither
// shares code with the server it measures:
//
//   vcan_sdo_bench respond IFACE NODE
//       the trivial responder: every SDO request to NODE (COB-ID 0x600 +
//       NODE, CiA 301 §7.2.4.3) is answered at once with one fixed expedited
//       upload response (0x580 + NODE: 43, the request's index and sub-index,
//       00 00 00 00), whatever it asked. Runs until SIGTERM / SIGINT.
//   vcan_sdo_bench client IFACE NODE SECONDS
//       reads 0x1000:00 (device type) from NODE as fast as it can: one
//       expedited upload request, wait for the response (100 ms time-out,
//       then the next request), SECONDS long. Prints
//       "sdo_client round_trips=N seconds=S rate=R timeouts=T".
//   vcan_sdo_bench cpu PID SECONDS
//       the CPU time (utime + stime of /proc/PID/stat, every thread) that
//       PID uses over SECONDS of wall time. Prints
//       "cpu pid=P seconds=S cpu_s=C percent=X" (percent of one core; the
//       resolution is one clock tick, 1 / sysconf(_SC_CLK_TCK) s).
//
// Exit 0, or 2 for bad arguments (with what was wrong), 3 for a socket error.

#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <sstream>
#include <string>

namespace {

constexpr canid_t kSdoRequestBase = 0x600;   // CiA 301 §7.3.5: SDO client -> server
constexpr canid_t kSdoResponseBase = 0x580;  // SDO server -> client
constexpr std::uint8_t kUploadRequest = 0x40;                // ccs 2: initiate upload
constexpr std::uint8_t kExpeditedUploadResponse4 = 0x43;     // scs 2, e = 1, s = 1, n = 0: 4 bytes
constexpr std::uint16_t k1000_device_type = 0x1000;

volatile std::sig_atomic_t g_stop = 0;

void on_signal(int) { g_stop = 1; }

int usage(const char* why) {
  std::fprintf(stderr,
               "vcan_sdo_bench: %s\n"
               "usage: vcan_sdo_bench respond IFACE NODE | client IFACE NODE SECONDS | cpu PID SECONDS\n",
               why);
  return 2;
}

bool parse_node(const char* text, unsigned& node) {
  char* end = nullptr;
  const unsigned long v = std::strtoul(text, &end, 10);
  if (end == text || *end != '\0' || v < 1 || v > 127) return false;
  node = static_cast<unsigned>(v);
  return true;
}

bool parse_seconds(const char* text, double& seconds) {
  char* end = nullptr;
  seconds = std::strtod(text, &end);
  return end != text && *end == '\0' && seconds > 0.0 && seconds <= 3600.0;
}

/// A raw CAN socket on `iface` that receives only `rx_id` (11-bit); -1 on error (printed).
int open_socket(const char* iface, canid_t rx_id) {
  const int fd = ::socket(PF_CAN, SOCK_RAW, CAN_RAW);
  if (fd < 0) {
    std::fprintf(stderr, "vcan_sdo_bench: socket(PF_CAN): %s (does the kernel have CAN?)\n", std::strerror(errno));
    return -1;
  }
  ifreq ifr{};
  std::snprintf(ifr.ifr_name, sizeof ifr.ifr_name, "%s", iface);
  if (::ioctl(fd, SIOCGIFINDEX, &ifr) < 0) {
    std::fprintf(stderr, "vcan_sdo_bench: no interface %s: %s\n", iface, std::strerror(errno));
    ::close(fd);
    return -1;
  }
  can_filter filter{rx_id, CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG};
  (void)::setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FILTER, &filter, sizeof filter);
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = ifr.ifr_ifindex;
  if (::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) < 0) {
    std::fprintf(stderr, "vcan_sdo_bench: bind %s: %s\n", iface, std::strerror(errno));
    ::close(fd);
    return -1;
  }
  return fd;
}

int respond(const char* iface, unsigned node) {
  const int fd = open_socket(iface, kSdoRequestBase + node);
  if (fd < 0) return 3;
  // Without SA_RESTART: the blocking read() returns EINTR and the loop ends.
  struct sigaction action{};
  action.sa_handler = on_signal;
  sigemptyset(&action.sa_mask);
  (void)::sigaction(SIGTERM, &action, nullptr);
  (void)::sigaction(SIGINT, &action, nullptr);
  std::uint64_t answered = 0;
  while (g_stop == 0) {
    can_frame request{};
    const ssize_t n = ::read(fd, &request, sizeof request);
    if (n != static_cast<ssize_t>(sizeof request)) {
      if (n < 0 && errno == EINTR) continue;  // g_stop is checked by the loop
      std::fprintf(stderr, "vcan_sdo_bench: read: %s\n", n < 0 ? std::strerror(errno) : "short frame");
      break;
    }
    can_frame response{};
    response.can_id = kSdoResponseBase + node;
    response.len = 8;
    response.data[0] = kExpeditedUploadResponse4;
    response.data[1] = request.data[1];
    response.data[2] = request.data[2];
    response.data[3] = request.data[3];
    if (::write(fd, &response, sizeof response) == static_cast<ssize_t>(sizeof response)) ++answered;
  }
  std::printf("sdo_responder answered=%llu\n", static_cast<unsigned long long>(answered));
  ::close(fd);
  return 0;
}

int client(const char* iface, unsigned node, double seconds) {
  const int fd = open_socket(iface, kSdoResponseBase + node);
  if (fd < 0) return 3;
  can_frame request{};
  request.can_id = kSdoRequestBase + node;
  request.len = 8;
  request.data[0] = kUploadRequest;
  request.data[1] = static_cast<std::uint8_t>(k1000_device_type & 0xFF);
  request.data[2] = static_cast<std::uint8_t>(k1000_device_type >> 8);
  using Clock = std::chrono::steady_clock;
  const auto start = Clock::now();
  const auto end = start + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
  std::uint64_t round_trips = 0;
  std::uint64_t timeouts = 0;
  while (Clock::now() < end) {
    if (::write(fd, &request, sizeof request) != static_cast<ssize_t>(sizeof request)) {
      if (errno == ENOBUFS) continue;
      std::fprintf(stderr, "vcan_sdo_bench: write: %s\n", std::strerror(errno));
      ::close(fd);
      return 3;
    }
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 100) <= 0) {
      ++timeouts;
      continue;
    }
    can_frame response{};
    if (::read(fd, &response, sizeof response) == static_cast<ssize_t>(sizeof response) &&
        response.data[1] == request.data[1] && response.data[2] == request.data[2]) {
      ++round_trips;
    }
  }
  const double elapsed = std::chrono::duration<double>(Clock::now() - start).count();
  std::printf("sdo_client round_trips=%llu seconds=%.3f rate=%.1f timeouts=%llu\n",
              static_cast<unsigned long long>(round_trips), elapsed, static_cast<double>(round_trips) / elapsed,
              static_cast<unsigned long long>(timeouts));
  ::close(fd);
  return 0;
}

/// utime + stime of /proc/PID/stat, in clock ticks; -1 if unreadable.
long long cpu_ticks(long pid) {
  const std::string path = "/proc/" + std::to_string(pid) + "/stat";
  std::FILE* f = std::fopen(path.c_str(), "r");
  if (f == nullptr) return -1;
  char buffer[1024] = {};
  const std::size_t n = std::fread(buffer, 1, sizeof buffer - 1, f);
  std::fclose(f);
  const std::string text(buffer, n);
  // The command (field 2) is in parentheses and may hold spaces: count from the last ')'.
  const auto close = text.rfind(')');
  if (close == std::string::npos) return -1;
  std::istringstream fields(text.substr(close + 1));
  std::string field;
  long long utime = -1;
  long long stime = -1;
  for (int i = 3; i <= 15 && fields >> field; ++i) {
    if (i == 14) utime = std::atoll(field.c_str());
    if (i == 15) stime = std::atoll(field.c_str());
  }
  return utime < 0 || stime < 0 ? -1 : utime + stime;
}

int cpu(long pid, double seconds) {
  const long long before = cpu_ticks(pid);
  if (before < 0) {
    std::fprintf(stderr, "vcan_sdo_bench: cannot read /proc/%ld/stat: is process %ld running?\n", pid, pid);
    return 2;
  }
  const auto start = std::chrono::steady_clock::now();
  ::usleep(static_cast<useconds_t>(seconds * 1e6));
  const long long after = cpu_ticks(pid);
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (after < 0) {
    std::fprintf(stderr, "vcan_sdo_bench: process %ld ended during the measurement\n", pid);
    return 2;
  }
  const double cpu_s = static_cast<double>(after - before) / static_cast<double>(::sysconf(_SC_CLK_TCK));
  std::printf("cpu pid=%ld seconds=%.3f cpu_s=%.3f percent=%.3f\n", pid, elapsed, cpu_s, 100.0 * cpu_s / elapsed);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) return usage("give a mode");
  const std::string mode = argv[1];
  unsigned node = 0;
  double seconds = 0.0;
  if (mode == "respond") {
    if (argc != 4 || !parse_node(argv[3], node)) return usage("respond IFACE NODE (node-ID 1..127)");
    return respond(argv[2], node);
  }
  if (mode == "client") {
    if (argc != 5 || !parse_node(argv[3], node) || !parse_seconds(argv[4], seconds)) {
      return usage("client IFACE NODE SECONDS (node-ID 1..127, 0 < SECONDS <= 3600)");
    }
    return client(argv[2], node, seconds);
  }
  if (mode == "cpu") {
    char* end = nullptr;
    const long pid = std::strtol(argc > 2 ? argv[2] : "", &end, 10);
    if (argc != 4 || end == argv[2] || *end != '\0' || pid <= 0 || !parse_seconds(argv[3], seconds)) {
      return usage("cpu PID SECONDS (a process ID, 0 < SECONDS <= 3600)");
    }
    return cpu(pid, seconds);
  }
  return usage(("unknown mode \"" + mode + "\"").c_str());
}
