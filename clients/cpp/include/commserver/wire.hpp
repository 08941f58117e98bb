// commserver wire protocol, sans I/O: framing, frame encoders, frame decoders, errors.
//
// A frame is a 4-byte big-endian length N, then N bytes of one msgpack map with string
// keys and a string "type" (protocol/README.md).  Nothing here touches a socket: the
// clients (client.hpp) feed bytes in and take frames out, and the unit tests compare
// both directions byte for byte with protocol/golden/*.bin.
#pragma once

#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#ifndef MSGPACK_NO_BOOST
#define MSGPACK_NO_BOOST
#endif
#include <msgpack.hpp>

namespace commserver {

// The buffer every commserver encoder packs into.  msgpack-cxx 4.1 packs a double (or a
// float) that holds a whole number as an integer; the wire says 3.0 is not an integer
// (protocol/README.md), and content must come back as sent, so a packer on this buffer
// keeps every double a float64 and every float a float32 (the specialisations below).
struct Buffer : msgpack::sbuffer {
  std::string str() const { return std::string(data(), size()); }
};
using Packer = msgpack::packer<Buffer>;

}  // namespace commserver

namespace msgpack {
MSGPACK_API_VERSION_NAMESPACE(v1) {
template <>
inline packer<commserver::Buffer>& packer<commserver::Buffer>::pack_double(double d) {
  union {
    double f;
    uint64_t i;
  } mem;
  mem.f = d;
  char buf[9];
  buf[0] = static_cast<char>(0xcbu);
  _msgpack_store64(&buf[1], mem.i);
  append_buffer(buf, 9);
  return *this;
}
template <>
inline packer<commserver::Buffer>& packer<commserver::Buffer>::pack_float(float d) {
  union {
    float f;
    uint32_t i;
  } mem;
  mem.f = d;
  char buf[5];
  buf[0] = static_cast<char>(0xcau);
  _msgpack_store32(&buf[1], mem.i);
  append_buffer(buf, 5);
  return *this;
}
}  // MSGPACK_API_VERSION_NAMESPACE(v1)
}  // namespace msgpack

namespace commserver {

inline constexpr std::size_t kDefaultMaxFrameBytes = 1u << 20;  // 1 MiB, server -> client cap

// --- errors ------------------------------------------------------------------------
// Error: base of every exception this library throws on purpose.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The server answered with an error (an error frame, or a failed control response):
// code() is the server's snake_case code, what programs should test.
class ServerError : public Error {
 public:
  ServerError(std::string code, std::string message);
  const std::string& code() const noexcept { return code_; }
  const std::string& message() const noexcept { return message_; }
  // Whether the server closes the connection after this code (protocol/README.md).
  bool fatal() const noexcept;

 private:
  std::string code_;
  std::string message_;
};

// The connection ended (code "connection_closed", as the Python client says).
class ConnectionClosed : public ServerError {
 public:
  ConnectionClosed() : ServerError("connection_closed", "the server closed the connection") {}
};

// The server's bytes broke the protocol (bad length, not msgpack, a frame we cannot
// read); code() is the wire code that names the fault (bad_frame, frame_too_large,
// not_msgpack, invalid_message).
class ProtocolError : public Error {
 public:
  ProtocolError(std::string code, const std::string& message)
      : Error(message), code_(std::move(code)) {}
  const std::string& code() const noexcept { return code_; }

 private:
  std::string code_;
};

// A blocking call waited longer than its client's timeout.
class TimeoutError : public Error {
 public:
  using Error::Error;
};

// --- framing -----------------------------------------------------------------------
// The whole frame of a payload: its 4-byte big-endian length, then the payload.
std::string frame(std::string_view payload);

// Incremental decoder: feed() bytes as they arrive, next() returns complete payloads.
// A length of 0 or above max_frame_bytes is refused as soon as its header is read
// (ProtocolError bad_frame / frame_too_large); after that every call throws it again.
class FrameDecoder {
 public:
  explicit FrameDecoder(std::size_t max_frame_bytes = kDefaultMaxFrameBytes)
      : max_(max_frame_bytes) {}
  void feed(const char* data, std::size_t size);
  std::optional<std::string> next();
  std::size_t buffered() const noexcept { return buffer_.size() - start_; }

