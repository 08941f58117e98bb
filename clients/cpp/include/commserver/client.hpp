// commserver clients over POSIX TCP sockets: RobotClient, EnvironmentClient, ControlClient.
//
// Two ways to drive each one, freely mixed:
//  - blocking: connect(), ping(), tick(), request(), receive(), until_tick() wait (up to
//    Options::timeout, then TimeoutError) and throw ServerError with the server's code;
//  - non-blocking, for a simulator's step loop without threads: put fd() in your own
//    poll/select set (POLLIN, plus POLLOUT while wants_write()), call poll() when it is
//    ready (or once per step), then take what arrived with try_receive(), try_ack(),
//    try_response(), try_event().  poll() never blocks.
// Sends (send, broadcast, multicast, send_tick, send_request) never block either: what the
// kernel does not take at once waits in the client and goes out on later calls.
#pragma once

#include <chrono>
#include <cstdint>
#include <deque>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "commserver/wire.hpp"

namespace commserver {

// Where to connect.  Unset fields come from the variables `commserver serve` reads
// (COMMSERVER_<ENDPOINT>_HOST, _PORT, _TOKEN), then the defaults, as in the Python client.
struct Options {
  std::string host;   // "" -> $COMMSERVER_<ENDPOINT>_HOST or 127.0.0.1
  uint16_t port = 0;  // 0 -> $COMMSERVER_<ENDPOINT>_PORT or the endpoint's default port
  std::optional<std::string> token;  // nullopt -> $COMMSERVER_<ENDPOINT>_TOKEN if set
  std::optional<std::string> world;  // nullopt -> the server's "default"
  std::chrono::milliseconds timeout{30000};  // for every blocking call
  std::size_t max_frame_bytes = kDefaultMaxFrameBytes;
};

// One TCP connection with framing: the part every client shares.
class Connection {
 public:
  Connection(const Connection&) = delete;
  Connection& operator=(const Connection&) = delete;
  virtual ~Connection();

  int fd() const noexcept { return fd_; }
  bool is_open() const noexcept { return fd_ >= 0 && !closed_; }
  bool wants_write() const noexcept { return out_.size() > out_start_; }
  // Write what the socket takes and read what it holds, without blocking.
  void poll();
  // Block until every queued byte was written (TimeoutError after the timeout).
  void flush();
  // Close the socket (idempotent); later blocking calls throw ConnectionClosed.
  void close();
  // Cut the connection with a reset, no goodbye (what a crashed robot does).
  void abort();
  const std::string& host() const noexcept { return host_; }
  uint16_t port() const noexcept { return port_; }

 protected:
  Connection(const char* endpoint, uint16_t default_port, Options options);
  void open_socket();
  void send_payload(const std::string& payload);
  // Run I/O until done() holds; TimeoutError after the timeout.  done() is also
  // checked once the connection has closed, so it must look at the closing error too.
  template <class Done>
  void wait(Done done) {
    auto deadline = std::chrono::steady_clock::now() + options_.timeout;
    while (!done()) {
      if (closed_) throw ConnectionClosed();
      wait_io(deadline);
    }
  }
  void wait_io(std::chrono::steady_clock::time_point deadline);
  virtual void on_frame(Frame frame) = 0;
  virtual void on_closed() = 0;
  Options options_;
  std::string host_;
  uint16_t port_ = 0;
  bool closed_ = false;  // the peer closed, or a read or write failed

 private:
  void read_available();
  void write_available();
  void mark_closed();
  int fd_ = -1;
  FrameDecoder decoder_;
  std::string out_;
  std::size_t out_start_ = 0;
};

using Event = std::variant<Delivery, StepMarker>;

// A robot: RobotClient r("r1", 7, {.port = 7100}); r.connect(); r.broadcast("hi");
struct RobotSettings {
  bool step_markers = false;    // a StepMarker after each tick's deliveries
  bool radio_metadata = false;  // Delivery::radio filled in (radio v2)
};

class RobotClient : public Connection {
 public:
  using Settings = RobotSettings;
  RobotClient(std::string name, int comm_type = 7, Options options = {}, Settings settings = {});
  // Open the connection and register (hello/welcome); ServerError on a refusal.
  const Welcome& connect();
  const Welcome& welcome() const noexcept { return welcome_; }
  const std::string& name() const noexcept { return hello_.name; }

