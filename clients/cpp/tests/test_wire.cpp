// Framing and codec, byte for byte against protocol/golden/*.bin (the files the Python
// codec writes: scripts/gen_golden.py, tests/cpp/test_golden_frames.py).
//   test_wire GOLDEN_DIR
#include <climits>
#include <cstdint>
#include <dirent.h>
#include <fstream>
#include <functional>
#include <iostream>
#include <iterator>
#include <set>
#include <sstream>
#include <string>

#include "commserver/commserver.hpp"

using namespace commserver;

namespace {

int failures = 0;
std::string golden_dir;
std::set<std::string> covered;

#define CHECK(cond)                                                                   \
  do {                                                                                \
    if (!(cond)) {                                                                    \
      ++failures;                                                                     \
      std::cerr << __FILE__ << ":" << __LINE__ << ": CHECK failed: " #cond << "\n"; \
    }                                                                                 \
  } while (0)

std::string hex(const std::string& bytes) {
  std::ostringstream out;
  for (unsigned char c : bytes) out << "0123456789abcdef"[c >> 4] << "0123456789abcdef"[c & 15];
  return out.str();
}

std::string golden(const std::string& name) {
  covered.insert(name + ".bin");
  std::ifstream in(golden_dir + "/" + name + ".bin", std::ios::binary);
  if (!in) {
    ++failures;
    std::cerr << "missing golden file " << name << ".bin\n";
    return {};
  }
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// A client -> server frame: our encoder writes the golden bytes exactly.
void encodes(const std::string& name, const std::string& payload) {
  std::string want = golden(name), got = frame(payload);
  if (got != want) {
    ++failures;
    std::cerr << name << ": encoded\n  " << hex(got) << "\nwant\n  " << hex(want) << "\n";
  }
}

// A server -> client frame, through the frame decoder one byte at a time.
Frame decoded(const std::string& name) {
  std::string data = golden(name);
  FrameDecoder decoder;
  std::optional<std::string> payload;
  for (std::size_t i = 0; i < data.size(); ++i) {
    CHECK(!payload);  // no frame before its last byte
    decoder.feed(&data[i], 1);
    if (auto p = decoder.next()) payload = std::move(p);
  }
  CHECK(payload.has_value());
  CHECK(decoder.buffered() == 0);
  return decode(payload.value_or(std::string("\x80", 1)));
}

// The content of send_content_kinds and deliver_radio, packed by msgpack-cxx directly.
std::string content_kinds() {
  Buffer buffer;  // a plain msgpack::sbuffer would pack 1.0 as the integer 1
  Packer p(buffer);
  p.pack_map(13);
  p.pack(std::string("i")).pack(-1);
  p.pack(std::string("i8")).pack(-100);
  p.pack(std::string("i64")).pack(std::int64_t(INT64_MIN));
  p.pack(std::string("u8")).pack(200);
  p.pack(std::string("u16")).pack(300);
  p.pack(std::string("u64")).pack(std::uint64_t(UINT64_MAX));
  p.pack(std::string("f")).pack(1.0);
  p.pack(std::string("nil")).pack_nil();
  p.pack(std::string("t")).pack(true);
  p.pack(std::string("bin")).pack_bin(2).pack_bin_body("\x00\xff", 2);
  p.pack(std::string("s40")).pack(std::string(40, 'x'));
  p.pack(std::string("utf8")).pack(std::string("h\xc3\xa9"));
  p.pack(1).pack(std::string("an integer key"));
  return std::string(buffer.data(), buffer.size());
}

void robot_frames() {
  RobotHello hello;
  hello.name = "scout-1";
  hello.comm_type = 3;
  hello.step_markers = true;
  hello.radio_metadata = true;
  hello.token = "s3cret";
  hello.world = "env-7";
  encodes("robot_hello", encode::robot_hello(hello));
  RobotHello minimal;
  minimal.name = "r1";
  encodes("robot_hello_minimal", encode::robot_hello(minimal));
  std::map<std::string, std::vector<double>> pose{{"pose", {1.5, 2.0}}};
  encodes("send_broadcast", encode::send_to("broadcast", pack(pose)));
  encodes("send_p2p", encode::send_to("scout-2", pack(std::string("hello"))));
  encodes("send_group", encode::send_group("team-a", pack(std::vector<int>{1, 2, 3})));
  encodes("send_content_kinds", encode::send_to("scout-2", content_kinds()));
  encodes("join", encode::join("team-a"));
  encodes("leave", encode::leave("team-a"));
  encodes("ping", encode::ping(17));
  encodes("get_tx_queue", encode::get_tx_queue());
  encodes("bye", encode::bye());

  bool refused = false;
  try {
    encode::send_to("x", std::string("\x92\x01", 2));  // an array of 2 holding 1 item
  } catch (const std::invalid_argument&) {
    refused = true;
  }
  CHECK(refused);
}

void robot_answers() {
  Welcome w = decode_as::welcome(decoded("robot_welcome"));
  CHECK(w.name == "scout-1" && w.comm_type == 3 && w.tick == 42 && !w.resumed);

  Frame f = decoded("deliver");
  CHECK(f.type == "deliver");
  Delivery d = decode_as::delivery(f);
  CHECK(d.kind == "broadcast" && d.from == "scout-2" && d.to == "broadcast");
  CHECK(d.sent_tick == 40 && d.received_tick == 42);
  CHECK(d.content_value().at("pose").item(1).as<double>() == 2.0);
  CHECK(!d.radio);

  Delivery r = decode_as::delivery(decoded("deliver_radio"));
  CHECK(r.kind == "p2p" && r.to == "scout-1" && r.received_tick == 43);
  CHECK(r.content == content_kinds());  // byte for byte, never re-packed
  CHECK(r.radio.has_value());
  if (r.radio) {
    CHECK(r.radio->distance == 10.0 && r.radio->path_loss_db == 60.0);
    CHECK(r.radio->rx_power_dbm == -40.0 && !r.radio->snr_db && !r.radio->duplicate);
    CHECK(r.radio->delay && r.radio->delay->base == 2 && r.radio->delay->propagation == 1);
    CHECK(r.radio->delay && r.radio->delay->jitter == -1 && r.radio->delay->transmit == 1);
  }
  CHECK(r.content_value().at("u64").as<std::uint64_t>() == UINT64_MAX);
  CHECK(r.content_value().at("i64").as<std::int64_t>() == INT64_MIN);

  Delivery n = decode_as::delivery(decoded("deliver_radio_null"));
  CHECK(n.kind == "multicast" && n.to == "team-a" && !n.radio && n.content_value().is_nil());

  CHECK(decode_as::step_marker(decoded("tick_marker")).tick == 43);
  CHECK(decoded("joined").map.at("group").as<std::string>() == "team-a");
  CHECK(decoded("left").map.at("group").as<std::string>() == "team-a");
  CHECK(decoded("pong").map.at("id").as<int>() == 17);
  TxQueue q = decode_as::tx_queue(decoded("tx_queue"));
  CHECK(q.tick == 42 && q.messages == 3 && q.bytes == 102 && q.tx_bits_per_tick == 800);
  CHECK(q.queue_messages == 64 && q.queue_bytes == 0);
  ServerError e = decode_as::error(decoded("robot_error"));
  CHECK(e.code() == "rate_limited" && !e.fatal());
}

void environment_frames() {
  encodes("environment_hello", encode::hello(std::string("env-secret"), std::string("env-7")));
  encodes("environment_hello_minimal", encode::hello(std::nullopt, std::nullopt));
  Geometry g;
  g.distance("r1", "r2", 4.5).distance("r1", "r3", std::nullopt);
  g.position("r4", 0.0, 1.0).position("r5", 3.0, 4.0, 1.5);
  g.obstruction({"r1", "r2", true, std::nullopt, std::nullopt});
  g.obstruction({"r1", "r3", std::nullopt, 12.5, true});
  g.obstruction({"r1", "r4", std::nullopt, std::nullopt, std::nullopt});
  encodes("tick", encode::tick(12, g));
  encodes("tick_bare", encode::tick(1, Geometry{}));
  encodes("update", encode::update(Geometry().position("r1", 1, 1)));

  Welcome w = decode_as::welcome(decoded("environment_welcome"));
  CHECK(w.tick == 11 && w.endpoint == "environment");
  TickAck a = decode_as::tick_ack(decoded("tick_ack"));
  CHECK(a.tick == 12 && a.delivered == 37);
  CHECK(decoded("update_ack").type == "update_ack");
  ServerError e = decode_as::error(decoded("environment_error"));
  CHECK(e.code() == "tick_not_increasing" && !e.fatal());
  CHECK(e.message() == "tick 12 is not greater than the current tick 12");
}

void control_frames() {
  encodes("control_hello", encode::hello(std::string("ctl-secret"), std::nullopt));
  encodes("request_set_delay", encode::request(1, "set_delay", Args().set("delay", 2)));
  encodes("request_get_system", encode::request(2, "get_system", Args()));
  encodes("request_set_range_unset",
          encode::request(3, "set_range", Args().set("range", std::optional<double>())));

  CHECK(decode_as::welcome(decoded("control_welcome")).endpoint == "control");
  Frame ok = decoded("response_ok");
  CHECK(ok.map.at("id").as<int>() == 1 && ok.map.at("ok").as<bool>());
  Value result = ok.map.at("result");
  CHECK(result.at("link_enabled").as<bool>() && result.at("range").is_nil());
  CHECK(result.at("delay").as<int>() == 2 && result.keys().size() == 5);
  Frame bad = decoded("response_error");
  CHECK(bad.map.at("id").as<std::string>() == "q2" && !bad.map.at("ok").as<bool>());
  CHECK(bad.map.at("error").at("code").as<std::string>() == "unknown_robot");
  Value event = decoded("event").map.at("event");
  CHECK(event.at("kind").as<std::string>() == "robot" && event.at("tick").as<int>() == 42);
}

void framing() {
  // Two frames in one read, then one split in its header.
  std::string two = golden("bye") + golden("ping");
  FrameDecoder decoder;
  decoder.feed(two.data(), two.size());
  auto first = decoder.next(), second = decoder.next();
  CHECK(first && second && !decoder.next());
  CHECK(first && decode(*first).type == "bye");
  CHECK(second && decode(*second).type == "ping");

  auto refused = [](const std::string& bytes, std::size_t max, const char* code) {
    FrameDecoder d(max);
    try {
      d.feed(bytes.data(), bytes.size());
      d.next();
    } catch (const ProtocolError& e) {
      if (e.code() != code) return false;
      try {  // and every later call fails the same way
        d.feed("x", 1);
      } catch (const ProtocolError& again) {
        return again.code() == code;
      }
    }
    return false;
  };
  CHECK(refused(std::string("\0\0\0\0", 4), 1 << 20, "bad_frame"));
  // Refused on its header alone, before any of the body arrives.
  CHECK(refused(std::string("\0\x10\0\x01", 4), 1 << 20, "frame_too_large"));
  CHECK(refused(std::string("\0\0\0\x0b", 4), 10, "frame_too_large"));

  bool not_map = false;
  try {
    decode(pack(std::vector<int>{1}));
  } catch (const ProtocolError& e) {
    not_map = e.code() == "not_msgpack";
  }
  CHECK(not_map);
  bool no_type = false;
  try {
    decode(pack(std::map<std::string, int>{{"tick", 1}}));
  } catch (const ProtocolError& e) {
    no_type = e.code() == "invalid_message";
  }
  CHECK(no_type);
  bool truncated = false;
  try {
    decode(std::string("\x81\xa4type", 6));
  } catch (const ProtocolError& e) {
    truncated = e.code() == "not_msgpack";
  }
  CHECK(truncated);
  CHECK(ServerError("name_in_use", "x").fatal() && !ServerError("invalid_args", "x").fatal());
}

// Every golden file is checked above: a new one fails here until a case covers it.
void every_file_covered() {
  DIR* dir = opendir(golden_dir.c_str());
  CHECK(dir != nullptr);
  if (dir == nullptr) return;
  int files = 0;
  while (dirent* entry = readdir(dir)) {
    std::string name = entry->d_name;
    if (name.size() < 4 || name.substr(name.size() - 4) != ".bin") continue;
    ++files;
    if (!covered.count(name)) {
      ++failures;
      std::cerr << "golden file " << name << " is not covered by test_wire.cpp\n";
    }
  }
  closedir(dir);
  CHECK(files == static_cast<int>(covered.size()));
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: test_wire GOLDEN_DIR\n";
    return 2;
  }
  golden_dir = argv[1];
  for (auto* test : {robot_frames, robot_answers, environment_frames, control_frames, framing}) {
    try {
      test();
    } catch (const std::exception& exc) {
      ++failures;
      std::cerr << "unexpected exception: " << exc.what() << "\n";
    }
  }
  every_file_covered();
  std::cout << covered.size() << " golden files checked, " << failures << " failures\n";
  return failures == 0 ? 0 : 1;
}
