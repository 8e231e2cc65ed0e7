#include "socketcand_protocol.hpp"

#include <fmt/format.h>

#include <charconv>
#include <stdexcept>

#include "canopen/candump_format.hpp"

namespace canopen::socketcand {

namespace {

std::vector<std::string_view> split_words(std::string_view text) {
  std::vector<std::string_view> words;
  std::size_t i = 0;
  while (i < text.size()) {
    while (i < text.size() && (text[i] == ' ' || text[i] == '\t')) ++i;
    const std::size_t start = i;
    while (i < text.size() && text[i] != ' ' && text[i] != '\t') ++i;
    if (i > start)
      words.push_back(text.substr(start, i - start));
  }
  return words;
}

std::optional<std::uint32_t> parse_hex(std::string_view word, std::size_t max_digits) {
  std::uint32_t value = 0;
  if (word.empty() || word.size() > max_digits)
    return std::nullopt;
  const auto [p, ec] = std::from_chars(word.data(), word.data() + word.size(), value, 16);
  if (ec != std::errc{} || p != word.data() + word.size())
    return std::nullopt;
  return value;
}

// No '<' or '>' may reach a client inside an error text: they delimit messages
// (the fixed texts below have none either).
std::string sanitized(std::string_view text) {
  std::string out;
  for (char c : text.substr(0, 64)) out += (c == '<' || c == '>' || c < 0x20 || c > 0x7E) ? '?' : c;
  return out;
}

}  // namespace

std::optional<std::string> frame_message(const RxFrame& rx) {
  const Frame& f = rx.frame;
  if (f.is_remote() || f.is_error() || f.is_fd())
    return std::nullopt;
  const auto micros = std::chrono::duration_cast<std::chrono::microseconds>(rx.timestamp).count();
  const auto us = micros < 0 ? 0 : micros;
  std::string out = f.is_extended() ? fmt::format("< frame {:08X} ", f.id)
                                    : fmt::format("< frame {:03X} ", f.id);
  out += fmt::format("{}.{:06} ", us / 1'000'000, us % 1'000'000);
  for (std::uint8_t b : f.payload()) out += fmt::format("{:02X}", b);
  out += " >";
  return out;
}

Frame parse_send(std::string_view words_text) {
  const auto words = split_words(words_text);
  if (words.size() < 2) {
    throw std::invalid_argument("send needs an id, a length and the bytes: send 601 8 40 0 10 0 0 0 0 0");
  }
  const auto id = parse_hex(words[0], 8);
  if (!id || *id > kExtendedIdMask) {
    throw std::invalid_argument(fmt::format(
        "send id '{}' is not 1-3 hex digits (standard) or 8 (extended, at most 1FFFFFFF)",
        sanitized(words[0])));
  }
  const auto length = parse_hex(words[1], 1);
  if (!length || *length > kClassicMaxLength) {
    throw std::invalid_argument(
        fmt::format("send length '{}' is not 0-8 (rawmode carries classic frames)", sanitized(words[1])));
  }
  if (words.size() - 2 != *length) {
    throw std::invalid_argument(fmt::format("send length {} but {} data bytes follow", *length,
                                            words.size() - 2));
  }
  Frame frame;
  frame.id = *id;
  frame.len = static_cast<std::uint8_t>(*length);
  // socketcand: eight digits are an extended id; so is any id a standard one cannot hold.
  frame.set(FrameFlag::Extended, words[0].size() == 8 || *id > kStandardIdMask);
  for (std::size_t i = 0; i < *length; ++i) {
    const auto byte = parse_hex(words[2 + i], 2);
    if (!byte) {
      throw std::invalid_argument(
          fmt::format("send data byte {} '{}' is not 1-2 hex digits", i, sanitized(words[2 + i])));
    }
    frame.data[i] = static_cast<std::uint8_t>(*byte);
  }
  return frame;
}

void SocketcandSession::reply_error(Output& out, const std::string& what) {
  ++errors_;
  out.replies.push_back(fmt::format("< error {} >", what));
  if (errors_ >= kMaxErrors && !out.close) {
    out.close = true;
    out.close_reason = fmt::format("{} malformed or unknown messages", errors_);
  }
}

SocketcandSession::Output SocketcandSession::feed(std::string_view bytes) {
  Output out;
  for (char c : bytes) {
    if (out.close)
      break;
    if (pending_.empty()) {
      if (c == '<') {
        pending_.push_back('<');  // pending_ is empty here
        in_garbage_ = false;
      } else if (c != ' ' && c != '\t' && c != '\r' && c != '\n' && !in_garbage_) {
        // One error per run of stray bytes, not one per byte.
        in_garbage_ = true;
        reply_error(out, "expected a message in angle brackets");
      }
      continue;
    }
    pending_ += c;
    if (c == '>') {
      const std::string message = std::move(pending_);
      pending_.clear();
      handle(std::string_view(message).substr(1, message.size() - 2), out);
    } else if (pending_.size() > kMaxMessage) {
      reply_error(out, fmt::format("message longer than {} bytes", kMaxMessage));
      out.close = true;
      out.close_reason = fmt::format("a message longer than {} bytes", kMaxMessage);
    }
  }
  return out;
}

void SocketcandSession::handle(std::string_view message, Output& out) {
  const auto words = split_words(message);
  if (words.empty()) {
    reply_error(out, "empty message");
    return;
  }
  const std::string_view command = words[0];
  const std::string_view rest =
      message.substr(static_cast<std::size_t>(command.data() + command.size() - message.data()));
  if (command == "echo") {
    out.replies.emplace_back("< echo >");
  } else if (command == "open") {
    if (words.size() != 2) {
      reply_error(out, fmt::format("open takes one bus name: open {}", bus_name_));
    } else if (mode_ != Mode::NoBus) {
      reply_error(out, "a bus is already open on this connection");
    } else if (words[1] != bus_name_) {
      reply_error(out, fmt::format("no bus '{}': this bridge serves '{}'", sanitized(words[1]),
                                   bus_name_));
    } else {
      mode_ = Mode::Bcm;
      out.replies.emplace_back(kOk);
    }
  } else if (command == "rawmode" || command == "bcmmode") {
    if (mode_ == Mode::NoBus) {
      reply_error(out, fmt::format("open the bus first: open {}", bus_name_));
    } else {
      mode_ = command == "rawmode" ? Mode::Raw : Mode::Bcm;
      out.replies.emplace_back(kOk);
    }
  } else if (command == "send") {
    if (mode_ == Mode::NoBus) {
      reply_error(out, fmt::format("open the bus first: open {}", bus_name_));
      return;
    }
    try {
      out.frames.push_back(parse_send(rest));
    } catch (const std::invalid_argument& e) {
      reply_error(out, e.what());
    }
  } else {
    reply_error(out, fmt::format("'{}' is not supported here (this bridge speaks open, rawmode, "
                                 "bcmmode, send and echo)",
                                 sanitized(command)));
  }
}

}  // namespace canopen::socketcand
