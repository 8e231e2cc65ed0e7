#include "canopen/sdo_client.hpp"

#include <algorithm>
#include <stdexcept>

#include <fmt/format.h>

#include "sdo_protocol.hpp"

namespace canopen {

namespace {
constexpr TimePoint kNever = TimePoint::max();
}  // namespace

struct SdoClient::Impl {
  enum class State : std::uint8_t {
    Idle,
    InitiateUpload,         // waiting for the initiate upload response
    UploadSegment,          // waiting for an upload segment
    InitiateDownload,       // waiting for the initiate download response
    DownloadSegment,        // waiting for a download segment response
    BlockDownloadInitiate,  // waiting for the block download initiate response
    BlockDownloadSubBlock,  // sub-block sent: waiting for its acknowledgement
    BlockDownloadEnd,       // end sent: waiting for the end response
    BlockUploadInitiate,    // waiting for the block upload initiate response (or a protocol switch)
    BlockUploadSubBlock,    // receiving block segments
    BlockUploadEnd,         // all segments acknowledged: waiting for the end
  };

  struct Request {
    bool upload = true;
    std::uint16_t index = 0;
    std::uint8_t sub = 0;
    std::vector<std::uint8_t> data;
    Callback done;
    Duration timeout{};
    bool block = false;
    unsigned retries = 0;
  };

  Impl(std::uint8_t node, std::shared_ptr<spdlog::logger> l, SdoClientConfig c)
      : node_id(node),
        log(std::move(l)),
        config(c),
        request_id(c.request_cob_id != 0 ? c.request_cob_id : cob_id(FunctionCode::SdoRx, node)),
        response_id(c.response_cob_id != 0 ? c.response_cob_id : cob_id(FunctionCode::SdoTx, node)) {}

  std::uint8_t node_id;
  std::shared_ptr<spdlog::logger> log;
  SdoClientConfig config;
  std::uint32_t request_id;
  std::uint32_t response_id;
  Counters counters;

  State state = State::Idle;
  FrameSink* out = nullptr;  // set for the duration of a call
  TimePoint now{};
  TimePoint deadline = kNever;
  TimePoint sub_block_deadline = kNever;

  // The transfer in progress.
  std::uint16_t index = 0;
  std::uint8_t sub = 0;
  Callback done;
  Duration timeout{};
  bool is_upload = true;  // what the transfer is, to issue it again after a time-out
  bool is_block = false;
  unsigned retries_left = 0;
  unsigned attempts = 1;
  std::vector<std::uint8_t> tx;      // download data (kept unchanged: a retry sends it again)
  std::vector<std::uint8_t> rx;      // upload data being received
  std::vector<std::uint8_t> result;  // upload data handed to the callback
  std::size_t offset = 0;
  bool final_segment_sent = false;
  bool expedited = false;
  std::size_t expected = 0;
  bool size_indicated = false;
  std::uint8_t toggle = 0;
  bool crc = false;
  std::uint8_t blksize = 0;
  std::uint8_t last_good = 0;
  std::size_t sub_block_segments = 0;
  std::size_t acked_segments = 0;

  std::uint64_t awaiting = 0;  // requests sent outside block transfers, not answered yet
  std::deque<Request> queue;
  bool cancelling = false;  // in cancel_all(): requests from callbacks wait in the queue

  void send(const Frame& f) {
    // Outside block transfers every request the client sends but an abort is
    // answered by exactly one frame of its server (CiA 301 §7.2.4.3).
    if (!is_block && f.data[0] != sdo::kAbortByte)
      ++awaiting;
    out->send(f);
  }
  /// A frame on the response COB-ID: one answer more than the requests asked
  /// for means a second server answers as the same node-ID.
  void count_response() {
    if (state != State::Idle && is_block)
      return;
    if (awaiting == 0) {
      ++counters.unrequested_responses;
      return;
    }
    --awaiting;
  }
  void progress() { deadline = now + timeout; }
  bool same_object(const Frame& f) const noexcept { return sdo::index_of(f) == index && sdo::sub_of(f) == sub; }

