// Framing, encoders and decoders (protocol/README.md, robot.md, environment.md, control.md).
#include "commserver/wire.hpp"

#include <algorithm>
#include <cstring>
#include <set>

namespace commserver {

namespace {

// Codes after which the connection stays open (protocol/README.md, the error table).
const std::set<std::string>& non_fatal_codes() {
  static const std::set<std::string> codes{
      "invalid_message", "unknown_type",        "rate_limited", "too_many_groups",
      "tick_not_increasing", "invalid_args", "unknown_op",   "unknown_robot",
      "world_exists"};
  return codes;
}

void pack_str(Packer& packer, std::string_view text) {
  packer.pack_str(static_cast<uint32_t>(text.size()));
  packer.pack_str_body(text.data(), static_cast<uint32_t>(text.size()));
}

void raw(Buffer& buffer, std::string_view bytes) {
  buffer.write(bytes.data(), bytes.size());
}

std::string done(const Buffer& buffer) { return buffer.str(); }

// One msgpack value, whole (std::invalid_argument otherwise): content is sent as given.
void check_one_value(std::string_view packed, const char* what) {
  try {
    std::size_t offset = 0;
    msgpack::unpack(packed.data(), packed.size(), offset);
    if (offset == packed.size()) return;
  } catch (const std::exception&) {
  }
  throw std::invalid_argument(std::string(what) + " must be exactly one msgpack value");
}

void pack_position(Packer& packer, const Position& p) {
  packer.pack_array(p.z ? 3 : 2);
  packer.pack_double(p.x);
  packer.pack_double(p.y);
  if (p.z) packer.pack_double(*p.z);
}

void pack_obstruction(Packer& packer, const Obstruction& row) {
  uint32_t size = 2 + (row.blocked ? 1 : 0) + (row.extra_loss_db ? 1 : 0) + (row.directed ? 1 : 0);
  packer.pack_map(size);
  pack_str(packer, "a");
  pack_str(packer, row.a);
  pack_str(packer, "b");
  pack_str(packer, row.b);
  if (row.blocked) {
    pack_str(packer, "blocked");
    packer.pack(*row.blocked);
  }
  if (row.extra_loss_db) {
    pack_str(packer, "extra_loss_db");
    packer.pack_double(*row.extra_loss_db);
  }
  if (row.directed) {
    pack_str(packer, "directed");
    packer.pack(*row.directed);
  }
}

// The geometry's non-empty parts, as map entries (the caller counted them).
void pack_geometry(Packer& packer, const Geometry& g) {
  if (!g.distances.empty()) {
    pack_str(packer, "distances");
    packer.pack_array(static_cast<uint32_t>(g.distances.size()));
    for (const auto& row : g.distances) {
      packer.pack_array(3);
      pack_str(packer, row.a);
      pack_str(packer, row.b);
      if (row.d)
        packer.pack_double(*row.d);
      else
        packer.pack_nil();
    }
  }
  if (!g.positions.empty()) {
    pack_str(packer, "positions");
    packer.pack_map(static_cast<uint32_t>(g.positions.size()));
    for (const auto& [name, p] : g.positions) {
      pack_str(packer, name);
      pack_position(packer, p);
    }
  }
  if (!g.obstructions.empty()) {
    pack_str(packer, "obstructions");
    packer.pack_array(static_cast<uint32_t>(g.obstructions.size()));
    for (const auto& row : g.obstructions) pack_obstruction(packer, row);
  }
}

uint32_t geometry_entries(const Geometry& g) {
  return (g.distances.empty() ? 0 : 1) + (g.positions.empty() ? 0 : 1) +
         (g.obstructions.empty() ? 0 : 1);
}

// The byte range of each top-level value of a frame map, by key: how a deliver's content
// is kept byte for byte without re-packing it.
std::optional<std::pair<std::size_t, std::size_t>> value_range(std::string_view payload,
                                                               std::string_view key) {
  const auto* bytes = reinterpret_cast<const unsigned char*>(payload.data());
  std::size_t pairs = 0, offset = 0;
  if (payload.empty()) return std::nullopt;
  if ((bytes[0] & 0xf0) == 0x80) {
    pairs = bytes[0] & 0x0f;
    offset = 1;
  } else if (bytes[0] == 0xde && payload.size() >= 3) {
    pairs = (std::size_t(bytes[1]) << 8) | bytes[2];
    offset = 3;
  } else if (bytes[0] == 0xdf && payload.size() >= 5) {
    pairs = (std::size_t(bytes[1]) << 24) | (std::size_t(bytes[2]) << 16) |
            (std::size_t(bytes[3]) << 8) | bytes[4];
    offset = 5;
  } else {
    return std::nullopt;
  }
  for (std::size_t i = 0; i < pairs; ++i) {
    auto k = msgpack::unpack(payload.data(), payload.size(), offset);
    std::size_t start = offset;
    msgpack::unpack(payload.data(), payload.size(), offset);
    if (k.get().type == msgpack::type::STR &&
        std::string_view(k.get().via.str.ptr, k.get().via.str.size) == key)
      return std::make_pair(start, offset);
  }
  return std::nullopt;
}

// --- typed field reads: a wrong server frame is a ProtocolError naming the field -----
[[noreturn]] void bad_field(const Frame& f, std::string_view key, const char* want) {
  throw ProtocolError("invalid_message", "'" + std::string(key) + "' in the " + f.type +
                                             " frame must be " + want);
}

std::int64_t int_field(const Frame& f, std::string_view key) {
  if (!f.map.contains(key)) bad_field(f, key, "present");
  const Value value = f.map.at(key);  // held: object() refers into it
  const auto& o = value.object();
  if (o.type == msgpack::type::POSITIVE_INTEGER && o.via.u64 <= uint64_t(INT64_MAX))
    return static_cast<std::int64_t>(o.via.u64);
  if (o.type == msgpack::type::NEGATIVE_INTEGER) return o.via.i64;
  bad_field(f, key, "an integer");
}

std::optional<std::int64_t> opt_int(const Frame& f, const Value& v, std::string_view key) {
  if (!v.contains(key) || v.at(key).is_nil()) return std::nullopt;
  const Value value = v.at(key);  // held: object() refers into it
  const auto& o = value.object();
  if (o.type == msgpack::type::POSITIVE_INTEGER && o.via.u64 <= uint64_t(INT64_MAX))
    return static_cast<std::int64_t>(o.via.u64);
  if (o.type == msgpack::type::NEGATIVE_INTEGER) return o.via.i64;
  bad_field(f, key, "an integer or null");
}

std::optional<double> opt_number(const Frame& f, const Value& v, std::string_view key) {
  if (!v.contains(key) || v.at(key).is_nil()) return std::nullopt;
  const Value value = v.at(key);  // held: object() refers into it
  const auto& o = value.object();
  switch (o.type) {
    case msgpack::type::FLOAT32:
    case msgpack::type::FLOAT64:
      return o.via.f64;
    case msgpack::type::POSITIVE_INTEGER:
      return static_cast<double>(o.via.u64);
    case msgpack::type::NEGATIVE_INTEGER:
      return static_cast<double>(o.via.i64);
    default:
      bad_field(f, key, "a number or null");
  }
}

std::string str_field(const Frame& f, std::string_view key, bool required = true) {
  if (!f.map.contains(key)) {
    if (required) bad_field(f, key, "present");
    return {};
  }
  const Value v = f.map.at(key);
  if (!v.is_string()) bad_field(f, key, "a string");
  return v.as<std::string>();
}

bool bool_field(const Frame& f, const Value& v, std::string_view key) {
  if (!v.contains(key)) return false;
  const Value value = v.at(key);  // held: object() refers into it
  const auto& o = value.object();
  if (o.type != msgpack::type::BOOLEAN) bad_field(f, key, "true or false");
  return o.via.boolean;
}

}  // namespace

// --- errors --------------------------------------------------------------------------
ServerError::ServerError(std::string code, std::string message)
    : Error(code + ": " + message), code_(std::move(code)), message_(std::move(message)) {}

bool ServerError::fatal() const noexcept { return non_fatal_codes().count(code_) == 0; }

// --- framing ---------------------------------------------------------------------------
std::string frame(std::string_view payload) {
  if (payload.empty() || payload.size() > 0xffffffffu)
    throw std::invalid_argument("a frame's payload must be 1 to 2**32-1 bytes");
  std::string out(4 + payload.size(), '\0');
  auto n = static_cast<uint32_t>(payload.size());
  out[0] = static_cast<char>(n >> 24);
  out[1] = static_cast<char>(n >> 16);
  out[2] = static_cast<char>(n >> 8);
  out[3] = static_cast<char>(n);
  std::memcpy(&out[4], payload.data(), payload.size());
  return out;
}

void FrameDecoder::feed(const char* data, std::size_t size) {
  if (failed_) throw *failed_;
  buffer_.append(data, size);
  check_header();
}

void FrameDecoder::check_header() {
  if (buffer_.size() - start_ < 4) return;
  const auto* h = reinterpret_cast<const unsigned char*>(buffer_.data() + start_);
  uint32_t n = (uint32_t(h[0]) << 24) | (uint32_t(h[1]) << 16) | (uint32_t(h[2]) << 8) | h[3];
  if (n == 0)
    failed_ = ProtocolError("bad_frame", "frame length 0: a frame holds one msgpack map");
  else if (n > max_)
    failed_ = ProtocolError("frame_too_large", "frame of " + std::to_string(n) +
                                                   " bytes exceeds the limit of " +
                                                   std::to_string(max_) + " bytes");
  if (failed_) {
    buffer_.clear();
    start_ = 0;
    throw *failed_;
  }
}

std::optional<std::string> FrameDecoder::next() {
  if (failed_) throw *failed_;
  if (buffer_.size() - start_ < 4) return std::nullopt;
  check_header();
  const auto* h = reinterpret_cast<const unsigned char*>(buffer_.data() + start_);
  std::size_t n = (std::size_t(h[0]) << 24) | (std::size_t(h[1]) << 16) |
                  (std::size_t(h[2]) << 8) | h[3];
  if (buffer_.size() - start_ < 4 + n) return std::nullopt;
  std::string payload = buffer_.substr(start_ + 4, n);
  start_ += 4 + n;
  if (start_ == buffer_.size()) {
    buffer_.clear();
    start_ = 0;
  } else if (start_ > (1u << 16) && start_ * 2 > buffer_.size()) {
    buffer_.erase(0, start_);  // keep the buffer from growing with what was read
    start_ = 0;
  }
  check_header();  // the next frame's header, if it is here already
  return payload;
}

// --- values ----------------------------------------------------------------------------
Value::Value() { object_.type = msgpack::type::NIL; }

Value Value::unpack(std::string_view packed) {
  try {
    std::size_t offset = 0;
    auto handle = std::make_shared<msgpack::object_handle>(
        msgpack::unpack(packed.data(), packed.size(), offset));
    if (offset != packed.size())
      throw ProtocolError("not_msgpack", "bytes follow the end of the msgpack value");
    msgpack::object object = handle->get();
    return Value(std::move(handle), object);
  } catch (const ProtocolError&) {
    throw;
  } catch (const std::exception& exc) {
    throw ProtocolError("not_msgpack", std::string("not one msgpack value: ") + exc.what());
  }
}

bool Value::contains(std::string_view key) const {
  if (!is_map()) return false;
  for (uint32_t i = 0; i < object_.via.map.size; ++i) {
    const auto& k = object_.via.map.ptr[i].key;
    if (k.type == msgpack::type::STR && std::string_view(k.via.str.ptr, k.via.str.size) == key)
      return true;
  }
  return false;
}

Value Value::at(std::string_view key) const {
  if (is_map()) {
    for (uint32_t i = 0; i < object_.via.map.size; ++i) {
      const auto& kv = object_.via.map.ptr[i];
      if (kv.key.type == msgpack::type::STR &&
          std::string_view(kv.key.via.str.ptr, kv.key.via.str.size) == key)
        return Value(owner_, kv.val);
    }
  }
  throw std::out_of_range("no key '" + std::string(key) + "' in this value");
}

Value Value::item(std::size_t index) const {
  if (!is_array() || index >= object_.via.array.size)
    throw std::out_of_range("no item " + std::to_string(index) + " in this value");
  return Value(owner_, object_.via.array.ptr[index]);
}

std::size_t Value::size() const {
  if (is_array()) return object_.via.array.size;
  if (is_map()) return object_.via.map.size;
  return 0;
}

std::vector<std::string> Value::keys() const {
  std::vector<std::string> out;
  if (!is_map()) return out;
  for (uint32_t i = 0; i < object_.via.map.size; ++i) {
    const auto& k = object_.via.map.ptr[i].key;
    if (k.type == msgpack::type::STR) out.emplace_back(k.via.str.ptr, k.via.str.size);
  }
  return out;
}

std::string Value::packed() const {
  Buffer buffer;
  msgpack::pack(buffer, object_);
  return done(buffer);
}

Args& Args::set_nil(std::string key) {
  entries_.emplace_back(std::move(key), std::string("\xc0", 1));
  return *this;
}

Args& Args::set_packed(std::string key, std::string packed) {
  check_one_value(packed, "a packed argument");
  entries_.emplace_back(std::move(key), std::move(packed));
  return *this;
}

Args& Args::set_args(std::string key, const Args& nested) {
  entries_.emplace_back(std::move(key), nested.packed());
  return *this;
}

std::string Args::packed() const {
  Buffer buffer;
  Packer packer(buffer);
  packer.pack_map(static_cast<uint32_t>(entries_.size()));
  for (const auto& [key, value] : entries_) {
    pack_str(packer, key);
    raw(buffer, value);
  }
  return done(buffer);
}

// --- encoders --------------------------------------------------------------------------
namespace encode {

std::string robot_hello(const RobotHello& h) {
  Buffer buffer;
  Packer packer(buffer);
  packer.pack_map(4 + (h.radio_metadata ? 1 : 0) + (h.token ? 1 : 0) + (h.world ? 1 : 0));
  pack_str(packer, "type");
  pack_str(packer, "hello");
  pack_str(packer, "name");
  pack_str(packer, h.name);
  pack_str(packer, "comm_type");
  packer.pack(h.comm_type);
  pack_str(packer, "step_markers");
  packer.pack(h.step_markers);
  if (h.radio_metadata) {
    pack_str(packer, "radio_metadata");
    packer.pack_true();
  }
  if (h.token) {
    pack_str(packer, "token");
    pack_str(packer, *h.token);
  }
  if (h.world) {
    pack_str(packer, "world");
    pack_str(packer, *h.world);
  }
  return done(buffer);
}

std::string hello(const std::optional<std::string>& token,
                  const std::optional<std::string>& world) {
  Buffer buffer;
  Packer packer(buffer);
  packer.pack_map(1 + (token ? 1 : 0) + (world ? 1 : 0));
  pack_str(packer, "type");
  pack_str(packer, "hello");
  if (token) {
    pack_str(packer, "token");
    pack_str(packer, *token);
  }
  if (world) {
    pack_str(packer, "world");
    pack_str(packer, *world);
  }
  return done(buffer);
}

namespace {
std::string send_frame(std::string_view key, std::string_view address, std::string_view content) {
  check_one_value(content, "content");
  Buffer buffer;
  Packer packer(buffer);
  packer.pack_map(3);
  pack_str(packer, "type");
  pack_str(packer, "send");
  pack_str(packer, key);
  pack_str(packer, address);
  pack_str(packer, "content");
  raw(buffer, content);
  return done(buffer);
}

std::string typed(std::string_view type) {
  Buffer buffer;
  Packer packer(buffer);
  packer.pack_map(1);
  pack_str(packer, "type");
  pack_str(packer, type);
  return done(buffer);
}

std::string group_frame(std::string_view type, std::string_view group) {
  Buffer buffer;
  Packer packer(buffer);
  packer.pack_map(2);
  pack_str(packer, "type");
  pack_str(packer, type);
  pack_str(packer, "group");
  pack_str(packer, group);
  return done(buffer);
}
}  // namespace

std::string send_to(std::string_view to, std::string_view packed_content) {
  return send_frame("to", to, packed_content);
}

std::string send_group(std::string_view group, std::string_view packed_content) {
  return send_frame("group", group, packed_content);
}

std::string join(std::string_view group) { return group_frame("join", group); }
std::string leave(std::string_view group) { return group_frame("leave", group); }

std::string ping(std::optional<std::int64_t> id) {
  if (!id) return typed("ping");
  Buffer buffer;
  Packer packer(buffer);
  packer.pack_map(2);
  pack_str(packer, "type");
  pack_str(packer, "ping");
  pack_str(packer, "id");
  packer.pack(*id);
  return done(buffer);
}

std::string get_tx_queue() { return typed("get_tx_queue"); }
std::string bye() { return typed("bye"); }

std::string tick(std::int64_t tick, const Geometry& geometry) {
  Buffer buffer;
  Packer packer(buffer);
  packer.pack_map(2 + geometry_entries(geometry));
  pack_str(packer, "type");
  pack_str(packer, "tick");
  pack_str(packer, "tick");
  packer.pack(tick);
  pack_geometry(packer, geometry);
  return done(buffer);
}

std::string update(const Geometry& geometry) {
  Buffer buffer;
  Packer packer(buffer);
  packer.pack_map(1 + geometry_entries(geometry));
  pack_str(packer, "type");
  pack_str(packer, "update");
  pack_geometry(packer, geometry);
  return done(buffer);
}

std::string request(std::int64_t id, std::string_view op, const Args& args) {
  Buffer buffer;
  Packer packer(buffer);
  packer.pack_map(4);
  pack_str(packer, "type");
  pack_str(packer, "request");
  pack_str(packer, "id");
  packer.pack(id);
  pack_str(packer, "op");
  pack_str(packer, op);
  pack_str(packer, "args");
  raw(buffer, args.packed());
  return done(buffer);
}

}  // namespace encode

// --- decoders --------------------------------------------------------------------------
Frame decode(std::string payload) {
  Value map = Value::unpack(payload);
  if (!map.is_map()) throw ProtocolError("not_msgpack", "a frame must be a msgpack map");
  for (uint32_t i = 0; i < map.object().via.map.size; ++i)
    if (map.object().via.map.ptr[i].key.type != msgpack::type::STR)
      throw ProtocolError("not_msgpack", "a frame's own keys must be strings");
  if (!map.contains("type") || !map.at("type").is_string())
    throw ProtocolError("invalid_message", "a frame must have a string 'type'");
  Frame f;
  f.type = map.at("type").as<std::string>();
  f.map = std::move(map);
  f.payload = std::move(payload);
  return f;
}

namespace decode_as {

Welcome welcome(const Frame& f) {
  Welcome w;
  w.tick = int_field(f, "tick");
  w.name = str_field(f, "name", false);
  w.endpoint = str_field(f, "endpoint", false);
  if (f.map.contains("comm_type")) w.comm_type = static_cast<int>(int_field(f, "comm_type"));
  w.resumed = bool_field(f, f.map, "resumed");
  return w;
}

Delivery delivery(const Frame& f) {
  Delivery d;
  d.kind = str_field(f, "kind");
  d.from = str_field(f, "from");
  d.to = str_field(f, "to");
  d.sent_tick = int_field(f, "sent_tick");
  d.received_tick = int_field(f, "received_tick");
  auto range = value_range(f.payload, "content");
  d.content = range ? f.payload.substr(range->first, range->second - range->first)
                    : std::string("\xc0", 1);
  if (f.map.contains("radio") && !f.map.at("radio").is_nil()) {
    const Value r = f.map.at("radio");
    if (!r.is_map()) bad_field(f, "radio", "a map or null");
    Radio radio;
    radio.distance = opt_number(f, r, "distance");
    radio.path_loss_db = opt_number(f, r, "path_loss_db");
    radio.rx_power_dbm = opt_number(f, r, "rx_power_dbm");
    radio.snr_db = opt_number(f, r, "snr_db");
    radio.duplicate = bool_field(f, r, "duplicate");
    if (r.contains("delay") && r.at("delay").is_map()) {
      const Value dl = r.at("delay");
      RadioDelay delay;
      delay.base = opt_int(f, dl, "base").value_or(0);
      delay.propagation = opt_int(f, dl, "propagation").value_or(0);
      delay.jitter = opt_int(f, dl, "jitter").value_or(0);
      delay.transmit = opt_int(f, dl, "transmit");
      radio.delay = delay;
    }
    d.radio = radio;
  }
  return d;
}

StepMarker step_marker(const Frame& f) { return StepMarker{int_field(f, "tick")}; }

TickAck tick_ack(const Frame& f) { return TickAck{int_field(f, "tick"), int_field(f, "delivered")}; }

TxQueue tx_queue(const Frame& f) {
  return TxQueue{int_field(f, "tick"),           int_field(f, "messages"),
                 int_field(f, "bytes"),          int_field(f, "tx_bits_per_tick"),
                 int_field(f, "queue_messages"), int_field(f, "queue_bytes")};
}

ServerError error(const Frame& f) {
  return ServerError(str_field(f, "code"), str_field(f, "message", false));
}

}  // namespace decode_as

}  // namespace commserver
