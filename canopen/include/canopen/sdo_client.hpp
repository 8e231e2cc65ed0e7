#pragma once
// The SDO client (CiA 301 §7.2.4): reads (uploads) and writes (downloads)
// entries of one SDO server, asynchronously; a passive engine
// (canopen/service.hpp).
//
// One client talks to one server (as one 0x1280 client parameter would), one
// transfer at a time; requests made while a transfer runs are queued and run
// in order. A request completes exactly once, through its callback, with an
// SdoResult: success (and for an upload, the data), the server's abort code,
// an abort this client sent (protocol error seen here), or SdoAbort::Timeout.
//
// Transfer choice: a download of 1..4 bytes is expedited, anything else
// segmented; an upload is whatever the server answers. With
// SdoRequestOptions::block, block transfer (CRC-16 on) is requested instead.
//
// Usage (on the executor's thread):
//
//   SdoClient client(3, logger);                   // node 3: COB-IDs 0x603 / 0x583
//   driver.add(client);
//   client.upload(exec.now(), driver.sink(), 0x6041, 0, [](const SdoResult& r) {
//     if (!r) { log(r.error.message()); return; }  // error-code form
//     auto statusword = r.value<std::uint16_t>();  // throwing form (SdoError)
//   });
//   client.download_value(exec.now(), driver.sink(), 0x6060, 0, std::int8_t{6}, on_done);
//   driver.poke();                                 // the deadline changed
//
// Retries on time-out (SdoClientConfig::retries, 0 by default). CiA 301 has
// no retry: a time-out aborts the transfer (0x05040000). Re-issuing it is a
// client policy, done here so that every caller gets it the same way: when a
// transfer times out, the client sends the abort (so the server drops what it
// holds), then issues the whole transfer again from its initiate, with the
// same data, up to `retries` times; the callback sees only the last attempt
// (SdoResult::attempts says how many there were). Only a time-out is retried:
// an abort from the server, or a protocol error seen here, is an answer and
// ends the request at once.
//
// Which transfers are safe to repeat: every upload (expedited, segmented,
// block: reading changes nothing on the server, and a late answer to the
// earlier attempt carries the same object's value); and a download whose
// effect depends on the value written, not on how often it is written
// (parameters, PDO and heartbeat configuration, 0x6060, 0x6040: a CiA 402
// command is a change of the controlword, so the same word written twice
// is one command). Not safe: a download to an object that acts on every write
// (a FIFO such as 0x60C1 interpolation data with a buffer, a counter, a
// manufacturer "do it now" trigger): the first attempt may have arrived and
// only its confirmation been lost. Request those with
// SdoRequestOptions::retries = 0.

#include <array>
#include <chrono>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string_view>
#include <system_error>
#include <vector>

#include <spdlog/logger.h>

#include "canopen/od_types.hpp"
#include "canopen/sdo_abort.hpp"
#include "canopen/service.hpp"

namespace canopen {

struct SdoClientConfig {
  std::uint32_t request_cob_id = 0;   ///< client -> server; 0: 0x600 + node
  std::uint32_t response_cob_id = 0;  ///< server -> client; 0: 0x580 + node
  Duration timeout = std::chrono::seconds(1);  ///< default per request: no progress this long aborts 0x05040000
  /// Block upload: how long a sub-block may stall before the client acknowledges
  /// the segments it has (so the server resends the rest).
  Duration sub_block_timeout = std::chrono::milliseconds(100);
  std::uint8_t block_size = 127;  ///< segments per sub-block asked for in block uploads (1..127)
  /// Block upload protocol switch threshold (pst): the server may answer a value
  /// of at most this many bytes with a normal upload; 0 = no switch.
  std::uint8_t protocol_switch_threshold = 0;
  std::size_t max_upload_size = std::size_t{16} << 20;  ///< larger uploads abort 0x05040005
  /// A transfer that times out is issued again (after its abort frame) up to
  /// this many times (see the header comment for which transfers that suits).
  /// 0: none, as CiA 301. At most kMaxRetries.
  unsigned retries = 0;
  static constexpr unsigned kMaxRetries = 100;
};

struct SdoRequestOptions {
  std::optional<Duration> timeout{};  ///< instead of SdoClientConfig::timeout
  bool block = false;               ///< use block transfer
  /// Instead of SdoClientConfig::retries: 0 for a download that must not be
  /// repeated (an object that acts on every write). Capped at kMaxRetries.
  std::optional<unsigned> retries{};
};

/// How a transfer ended; handed to the request's callback.
struct SdoResult {
  std::uint8_t node = 0;
  std::uint16_t index = 0;
  std::uint8_t sub_index = 0;
  std::error_code error;  ///< empty on success; else an SdoAbort in sdo_category()
  bool remote = false;    ///< the abort came from the server (else: detected here, or timeout)
  unsigned attempts = 1;  ///< 1 + the retries made after time-outs (SdoClientConfig::retries)
  /// Upload: the value received. Valid only during the callback; copy what you keep.
  std::span<const std::uint8_t> data;