  // ---- starting, completing ---------------------------------------------------

  void begin(bool upload, std::uint16_t idx, std::uint8_t s, Callback cb, Duration t, bool block) {
    index = idx;
    sub = s;
    done = std::move(cb);
    timeout = t;
    is_upload = upload;
    is_block = block;
    progress();
    sub_block_deadline = kNever;
    if (upload) {
      rx.clear();
      if (block) {
        Frame f = sdo::frame(request_id, sdo::command(sdo::Ccs::BlockUpload) | sdo::kBlockCrc, index, sub);
        f.data[4] = config.block_size;
        f.data[5] = config.protocol_switch_threshold;
        send(f);
        state = State::BlockUploadInitiate;
      } else {
        send(sdo::frame(request_id, sdo::command(sdo::Ccs::InitiateUpload), index, sub));
        state = State::InitiateUpload;
      }
      return;
    }
    const std::size_t size = tx.size();
    if (block) {
      Frame f = sdo::frame(request_id, sdo::command(sdo::Ccs::BlockDownload) | sdo::kBlockCrc | sdo::kBlockSize,
                           index, sub);
      sdo::put_u32(f, 4, static_cast<std::uint32_t>(size));
      send(f);
      state = State::BlockDownloadInitiate;
      return;
    }
    expedited = size >= 1 && size <= sdo::kExpeditedMax;
    if (expedited) {
      const auto b0 = static_cast<std::uint8_t>(sdo::command(sdo::Ccs::InitiateDownload) |
                                                (sdo::kExpeditedMax - size) << 2 | sdo::kExpedited |
                                                sdo::kSizeIndicated);
      Frame f = sdo::frame(request_id, b0, index, sub);
      std::copy(tx.begin(), tx.end(), f.data.begin() + 4);
      send(f);
    } else {
      Frame f = sdo::frame(request_id, sdo::command(sdo::Ccs::InitiateDownload) | sdo::kSizeIndicated, index, sub);
      sdo::put_u32(f, 4, static_cast<std::uint32_t>(size));
      send(f);
    }
    state = State::InitiateDownload;
  }

  void start_next() {
    if (state != State::Idle || queue.empty()) return;
    Request r = std::move(queue.front());
    queue.pop_front();
    tx = std::move(r.data);
    retries_left = r.retries;
    attempts = 1;
    begin(r.upload, r.index, r.sub, std::move(r.done), r.timeout, r.block);
  }

  /// No progress within the time-out: abort (CiA 301), then issue the whole
  /// transfer again while retries are left (the header says which are safe).
  void on_timeout() {
    if (retries_left == 0) return fail(SdoAbort::Timeout);
    send(sdo::abort_frame(request_id, index, sub, SdoAbort::Timeout));
    --retries_left;
    ++attempts;
    ++counters.retries;
    log->debug("SDO client node {}: 0x{:04X}:{:02X} timed out; attempt {} ({} left)", node_id, index, sub,
               attempts, retries_left);
    begin(is_upload, index, sub, std::move(done), timeout, is_block);
  }

  /// Ends the transfer and calls its callback; then starts the next request.
  void complete(SdoAbort code, bool remote, bool next = true) {
    state = State::Idle;
    deadline = kNever;
    sub_block_deadline = kNever;
    SdoResult r;
    r.node = node_id;
    r.index = index;
    r.sub_index = sub;
    r.remote = remote;
    r.attempts = attempts;
    if (code == SdoAbort::None) {
      ++counters.completed;
      std::swap(rx, result);  // the callback may start another upload into rx
      r.data = result;
    } else {
      ++counters.failed;
      if (code == SdoAbort::Timeout && !remote) ++counters.timeouts;
      r.error = make_error_code(code);
      log->debug("SDO client node {}: 0x{:04X}:{:02X} failed: {}{}{}", node_id, index, sub, r.error.message(),
                 remote ? " (from the server)" : "",
                 attempts > 1 ? fmt::format(" after {} attempts", attempts) : std::string());
    }
    Callback cb = std::move(done);
    done = nullptr;
    if (cb) cb(r);
    if (next) start_next();
  }