  // Point-to-point to a robot, or "broadcast"; content is packed by msgpack-cxx.
  template <class T>
  void send(std::string_view to, const T& content) {
    send_packed(to, pack(content));
  }
  void send(std::string_view to, const char* content) { send(to, std::string(content)); }
  template <class T>
  void broadcast(const T& content) {
    send("broadcast", content);
  }
  template <class T>
  void multicast(std::string_view group, const T& content) {
    multicast_packed(group, pack(content));
  }
  void multicast(std::string_view group, const char* content) {
    multicast(group, std::string(content));
  }
  // Content already packed: exactly one msgpack value, sent byte for byte.
  void send_packed(std::string_view to, std::string_view packed_content);
  void multicast_packed(std::string_view group, std::string_view packed_content);

  void join(std::string_view group);   // returns once the server confirmed
  void leave(std::string_view group);  // likewise
  void ping();  // returns once the server handled every frame sent before
  TxQueue tx_queue();
  void bye();  // tell the server we leave, then close

  // Blocking: the next delivery or step marker (a server error is thrown).
  Event receive();
  // The deliveries before the marker of `tick` (needs step_markers): a later marker also
  // ends the wait (the server skips a marker its outbox cannot take).
  std::vector<Delivery> until_tick(std::int64_t tick);
  // Non-blocking: poll(), then the next delivery or marker if one has arrived.
  std::optional<Event> try_receive();
  std::size_t waiting() const noexcept;  // deliveries and markers ready to be taken

 private:
  using Reply = std::variant<Frame, ServerError>;
  using Item = std::variant<Delivery, StepMarker, ServerError>;
  void on_frame(Frame frame) override;
  void on_closed() override;
  Frame request(const std::string& payload, const char* answer);
  std::optional<Event> take_event();
  RobotHello hello_;
  Welcome welcome_;
  std::deque<Reply> replies_;
  std::deque<Item> events_;
  int awaiting_reply_ = 0;
  std::int64_t ping_id_ = 0;
};

// The environment: env.connect(); env.tick(1, Geometry().position("r1", 0, 0));
class EnvironmentClient : public Connection {
 public:
  explicit EnvironmentClient(Options options = {});
  const Welcome& connect();
  const Welcome& welcome() const noexcept { return welcome_; }
  // Advance to `tick`; returns once its deliveries were handed to the robots.
  TickAck tick(std::int64_t tick, const Geometry& geometry = {});
  void update(const Geometry& geometry);  // geometry only; returns once applied
  // Non-blocking: send a tick now, take its ack later with try_ack() (acks come in order).
  void send_tick(std::int64_t tick, const Geometry& geometry = {});
  // poll(), then the oldest unanswered tick's ack if it came (its error is thrown).
  std::optional<TickAck> try_ack();
  std::size_t unanswered() const noexcept { return unanswered_; }

 private:
  using Reply = std::variant<Frame, ServerError>;
  void on_frame(Frame frame) override;
  void on_closed() override;
  Frame next_reply();
  Welcome welcome_;
  std::deque<Reply> replies_;
  std::size_t unanswered_ = 0;  // ticks and updates sent, not yet answered
};

// The scope of a radio op: set_radio("ramp", params, Where::pair("a", "b")).
struct Where {
  static Where system() { return {}; }
  static Where robot(std::string name) { return {"robot_", {{"name", std::move(name)}}}; }
  static Where pair(std::string a, std::string b) {
    return {"pair_", {{"robot1", std::move(a)}, {"robot2", std::move(b)}}};
  }
  static Where link(std::string sender, std::string receiver) {
    return {"link_", {{"sender", std::move(sender)}, {"receiver", std::move(receiver)}}};
  }
  std::string prefix;
  std::vector<std::pair<std::string, std::string>> names;
};

// A control panel: every op of the Python ControlClient, typed as it types them; a failed
// op throws ServerError with the response's code.
class ControlClient : public Connection {
 public:
  explicit ControlClient(Options options = {});
  const Welcome& connect();
  const Welcome& welcome() const noexcept { return welcome_; }