  explicit operator bool() const noexcept { return !error; }
  SdoAbort abort_code() const noexcept { return to_sdo_abort(error); }
  bool timed_out() const noexcept { return !remote && abort_code() == SdoAbort::Timeout; }
  /// Throws SdoError (node, index, sub-index, code) if the transfer failed.
  void throw_if_error() const {
    if (error) throw SdoError(node, index, sub_index, error);
  }
  /// The uploaded value as T. Throws SdoError if the transfer failed, or with
  /// LengthMismatch (0x06070010) if the data is not T's size.
  template <CanopenValue T>
  T value() const {
    std::error_code ec;
    T v = value<T>(ec);
    if (ec) throw SdoError(node, index, sub_index, ec);
    return v;
  }
  /// The error-code form: sets `ec` (the transfer's error, or LengthMismatch) and returns T{} on failure.
  template <CanopenValue T>
  T value(std::error_code& ec) const noexcept(ScalarValue<T>) {
    ec = error;
    if (ec) return T{};
    if constexpr (ScalarValue<T>) {
      if (data.size() != encoded_size<T>()) {
        ec = make_error_code(SdoAbort::LengthMismatch);
        return T{};
      }
      return decode<T>(data.data());
    } else {
      return T(data.begin(), data.end());
    }
  }
};

class SdoClient final : public Service {
 public:
  using Callback = std::function<void(const SdoResult&)>;

  /// Throws std::invalid_argument for a node-ID outside 1..127 or a bad config
  /// (block size outside 1..127, retries above kMaxRetries).
  SdoClient(std::uint8_t server_node, std::shared_ptr<spdlog::logger> logger, SdoClientConfig config = {});
  ~SdoClient() override;
  SdoClient(const SdoClient&) = delete;
  SdoClient& operator=(const SdoClient&) = delete;

  void on_frame(const Frame& frame, TimePoint now, FrameSink& out) override;
  void on_time(TimePoint now, FrameSink& out) override;
  std::optional<TimePoint> next_deadline() const override;

  /// Reads index:sub. If no transfer runs, the first frame goes to `out` now;
  /// otherwise the request waits in the queue. `done` is never called from
  /// within upload()/download(); it is called from on_frame(), on_time() or cancel_all().
  void upload(TimePoint now, FrameSink& out, std::uint16_t index, std::uint8_t sub, Callback done,
              SdoRequestOptions options = {});
  /// Writes `data` (copied) to index:sub.
  void download(TimePoint now, FrameSink& out, std::uint16_t index, std::uint8_t sub,
                std::span<const std::uint8_t> data, Callback done, SdoRequestOptions options = {});
  /// Writes a typed value, encoded little-endian as its CANopen type.
  template <ScalarValue T>
  void download_value(TimePoint now, FrameSink& out, std::uint16_t index, std::uint8_t sub, T value,
                      Callback done, SdoRequestOptions options = {}) {
    std::array<std::uint8_t, 8> b{};
    encode(value, b.data());
    download(now, out, index, sub, std::span<const std::uint8_t>(b.data(), encoded_size<T>()), std::move(done),
             options);
  }
  void download_string(TimePoint now, FrameSink& out, std::uint16_t index, std::uint8_t sub,
                       std::string_view text, Callback done, SdoRequestOptions options = {}) {
    const auto* p = reinterpret_cast<const std::uint8_t*>(text.data());  // NOLINT: the bytes of the text
    download(now, out, index, sub, std::span<const std::uint8_t>(p, text.size()), std::move(done), options);
  }

  /// Aborts the transfer in progress (an abort frame with `code` goes to the
  /// server) and fails it and every queued request with `code`.
  void cancel_all(TimePoint now, FrameSink& out, SdoAbort code = SdoAbort::GeneralError);

  bool busy() const noexcept;
  std::size_t queued() const noexcept;  ///< requests waiting behind the one in progress
  std::uint8_t server_node() const noexcept;
  std::uint32_t request_cob_id() const noexcept;
  std::uint32_t response_cob_id() const noexcept;

  struct Counters {
    std::uint64_t completed = 0;
    std::uint64_t failed = 0;
    std::uint64_t timeouts = 0;  ///< requests that failed by time-out (after their last attempt)
    std::uint64_t retries = 0;   ///< transfers issued again after a time-out
    std::uint64_t retransmit_requests = 0;  ///< block acks that asked for a resend (both directions)
    /// Frames of the server's COB-ID that answered no request: outside block
    /// transfers each request but an abort gets exactly one answer (CiA 301
    /// §7.2.4.3), so more answers than requests mean a second device answers
    /// as the same node-ID (late answers after a time-out still match the
    /// attempts that asked for them).
    std::uint64_t unrequested_responses = 0;
  };
  const Counters& counters() const noexcept;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace canopen