  /// Not the answer to the initiate. On a first attempt a protocol error; after
  /// a retry most likely a frame of the earlier attempt still on its way (a
  /// block acknowledgement the server's stall timer sent, a late segment
  /// response), so it is ignored until the server answers the new initiate.
  void unexpected_initiate_answer() {
    if (attempts > 1) {
      log->debug("SDO client node {}: 0x{:04X}:{:02X} attempt {}: ignored a frame of an earlier attempt", node_id,
                 index, sub, attempts);
      return;
    }
    fail(SdoAbort::InvalidCommand);
  }

  /// A protocol error seen here: tell the server, then fail the request.
  void fail(SdoAbort code) {
    send(sdo::abort_frame(request_id, index, sub, code));
    complete(code, false);
  }

  // ---- dispatch: one handler per state ----------------------------------------

  void handle(const Frame& f) {
    if (f.data[0] == sdo::kAbortByte) {
      // An abort fails the transfer even when it (wrongly) carries code 0 ("no error").
      const auto code = static_cast<SdoAbort>(sdo::u32_at(f, 4));
      complete(code == SdoAbort::None ? SdoAbort::GeneralError : code, true);
      return;
    }
    switch (state) {
      case State::Idle: return;  // late frames of a finished transfer
      case State::InitiateUpload: return on_initiate_upload(f);
      case State::UploadSegment: return on_upload_segment(f);
      case State::InitiateDownload: return on_initiate_download(f);
      case State::DownloadSegment: return on_download_segment(f);
      case State::BlockDownloadInitiate: return on_block_download_initiate(f);
      case State::BlockDownloadSubBlock: return on_block_download_ack(f);
      case State::BlockDownloadEnd: return on_block_download_end(f);
      case State::BlockUploadInitiate: return on_block_upload_initiate(f);
      case State::BlockUploadSubBlock: return on_block_upload_segment(f);
      case State::BlockUploadEnd: return on_block_upload_end(f);
    }
  }

  static sdo::Scs scs_of(const Frame& f) noexcept { return static_cast<sdo::Scs>(sdo::cs_of(f.data[0])); }

  // ---- upload (CiA 301 §7.2.4.3.4..8) -------------------------------------------

  void on_initiate_upload(const Frame& f) {
    const std::uint8_t b0 = f.data[0];
    if (scs_of(f) != sdo::Scs::InitiateUpload) return unexpected_initiate_answer();
    if (!same_object(f)) return;  // a late answer to an earlier request
    if ((b0 & sdo::kExpedited) != 0) {
      const std::size_t size =
          (b0 & sdo::kSizeIndicated) != 0 ? sdo::kExpeditedMax - sdo::initiate_n(b0) : sdo::kExpeditedMax;
      rx.assign(f.data.begin() + 4, f.data.begin() + 4 + static_cast<std::ptrdiff_t>(size));
      return complete(SdoAbort::None, false);
    }
    size_indicated = (b0 & sdo::kSizeIndicated) != 0;
    expected = size_indicated ? sdo::u32_at(f, 4) : 0;
    if (expected > config.max_upload_size) return fail(SdoAbort::OutOfMemory);
    rx.clear();
    rx.reserve(expected);
    toggle = 0;
    progress();
    send(sdo::frame(request_id, sdo::command(sdo::Ccs::UploadSegment) | toggle));
    state = State::UploadSegment;
  }