  // Any op by name (blocking) and its result.
  Value request(std::string_view op, const Args& args = {});
  // Non-blocking: send a request, get its id; try_response(id) polls and returns the
  // result once it came (a failed op is thrown).
  std::int64_t send_request(std::string_view op, const Args& args = {});
  std::optional<Value> try_response(std::int64_t id);
  Value wait_response(std::int64_t id);

  // system
  Value startup_all_links();
  Value shutdown_all_links();
  Value set_range(std::optional<double> range);
  Value set_delay(std::int64_t delay);
  Value set_delivery_prob(std::optional<double> prob);
  Value get_system();
  // robots
  Value startup_send_link(const std::string& name);
  Value shutdown_send_link(const std::string& name);
  Value startup_receive_link(const std::string& name);
  Value shutdown_receive_link(const std::string& name);
  Value enable_broadcast(const std::string& name);
  Value disable_broadcast(const std::string& name);
  Value enable_p2p(const std::string& name);
  Value disable_p2p(const std::string& name);
  Value enable_multicast(const std::string& name);
  Value disable_multicast(const std::string& name);
  Value set_robot_range(const std::string& name, std::optional<double> range);
  Value get_robot(const std::string& name);
  bool is_robot_exist(const std::string& name);
  std::vector<std::string> list_robots();
  void remove_robot(const std::string& name);
  // pairs
  Value set_robot_delay(const std::string& robot1, const std::string& robot2,
                        std::optional<std::int64_t> delay);
  std::optional<std::int64_t> get_robot_delay(const std::string& robot1,
                                              const std::string& robot2);
  Value set_robot_delivery_prob(const std::string& robot1, const std::string& robot2,
                                std::optional<double> prob);
  std::optional<double> get_robot_delivery_prob(const std::string& robot1,
                                                const std::string& robot2);
  // groups, stats, config, worlds
  std::map<std::string, std::vector<std::string>> list_groups();
  bool add_to_group(const std::string& group, const std::string& name);
  bool remove_from_group(const std::string& group, const std::string& name);
  Value stats();
  std::vector<Value> list_pairs();
  Value reset(bool remove_robots = false);
  Value get_config();
  Value create_world(const std::string& name, std::optional<std::int64_t> seed = std::nullopt,
                     const std::optional<Args>& radio = std::nullopt);
  std::vector<Value> list_worlds();
  Value remove_world(const std::string& name);
  std::map<std::string, std::string> list_ops();
  // radio v2: set_[robot_|pair_|link_]MODEL, the scope told by `where`
  Value set_radio(const std::string& model, const Args& params, const Where& where = {});
  Value get_radio(const std::string& model, const Where& where = {});
  Value get_link_radio(const std::string& sender, const std::string& receiver);
  Value set_link_stats(bool enabled);
  Value link_stats(const std::optional<Args>& query = std::nullopt);
  Value get_tx_queue(const std::string& name);
  // the event stream (protocol/control.md, "Live events")
  Value subscribe(bool detail = false, bool links = false, bool positions = true,
                  std::int64_t sample = 200);
  Value unsubscribe();
  Value next_event();                 // blocking
  std::optional<Value> try_event();   // non-blocking

 private:
  using Answer = std::variant<Value, ServerError>;
  void on_frame(Frame frame) override;
  void on_closed() override;
  Value take(std::int64_t id);
  Value name_op(const char* op, const std::string& name);
  Welcome welcome_;
  std::deque<std::variant<Frame, ServerError>> replies_;
  std::map<std::int64_t, std::optional<Answer>> pending_;  // nullopt: not answered yet
  std::deque<std::variant<Value, ServerError>> events_;
  std::int64_t next_id_ = 1;
};

}  // namespace commserver
