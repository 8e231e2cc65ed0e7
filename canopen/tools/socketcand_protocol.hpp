#pragma once
// The socketcand protocol (linux-can/socketcand, doc/protocol.md), the part a
// bridge in raw mode needs: what a client sends, what it is answered, and how a
// frame reads on the wire. No sockets here: SocketcandSession takes the bytes a
// client sent and gives back the replies and the frames to put on the bus.
//
// A session, each element an ASCII message "< ... >":
//
//   server: < hi >                       on connect (kGreeting)
//   client: < open ipcdemo >             the bus by the name the bridge serves
//   server: < ok >
//   client: < rawmode >                  from now on every bus frame is sent:
//   server: < ok >
//   server: < frame 581 1700000000.123456 4300100092010200 >
//                                        id (3 hex digits standard, 8 extended),
//                                        receive time secs.usecs, data as hex
//   client: < send 601 8 40 0 10 0 0 0 0 0 >
//                                        id, length (0-8), that many hex bytes;
//                                        also valid before rawmode (BCM mode)
//   client: < echo >                     answered < echo >
//   client: < bcmmode >                  stops the frames; < ok >
//   anything else, or a malformed one:   < error WHAT >, the session goes on
//
// The frame message carries classic data frames only: remote, error and CAN FD
// frames have no form in it (socketcand's rawmode and python-can's client read
// "< frame id time data >" alone) and are not sent to the client.

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "canopen/bus.hpp"

namespace canopen::socketcand {

inline constexpr std::string_view kGreeting = "< hi >";
inline constexpr std::string_view kOk = "< ok >";
inline constexpr std::uint16_t kDefaultPort = 29536;  ///< socketcand's port

/// The "< frame ... >" message for a received frame, or nullopt for a frame the
/// message cannot carry (remote, error, CAN FD).
std::optional<std::string> frame_message(const RxFrame& rx);

/// Parses the words of a send command, "601 8 40 0 10 0 0 0 0 0" (the text
/// between "send" and ">"). An id of 8 hex digits, or above 0x7FF, is
/// extended. Throws std::invalid_argument saying what is wrong.
Frame parse_send(std::string_view words);

/// One client's side of the protocol.
class SocketcandSession {
 public:
  /// Longest message accepted (the longest valid one, a send of 8 bytes with an
  /// extended id, is under 60 characters).
  static constexpr std::size_t kMaxMessage = 256;
  /// A client that sent this many malformed or unknown messages is dropped.
  static constexpr std::uint32_t kMaxErrors = 64;

  /// `bus_name`: the only name `< open NAME >` accepts.
  explicit SocketcandSession(std::string bus_name) : bus_name_(std::move(bus_name)) {}

  struct Output {
    std::vector<std::string> replies;  ///< messages to send to the client, in order
    std::vector<Frame> frames;         ///< frames to put on the bus, in order
    bool close = false;                ///< drop the client (too long a message, too many errors)
    std::string close_reason;
  };

  /// Takes bytes as they arrived (any split); a message cut in two waits for its end.
  Output feed(std::string_view bytes);

  /// Whether bus frames are sent to this client (after < rawmode >).
  bool raw() const { return mode_ == Mode::Raw; }
  std::uint32_t errors() const { return errors_; }

 private:
  enum class Mode { NoBus, Bcm, Raw };
  void handle(std::string_view message, Output& out);
  void reply_error(Output& out, const std::string& what);

  std::string bus_name_;
  Mode mode_ = Mode::NoBus;
  std::string pending_;  // bytes of a message not yet closed by '>'
  bool in_garbage_ = false;
  std::uint32_t errors_ = 0;
};

}  // namespace canopen::socketcand