  void on_upload_segment(const Frame& f) {
    const std::uint8_t b0 = f.data[0];
    if (scs_of(f) != sdo::Scs::UploadSegment) return fail(SdoAbort::InvalidCommand);
    if ((b0 & sdo::kToggle) != toggle) return fail(SdoAbort::ToggleBitNotAlternated);
    const std::size_t length = sdo::kSegmentData - sdo::segment_n(b0);
    rx.insert(rx.end(), f.data.begin() + 1, f.data.begin() + 1 + static_cast<std::ptrdiff_t>(length));
    if (rx.size() > config.max_upload_size) return fail(SdoAbort::OutOfMemory);
    if (size_indicated && rx.size() > expected) return fail(SdoAbort::LengthMismatch);
    if ((b0 & sdo::kLastSegment) != 0) {
      if (size_indicated && rx.size() != expected) return fail(SdoAbort::LengthMismatch);
      return complete(SdoAbort::None, false);
    }
    toggle ^= sdo::kToggle;
    progress();
    send(sdo::frame(request_id, sdo::command(sdo::Ccs::UploadSegment) | toggle));
  }

  // ---- download (CiA 301 §7.2.4.3.3..7) -----------------------------------------

  void send_download_segment() {
    const std::size_t length = std::min(sdo::kSegmentData, tx.size() - offset);
    final_segment_sent = offset + length == tx.size();
    const auto b0 = static_cast<std::uint8_t>(sdo::command(sdo::Ccs::DownloadSegment) | toggle |
                                              (sdo::kSegmentData - length) << 1 |
                                              (final_segment_sent ? sdo::kLastSegment : 0));
    Frame f = sdo::frame(request_id, b0);
    std::copy_n(tx.begin() + static_cast<std::ptrdiff_t>(offset), length, f.data.begin() + 1);
    send(f);
    offset += length;
  }

  void on_initiate_download(const Frame& f) {
    if (scs_of(f) != sdo::Scs::InitiateDownload) return unexpected_initiate_answer();
    if (!same_object(f)) return;
    if (expedited) return complete(SdoAbort::None, false);
    offset = 0;
    toggle = 0;
    progress();
    send_download_segment();
    state = State::DownloadSegment;
  }

  void on_download_segment(const Frame& f) {
    if (scs_of(f) != sdo::Scs::DownloadSegment) return fail(SdoAbort::InvalidCommand);
    if ((f.data[0] & sdo::kToggle) != toggle) return fail(SdoAbort::ToggleBitNotAlternated);
    if (final_segment_sent) return complete(SdoAbort::None, false);
    toggle ^= sdo::kToggle;
    progress();
    send_download_segment();
  }

  // ---- block download (CiA 301 §7.2.4.3.9..11) ----------------------------------

  void send_download_sub_block() {
    const std::size_t total = sdo::segment_count(tx.size());
    sub_block_segments = std::min<std::size_t>(blksize, total - acked_segments);
    for (std::size_t i = 0; i < sub_block_segments; ++i) {
      const std::size_t segment = acked_segments + i;
      const bool last = segment + 1 == total;
      Frame f = sdo::frame(request_id, static_cast<std::uint8_t>((i + 1) | (last ? sdo::kBlockLast : 0u)));
      const std::size_t from = std::min(segment * sdo::kSegmentData, tx.size());
      const std::size_t length = std::min(sdo::kSegmentData, tx.size() - from);
      std::copy_n(tx.begin() + static_cast<std::ptrdiff_t>(from), length, f.data.begin() + 1);
      send(f);
    }
  }

  void on_block_download_initiate(const Frame& f) {
    const std::uint8_t b0 = f.data[0];
    if (scs_of(f) != sdo::Scs::BlockDownload || sdo::block_cs_of(b0) != sdo::BlockCs::Initiate) {
      return unexpected_initiate_answer();
    }
    if (!same_object(f)) return;
    crc = (b0 & sdo::kBlockCrc) != 0;
    blksize = f.data[4];
    if (blksize == 0 || blksize > sdo::kMaxBlockSize) return fail(SdoAbort::InvalidBlockSize);
    acked_segments = 0;
    progress();
    send_download_sub_block();
    state = State::BlockDownloadSubBlock;
  }