 private:
  void check_header();
  std::size_t max_;
  std::string buffer_;
  std::size_t start_ = 0;  // where the first unread frame begins in buffer_
  std::optional<ProtocolError> failed_;
};

// --- values --------------------------------------------------------------------------
// An owned, read-only msgpack value (a control result, an event, a delivered content).
class Value {
 public:
  Value();  // nil
  Value(std::shared_ptr<const msgpack::object_handle> owner, const msgpack::object& object)
      : owner_(std::move(owner)), object_(object) {}
  // One msgpack value from its packed bytes (ProtocolError not_msgpack otherwise).
  static Value unpack(std::string_view packed);

  bool is_nil() const noexcept { return object_.type == msgpack::type::NIL; }
  bool is_map() const noexcept { return object_.type == msgpack::type::MAP; }
  bool is_array() const noexcept { return object_.type == msgpack::type::ARRAY; }
  bool is_string() const noexcept { return object_.type == msgpack::type::STR; }
  bool contains(std::string_view key) const;
  // A map's value by string key (std::out_of_range naming the key if absent).
  Value at(std::string_view key) const;
  // An array's item (std::out_of_range if past the end).
  Value item(std::size_t index) const;
  std::size_t size() const;  // items of an array, pairs of a map, else 0
  std::vector<std::string> keys() const;  // a map's string keys, in wire order
  // The value converted by msgpack-cxx (msgpack::type_error if it does not fit).
  template <class T>
  T as() const {
    return object_.as<T>();
  }
  // nullopt for nil, else as<T>().
  template <class T>
  std::optional<T> optional() const {
    if (is_nil()) return std::nullopt;
    return as<T>();
  }
  // A copy (16 bytes): safe on a temporary (v.at("k").object()); what it points to lives
  // as long as any Value of the same frame or result.
  msgpack::object object() const noexcept { return object_; }
  std::string packed() const;  // msgpack bytes of this value (re-packed)

 private:
  std::shared_ptr<const msgpack::object_handle> owner_;
  msgpack::object object_;
};

// Pack any value msgpack-cxx can pack (std::string, numbers, vectors, maps, ...); a
// double stays a float64 (see Buffer).  Build content by hand with a Packer on a Buffer.
template <class T>
std::string pack(const T& value) {
  Buffer buffer;
  msgpack::pack(buffer, value);
  return buffer.str();
}

// Named arguments (a control request's args, a radio model's params), in the order
// set: set("delay", 2).set("range", std::nullopt).  Values are packed when set.
class Args {
 public:
  template <class T>
  Args& set(std::string key, const T& value) {
    entries_.emplace_back(std::move(key), pack(value));
    return *this;
  }
  template <class T>
  Args& set(std::string key, const std::optional<T>& value) {
    if (value) return set(std::move(key), *value);
    return set_nil(std::move(key));
  }
  Args& set(std::string key, std::nullopt_t) { return set_nil(std::move(key)); }
  Args& set(std::string key, const char* value) { return set(std::move(key), std::string(value)); }
  Args& set_nil(std::string key);
  Args& set_packed(std::string key, std::string packed);  // already msgpack bytes
  Args& set_args(std::string key, const Args& nested);      // a nested map
  const std::vector<std::pair<std::string, std::string>>& entries() const noexcept {
    return entries_;
  }
  std::string packed() const;  // the map

 private:
  std::vector<std::pair<std::string, std::string>> entries_;
};

// --- geometry (environment tick and update) -------------------------------------------
struct Position {
  double x = 0, y = 0;
  std::optional<double> z;  // a 2-D position lies on the z = 0 plane
};

struct Distance {
  std::string a, b;
  std::optional<double> d;  // nullopt clears the pair's distance
};

// One obstruction row (radio v2): only the fields set are sent; none clears the link.
struct Obstruction {
  std::string a, b;
  std::optional<bool> blocked;
  std::optional<double> extra_loss_db;
  std::optional<bool> directed;
};

// What a tick or update carries; empty parts are left out of the frame.
struct Geometry {
  std::vector<Distance> distances;
  std::vector<std::pair<std::string, Position>> positions;  // sent in this order
  std::vector<Obstruction> obstructions;