  void on_block_download_ack(const Frame& f) {
    const std::uint8_t b0 = f.data[0];
    if (scs_of(f) != sdo::Scs::BlockDownload || sdo::block_cs_of(b0) != sdo::BlockCs::Ack) {
      return fail(SdoAbort::InvalidCommand);
    }
    const std::uint8_t ackseq = f.data[1];
    const std::uint8_t next_blksize = f.data[2];
    if (ackseq > sub_block_segments) return fail(SdoAbort::InvalidSequenceNumber);
    if (next_blksize == 0 || next_blksize > sdo::kMaxBlockSize) return fail(SdoAbort::InvalidBlockSize);
    if (ackseq < sub_block_segments) ++counters.retransmit_requests;
    acked_segments += ackseq;
    blksize = next_blksize;
    if (ackseq != 0) progress();
    if (acked_segments < sdo::segment_count(tx.size())) return send_download_sub_block();
    const auto unused = static_cast<std::uint8_t>(sdo::unused_in_last_segment(tx.size()));
    Frame e = sdo::frame(request_id, static_cast<std::uint8_t>(sdo::command(sdo::Ccs::BlockDownload) | unused << 2 |
                                                               static_cast<std::uint8_t>(sdo::BlockCs::End)));
    if (crc) {
      const std::uint16_t value = sdo::crc16(tx);
      e.data[1] = static_cast<std::uint8_t>(value);
      e.data[2] = static_cast<std::uint8_t>(value >> 8);
    }
    send(e);
    state = State::BlockDownloadEnd;
  }

  void on_block_download_end(const Frame& f) {
    if (scs_of(f) != sdo::Scs::BlockDownload || sdo::block_cs_of(f.data[0]) != sdo::BlockCs::End) {
      return fail(SdoAbort::InvalidCommand);
    }
    complete(SdoAbort::None, false);
  }

  // ---- block upload (CiA 301 §7.2.4.3.12..14) -----------------------------------

  /// The stall timer acknowledges a sub-block that stopped short (its last
  /// segment lost). It runs only once a segment of the sub-block has arrived
  /// (which proves the sender got the previous acknowledgement, so its resend
  /// cannot be mistaken for new data; late segments of the old sub-block are
  /// ignored), or in the first sub-block, and only under CRC: there a resend of
  /// merely late segments would be caught by the CRC.
  void arm_sub_block_timer() { sub_block_deadline = crc ? now + config.sub_block_timeout : kNever; }

  void send_block_ack() {
    Frame a = sdo::frame(request_id, sdo::command(sdo::Ccs::BlockUpload) | static_cast<std::uint8_t>(sdo::BlockCs::Ack));
    a.data[1] = last_good;
    a.data[2] = blksize;
    send(a);
    last_good = 0;
    sub_block_deadline = kNever;  // until a segment of the next sub-block arrives
  }

  void on_block_upload_initiate(const Frame& f) {
    const std::uint8_t b0 = f.data[0];
    if (scs_of(f) == sdo::Scs::InitiateUpload && config.protocol_switch_threshold != 0) {
      return on_initiate_upload(f);  // the server switched to a normal upload (§7.2.4.3.12)
    }
    if (scs_of(f) != sdo::Scs::BlockUpload || sdo::block6_cs_of(b0) != sdo::BlockCs::Initiate) {
      return unexpected_initiate_answer();
    }
    if (!same_object(f)) return;
    crc = (b0 & sdo::kBlockCrc) != 0;
    size_indicated = (b0 & sdo::kBlockSize) != 0;
    expected = size_indicated ? sdo::u32_at(f, 4) : 0;
    if (expected > config.max_upload_size) return fail(SdoAbort::OutOfMemory);
    rx.clear();
    rx.reserve(expected + sdo::kSegmentData);
    blksize = config.block_size;
    last_good = 0;
    progress();
    send(sdo::frame(request_id, sdo::command(sdo::Ccs::BlockUpload) |
                                    static_cast<std::uint8_t>(sdo::BlockCs::StartUpload)));
    arm_sub_block_timer();
    state = State::BlockUploadSubBlock;
  }

  void on_block_upload_segment(const Frame& f) {
    using sdo::SegmentVerdict;
    const SegmentVerdict verdict = sdo::judge_segment(f.data[0], last_good, blksize);
    switch (verdict) {
      case SegmentVerdict::InvalidSeqno: return fail(SdoAbort::InvalidSequenceNumber);
      case SegmentVerdict::Ignore: return;
      case SegmentVerdict::AckGap:
        ++counters.retransmit_requests;
        return send_block_ack();
      case SegmentVerdict::Accept:
      case SegmentVerdict::AcceptAndAck:
      case SegmentVerdict::AcceptLast: break;
    }
    rx.insert(rx.end(), f.data.begin() + 1, f.data.begin() + 1 + sdo::kSegmentData);
    const bool last = verdict == SegmentVerdict::AcceptLast;
    if (!last && size_indicated && rx.size() >= expected) return fail(SdoAbort::LengthMismatch);
    if ((last ? rx.size() - sdo::kSegmentData : rx.size()) > config.max_upload_size) {
      return fail(SdoAbort::OutOfMemory);
    }
    last_good = static_cast<std::uint8_t>(f.data[0] & sdo::kSeqnoMask);
    progress();
    arm_sub_block_timer();
    if (verdict == SegmentVerdict::Accept) return;
    send_block_ack();
    if (last) {
      sub_block_deadline = kNever;
      state = State::BlockUploadEnd;
    }
  }

  void on_block_upload_end(const Frame& f) {
    const std::uint8_t b0 = f.data[0];
    if (scs_of(f) != sdo::Scs::BlockUpload || sdo::block6_cs_of(b0) != sdo::BlockCs::End) {
      return fail(SdoAbort::InvalidCommand);
    }
    const std::size_t unused = sdo::block_end_n(b0);
    if (unused > rx.size()) return fail(SdoAbort::LengthMismatch);
    rx.erase(rx.end() - static_cast<std::ptrdiff_t>(unused), rx.end());
    if (size_indicated && rx.size() != expected) return fail(SdoAbort::LengthMismatch);
    if (crc && static_cast<std::uint16_t>(f.data[1] | f.data[2] << 8) != sdo::crc16(rx)) {
      return fail(SdoAbort::CrcError);
    }
    send(sdo::frame(request_id, sdo::command(sdo::Ccs::BlockUpload) | static_cast<std::uint8_t>(sdo::BlockCs::End)));
    complete(SdoAbort::None, false);
  }

  // ---- entry points ---------------------------------------------------------------