  Geometry& position(std::string name, double x, double y) {
    positions.push_back({std::move(name), Position{x, y, std::nullopt}});
    return *this;
  }
  Geometry& position(std::string name, double x, double y, double z) {
    positions.push_back({std::move(name), Position{x, y, z}});
    return *this;
  }
  Geometry& distance(std::string a, std::string b, std::optional<double> d) {
    distances.push_back({std::move(a), std::move(b), d});
    return *this;
  }
  Geometry& obstruction(Obstruction row) {
    obstructions.push_back(std::move(row));
    return *this;
  }
  bool empty() const noexcept {
    return distances.empty() && positions.empty() && obstructions.empty();
  }
};

// --- frames: client -> server encoders (payloads; frame() adds the header) ------------
struct RobotHello {
  std::string name;
  int comm_type = 7;  // 1 broadcast, 2 point-to-point, 4 multicast
  bool step_markers = false;
  bool radio_metadata = false;  // sent only when true
  std::optional<std::string> token;
  std::optional<std::string> world;
};

namespace encode {
std::string robot_hello(const RobotHello& hello);
std::string hello(const std::optional<std::string>& token,
                  const std::optional<std::string>& world);  // environment and control
// packed_content: one msgpack value, sent byte for byte (std::invalid_argument if not).
std::string send_to(std::string_view to, std::string_view packed_content);
std::string send_group(std::string_view group, std::string_view packed_content);
std::string join(std::string_view group);
std::string leave(std::string_view group);
std::string ping(std::optional<std::int64_t> id);
std::string get_tx_queue();
std::string bye();
std::string tick(std::int64_t tick, const Geometry& geometry);
std::string update(const Geometry& geometry);
std::string request(std::int64_t id, std::string_view op, const Args& args);
}  // namespace encode

// --- frames: server -> client ----------------------------------------------------------
// One decoded server frame: its type and its map.
struct Frame {
  std::string type;
  Value map;
  std::string payload;  // the msgpack bytes, for fields kept byte for byte
};
// A payload as a frame (ProtocolError not_msgpack / invalid_message otherwise).
Frame decode(std::string payload);

struct Welcome {
  std::string name;      // robot endpoint only
  int comm_type = 0;     // robot endpoint only
  std::int64_t tick = 0;
  bool resumed = false;  // robot endpoint only
  std::string endpoint;  // environment and control endpoints
};

struct RadioDelay {
  std::int64_t base = 0, propagation = 0, jitter = 0;
  std::optional<std::int64_t> transmit;  // with the shared medium on
};

// How the radio made a copy (radio_metadata in hello); nullopt where a model did not
// compute a value.
struct Radio {
  std::optional<double> distance, path_loss_db, rx_power_dbm, snr_db;
  bool duplicate = false;
  std::optional<RadioDelay> delay;
};

struct Delivery {
  std::string kind;  // "p2p", "broadcast" or "multicast"
  std::string from;
  std::string to;    // your name (p2p), "broadcast", or the group
  std::int64_t sent_tick = 0, received_tick = 0;
  std::string content;         // exactly the msgpack bytes the sender sent
  std::optional<Radio> radio;  // only with radio_metadata (null before anyone asked)
  Value content_value() const { return Value::unpack(content); }
  template <class T>
  T content_as() const {
    return content_value().as<T>();
  }
};

struct StepMarker {
  std::int64_t tick = 0;  // every copy due by this tick came before
};

struct TickAck {
  std::int64_t tick = 0;
  std::int64_t delivered = 0;
};

struct TxQueue {
  std::int64_t tick = 0, messages = 0, bytes = 0, tx_bits_per_tick = 0, queue_messages = 0,
               queue_bytes = 0;
};

namespace decode_as {
Welcome welcome(const Frame& frame);
Delivery delivery(const Frame& frame);
StepMarker step_marker(const Frame& frame);
TickAck tick_ack(const Frame& frame);
TxQueue tx_queue(const Frame& frame);
ServerError error(const Frame& frame);
}  // namespace decode_as

}  // namespace commserver