  void request(TimePoint t, FrameSink& sink, bool upload, std::uint16_t idx, std::uint8_t s,
               std::span<const std::uint8_t> data, Callback cb, const SdoRequestOptions& options) {
    const Duration d = options.timeout.value_or(config.timeout);
    const unsigned retries = std::min(options.retries.value_or(config.retries), SdoClientConfig::kMaxRetries);
    if (state == State::Idle && queue.empty() && !cancelling) {
      FrameSink* const outer = out;  // a callback may start the next request from within on_frame()
      now = t;
      out = &sink;
      tx.assign(data.begin(), data.end());
      retries_left = retries;
      attempts = 1;
      begin(upload, idx, s, std::move(cb), d, options.block);
      out = outer;
      return;
    }
    queue.push_back(
        Request{upload, idx, s, {data.begin(), data.end()}, std::move(cb), d, options.block, retries});
  }
};

SdoClient::SdoClient(std::uint8_t server_node, std::shared_ptr<spdlog::logger> logger, SdoClientConfig config) {
  if (!is_valid_node_id(server_node)) {
    throw std::invalid_argument(fmt::format("SDO client: server node-ID {} is not 1..127", server_node));
  }
  if (config.block_size == 0 || config.block_size > sdo::kMaxBlockSize) {
    throw std::invalid_argument(fmt::format("SDO client: block size {} is not 1..127", config.block_size));
  }
  if (config.retries > SdoClientConfig::kMaxRetries) {
    throw std::invalid_argument(fmt::format("SDO client: {} retries is more than the {} allowed", config.retries,
                                            SdoClientConfig::kMaxRetries));
  }
  if (!logger) throw std::invalid_argument("SDO client: a logger is required");
  impl_ = std::make_unique<Impl>(server_node, std::move(logger), config);
}

SdoClient::~SdoClient() = default;

void SdoClient::on_frame(const Frame& frame, TimePoint now, FrameSink& out) {
  Impl& c = *impl_;
  if (!sdo::is_sdo_frame(frame, c.response_id)) return;
  c.count_response();
  if (c.state == Impl::State::Idle) return;
  c.now = now;
  c.out = &out;
  c.handle(frame);
  c.out = nullptr;
}

void SdoClient::on_time(TimePoint now, FrameSink& out) {
  Impl& c = *impl_;
  if (c.state == Impl::State::Idle) return;
  c.now = now;
  c.out = &out;
  if (now >= c.deadline) {
    c.on_timeout();
  } else if (c.state == Impl::State::BlockUploadSubBlock && now >= c.sub_block_deadline) {
    ++c.counters.retransmit_requests;
    c.send_block_ack();
  }
  c.out = nullptr;
}

std::optional<TimePoint> SdoClient::next_deadline() const {
  const Impl& c = *impl_;
  if (c.state == Impl::State::Idle) return std::nullopt;
  TimePoint t = c.deadline;
  if (c.state == Impl::State::BlockUploadSubBlock) t = std::min(t, c.sub_block_deadline);
  return t;
}

void SdoClient::upload(TimePoint now, FrameSink& out, std::uint16_t index, std::uint8_t sub, Callback done,
                       SdoRequestOptions options) {
  impl_->request(now, out, true, index, sub, {}, std::move(done), options);
}

void SdoClient::download(TimePoint now, FrameSink& out, std::uint16_t index, std::uint8_t sub,
                         std::span<const std::uint8_t> data, Callback done, SdoRequestOptions options) {
  impl_->request(now, out, false, index, sub, data, std::move(done), options);
}

void SdoClient::cancel_all(TimePoint now, FrameSink& out, SdoAbort code) {
  Impl& c = *impl_;
  std::deque<Impl::Request> waiting;
  std::swap(waiting, c.queue);
  c.now = now;
  c.out = &out;
  c.cancelling = true;  // a request a callback makes must not start while the loop below reuses the state
  if (c.state != Impl::State::Idle) {
    c.send(sdo::abort_frame(c.request_id, c.index, c.sub, code));
    c.complete(code, false, false);
  }
  for (auto& r : waiting) {
    c.index = r.index;
    c.sub = r.sub;
    c.done = std::move(r.done);
    c.attempts = 1;
    c.complete(code, false, false);
  }
  c.cancelling = false;
  c.start_next();  // requests made by the callbacks
  c.out = nullptr;
}

bool SdoClient::busy() const noexcept { return impl_->state != Impl::State::Idle; }
std::size_t SdoClient::queued() const noexcept { return impl_->queue.size(); }
std::uint8_t SdoClient::server_node() const noexcept { return impl_->node_id; }
std::uint32_t SdoClient::request_cob_id() const noexcept { return impl_->request_id; }
std::uint32_t SdoClient::response_cob_id() const noexcept { return impl_->response_id; }
const SdoClient::Counters& SdoClient::counters() const noexcept { return impl_->counters; }

}  // namespace canopen
