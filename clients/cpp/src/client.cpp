// The three clients over a non-blocking POSIX socket (see client.hpp for the two APIs).
#include "commserver/client.hpp"

#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdlib>
#include <cstring>

namespace commserver {

namespace {

std::optional<std::string> env(const char* endpoint, const char* setting) {
  std::string name = std::string("COMMSERVER_") + endpoint + "_" + setting;
  for (auto& c : name) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  const char* value = std::getenv(name.c_str());
  if (value == nullptr || *value == '\0') return std::nullopt;
  return std::string(value);
}

int milliseconds_until(std::chrono::steady_clock::time_point deadline) {
  auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
      deadline - std::chrono::steady_clock::now());
  return static_cast<int>(std::max<std::int64_t>(0, left.count()));
}

// Decrements a counter when a scope ends (how many replies a robot awaits).
struct Awaiting {
  explicit Awaiting(int& count) : count_(count) { ++count_; }
  ~Awaiting() { --count_; }
  Awaiting(const Awaiting&) = delete;
  Awaiting& operator=(const Awaiting&) = delete;
  int& count_;
};

// An error stays at the front of its queue once the connection closed, so every later
// call fails the same way; any other error is taken.
template <class Queue>
[[noreturn]] void raise_front(Queue& queue) {
  ServerError error = std::get<ServerError>(queue.front());
  if (error.code() != "connection_closed") queue.pop_front();
  throw error;
}

}  // namespace

// --- Connection ----------------------------------------------------------------------
Connection::Connection(const char* endpoint, uint16_t default_port, Options options)
    : options_(std::move(options)), decoder_(options_.max_frame_bytes) {
  host_ = !options_.host.empty() ? options_.host : env(endpoint, "host").value_or("127.0.0.1");
  port_ = options_.port;
  if (port_ == 0) {
    if (auto text = env(endpoint, "port")) {
      char* end = nullptr;
      long port = std::strtol(text->c_str(), &end, 10);
      if (*end != '\0' || port < 1 || port > 65535)
        throw Error(std::string("COMMSERVER_") + endpoint + "_PORT must be a port number 1-65535, not '" +
                    *text + "'");
      port_ = static_cast<uint16_t>(port);
    }
  }
  if (port_ == 0) port_ = default_port;
  if (!options_.token) options_.token = env(endpoint, "token");
}

Connection::~Connection() {
  if (fd_ >= 0) ::close(fd_);  // no on_closed(): the derived client is already gone
}

void Connection::open_socket() {
  if (fd_ >= 0) throw std::logic_error("connect(): this client is connected already");
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* found = nullptr;
  std::string where = host_ + ":" + std::to_string(port_);
  if (int rc = ::getaddrinfo(host_.c_str(), std::to_string(port_).c_str(), &hints, &found))
    throw Error("cannot resolve " + where + ": " + ::gai_strerror(rc));
  auto deadline = std::chrono::steady_clock::now() + options_.timeout;
  std::string reason = "no address";
  for (addrinfo* a = found; a != nullptr && fd_ < 0; a = a->ai_next) {
    int fd = ::socket(a->ai_family, a->ai_socktype | SOCK_CLOEXEC, a->ai_protocol);
    if (fd < 0) continue;
    ::fcntl(fd, F_SETFL, ::fcntl(fd, F_GETFL) | O_NONBLOCK);
    int rc = ::connect(fd, a->ai_addr, a->ai_addrlen);
    if (rc != 0 && errno == EINPROGRESS) {
      pollfd p{fd, POLLOUT, 0};
      int error = ETIMEDOUT;
      socklen_t size = sizeof error;
      if (::poll(&p, 1, milliseconds_until(deadline)) == 1)
        ::getsockopt(fd, SOL_SOCKET, SO_ERROR, &error, &size);
      rc = error == 0 ? 0 : -1;
      errno = error;
    }
    if (rc != 0) {
      reason = std::strerror(errno);
      ::close(fd);
      continue;
    }
    int one = 1;  // a frame goes out when written, as asyncio's streams do
    ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    fd_ = fd;
  }
  ::freeaddrinfo(found);
  if (fd_ < 0) throw Error("cannot connect to " + where + ": " + reason);
  closed_ = false;
  decoder_ = FrameDecoder(options_.max_frame_bytes);  // a reconnect starts a fresh stream
  out_.clear();
  out_start_ = 0;
}

void Connection::send_payload(const std::string& payload) {
  if (closed_ || fd_ < 0) throw ConnectionClosed();
  if (out_start_ == out_.size()) {
    out_.clear();
    out_start_ = 0;
  }
  out_ += frame(payload);
  write_available();
}

void Connection::poll() {
  if (fd_ < 0 || closed_) return;
  write_available();
  read_available();
}

void Connection::flush() {
  auto deadline = std::chrono::steady_clock::now() + options_.timeout;
  while (wants_write()) {
    if (closed_) throw ConnectionClosed();
    wait_io(deadline);
  }
}

void Connection::wait_io(std::chrono::steady_clock::time_point deadline) {
  if (std::chrono::steady_clock::now() >= deadline)
    throw TimeoutError("no answer from " + host_ + ":" + std::to_string(port_) + " within " +
                       std::to_string(options_.timeout.count()) + " ms");
  pollfd p{fd_, static_cast<short>(POLLIN | (wants_write() ? POLLOUT : 0)), 0};
  int rc = ::poll(&p, 1, milliseconds_until(deadline));
  if (rc < 0 && errno != EINTR) throw Error(std::string("poll: ") + std::strerror(errno));
  if (rc > 0) {
    if (p.revents & POLLOUT) write_available();
    if (p.revents & (POLLIN | POLLHUP | POLLERR)) read_available();
  }
}

void Connection::read_available() {
  char buffer[1 << 16];
  while (fd_ >= 0 && !closed_) {
    ssize_t n = ::recv(fd_, buffer, sizeof buffer, 0);
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) return;
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      mark_closed();
      return;
    }
    try {
      decoder_.feed(buffer, static_cast<std::size_t>(n));
      while (auto payload = decoder_.next()) on_frame(decode(std::move(*payload)));
    } catch (const ProtocolError&) {
      mark_closed();  // a broken stream ends the connection; the caller learns why
      throw;
    }
  }
}

void Connection::write_available() {
  while (fd_ >= 0 && !closed_ && out_start_ < out_.size()) {
    ssize_t n = ::send(fd_, out_.data() + out_start_, out_.size() - out_start_, MSG_NOSIGNAL);
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) return;
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      // The peer is gone; what it sent before (its error frame) is still to be read.
      read_available();
      mark_closed();
      return;
    }
    out_start_ += static_cast<std::size_t>(n);
  }
}

void Connection::mark_closed() {
  if (closed_) return;
  closed_ = true;
  on_closed();
}

void Connection::close() {
  if (fd_ >= 0) {
    ::close(fd_);
    fd_ = -1;
  }
  out_.clear();
  out_start_ = 0;
  if (!closed_) {
    closed_ = true;
    on_closed();
  }
}

void Connection::abort() {
  if (fd_ >= 0) {
    linger hard{1, 0};  // close() then sends a reset, not a FIN
    ::setsockopt(fd_, SOL_SOCKET, SO_LINGER, &hard, sizeof hard);
  }
  close();
}

// --- RobotClient ------------------------------------------------------------------------
RobotClient::RobotClient(std::string name, int comm_type, Options options, Settings settings)
    : Connection("robot", 7100, std::move(options)) {
  hello_.name = std::move(name);
  hello_.comm_type = comm_type;
  hello_.step_markers = settings.step_markers;
  hello_.radio_metadata = settings.radio_metadata;
  hello_.token = options_.token;
  hello_.world = options_.world;
}

const Welcome& RobotClient::connect() {
  replies_.clear();
  events_.clear();
  open_socket();
  try {
    welcome_ = decode_as::welcome(request(encode::robot_hello(hello_), "welcome"));
  } catch (...) {
    close();
    throw;
  }
  return welcome_;
}

void RobotClient::send_packed(std::string_view to, std::string_view packed_content) {
  send_payload(encode::send_to(to, packed_content));
}

void RobotClient::multicast_packed(std::string_view group, std::string_view packed_content) {
  send_payload(encode::send_group(group, packed_content));
}

void RobotClient::join(std::string_view group) { request(encode::join(group), "joined"); }
void RobotClient::leave(std::string_view group) { request(encode::leave(group), "left"); }

void RobotClient::ping() {
  Frame pong = request(encode::ping(++ping_id_), "pong");
  if (!pong.map.contains("id") || pong.map.at("id").object() != msgpack::object(ping_id_))
    throw ProtocolError("invalid_message", "a pong answered another ping");
}

TxQueue RobotClient::tx_queue() {
  return decode_as::tx_queue(request(encode::get_tx_queue(), "tx_queue"));
}

void RobotClient::bye() {
  send_payload(encode::bye());
  flush();
  close();
}

Frame RobotClient::request(const std::string& payload, const char* answer) {
  Awaiting awaiting(awaiting_reply_);
  send_payload(payload);
  wait([this] { return !replies_.empty(); });
  if (std::holds_alternative<ServerError>(replies_.front())) raise_front(replies_);
  Frame frame = std::get<Frame>(std::move(replies_.front()));
  replies_.pop_front();
  if (frame.type != answer)
    throw ProtocolError("invalid_message",
                        "expected " + std::string(answer) + ", the server sent " + frame.type);
  return frame;
}

void RobotClient::on_frame(Frame frame) {
  const std::string& type = frame.type;
  if (type == "deliver") {
    events_.emplace_back(decode_as::delivery(frame));
  } else if (type == "tick") {
    events_.emplace_back(decode_as::step_marker(frame));
  } else if (type == "error") {
    if (awaiting_reply_ > 0)
      replies_.emplace_back(decode_as::error(frame));
    else
      events_.emplace_back(decode_as::error(frame));
  } else if (type == "welcome" || type == "joined" || type == "left" || type == "pong" ||
             type == "tx_queue") {
    replies_.emplace_back(std::move(frame));
  }  // any other type: a newer server's frame this client does not know; ignored
}

void RobotClient::on_closed() {
  replies_.emplace_back(ConnectionClosed());
  events_.emplace_back(ConnectionClosed());
}

std::optional<Event> RobotClient::take_event() {
  if (events_.empty()) return std::nullopt;
  if (std::holds_alternative<ServerError>(events_.front())) raise_front(events_);
  Item item = std::move(events_.front());
  events_.pop_front();
  if (auto* d = std::get_if<Delivery>(&item)) return Event(std::move(*d));
  return Event(std::get<StepMarker>(item));
}

Event RobotClient::receive() {
  wait([this] { return !events_.empty(); });
  return *take_event();
}

std::optional<Event> RobotClient::try_receive() {
  poll();
  return take_event();
}

std::vector<Delivery> RobotClient::until_tick(std::int64_t tick) {
  std::vector<Delivery> got;
  while (true) {
    Event event = receive();
    if (auto* d = std::get_if<Delivery>(&event))
      got.push_back(std::move(*d));
    else if (std::get<StepMarker>(event).tick >= tick)
      return got;
  }
}

std::size_t RobotClient::waiting() const noexcept {
  return static_cast<std::size_t>(std::count_if(events_.begin(), events_.end(), [](const Item& i) {
    return !std::holds_alternative<ServerError>(i);
  }));
}

// --- EnvironmentClient ------------------------------------------------------------------
EnvironmentClient::EnvironmentClient(Options options)
    : Connection("environment", 7101, std::move(options)) {}

const Welcome& EnvironmentClient::connect() {
  replies_.clear();
  unanswered_ = 0;
  open_socket();
  try {
    send_payload(encode::hello(options_.token, options_.world));
    Frame frame = next_reply();
    if (frame.type != "welcome")
      throw ProtocolError("invalid_message", "expected welcome, the server sent " + frame.type);
    welcome_ = decode_as::welcome(frame);
  } catch (...) {
    close();
    throw;
  }
  return welcome_;
}

Frame EnvironmentClient::next_reply() {
  wait([this] { return !replies_.empty(); });
  if (std::holds_alternative<ServerError>(replies_.front())) {
    if (std::get<ServerError>(replies_.front()).code() != "connection_closed" && unanswered_ > 0)
      --unanswered_;
    raise_front(replies_);
  }
  Frame frame = std::get<Frame>(std::move(replies_.front()));
  replies_.pop_front();
  if (frame.type != "welcome" && unanswered_ > 0) --unanswered_;
  return frame;
}

void EnvironmentClient::send_tick(std::int64_t tick, const Geometry& geometry) {
  send_payload(encode::tick(tick, geometry));
  ++unanswered_;
}

TickAck EnvironmentClient::tick(std::int64_t tick, const Geometry& geometry) {
  if (unanswered_ != 0)
    throw std::logic_error("tick(): take the acks of the ticks sent with send_tick() first");
  send_tick(tick, geometry);
  Frame frame = next_reply();
  if (frame.type != "tick_ack")
    throw ProtocolError("invalid_message", "expected tick_ack, the server sent " + frame.type);
  return decode_as::tick_ack(frame);
}

void EnvironmentClient::update(const Geometry& geometry) {
  if (unanswered_ != 0)
    throw std::logic_error("update(): take the acks of the ticks sent with send_tick() first");
  send_payload(encode::update(geometry));
  ++unanswered_;
  Frame frame = next_reply();
  if (frame.type != "update_ack")
    throw ProtocolError("invalid_message", "expected update_ack, the server sent " + frame.type);
}

std::optional<TickAck> EnvironmentClient::try_ack() {
  poll();
  if (replies_.empty() || unanswered_ == 0) return std::nullopt;
  Frame frame = next_reply();
  if (frame.type != "tick_ack")
    throw ProtocolError("invalid_message", "expected tick_ack, the server sent " + frame.type);
  return decode_as::tick_ack(frame);
}

void EnvironmentClient::on_frame(Frame frame) {
  if (frame.type == "error")
    replies_.emplace_back(decode_as::error(frame));
  else if (frame.type == "welcome" || frame.type == "tick_ack" || frame.type == "update_ack")
    replies_.emplace_back(std::move(frame));
}

void EnvironmentClient::on_closed() { replies_.emplace_back(ConnectionClosed()); }

// --- ControlClient ------------------------------------------------------------------------
ControlClient::ControlClient(Options options) : Connection("control", 7102, std::move(options)) {}

const Welcome& ControlClient::connect() {
  replies_.clear();
  events_.clear();
  pending_.clear();
  open_socket();
  try {
    send_payload(encode::hello(options_.token, options_.world));
    wait([this] { return !replies_.empty(); });
    if (std::holds_alternative<ServerError>(replies_.front())) raise_front(replies_);
    Frame frame = std::get<Frame>(std::move(replies_.front()));
    replies_.pop_front();
    if (frame.type != "welcome")
      throw ProtocolError("invalid_message", "expected welcome, the server sent " + frame.type);
    welcome_ = decode_as::welcome(frame);
  } catch (...) {
    close();
    throw;
  }
  return welcome_;
}

std::int64_t ControlClient::send_request(std::string_view op, const Args& args) {
  std::int64_t id = next_id_++;
  send_payload(encode::request(id, op, args));
  pending_.emplace(id, std::nullopt);
  return id;
}

Value ControlClient::take(std::int64_t id) {
  Answer answer = std::move(*pending_.at(id));
  pending_.erase(id);
  if (auto* error = std::get_if<ServerError>(&answer)) throw *error;
  return std::get<Value>(std::move(answer));
}

Value ControlClient::wait_response(std::int64_t id) {
  auto found = pending_.find(id);
  if (found == pending_.end()) throw std::logic_error("no request in flight has this id");
  wait([&] { return pending_.at(id).has_value(); });
  return take(id);
}

std::optional<Value> ControlClient::try_response(std::int64_t id) {
  if (pending_.find(id) == pending_.end())
    throw std::logic_error("no request in flight has this id");
  poll();
  if (!pending_.at(id)) return std::nullopt;
  return take(id);
}

Value ControlClient::request(std::string_view op, const Args& args) {
  return wait_response(send_request(op, args));
}

void ControlClient::on_frame(Frame frame) {
  if (frame.type == "response") {
    const Value id = frame.map.contains("id") ? frame.map.at("id") : Value();
    auto slot = id.object().type == msgpack::type::POSITIVE_INTEGER
                    ? pending_.find(static_cast<std::int64_t>(id.object().via.u64))
                    : pending_.end();
    if (slot == pending_.end() || slot->second) return;  // not a request of ours in flight
    bool ok = frame.map.contains("ok") && frame.map.at("ok").object().type ==
                                              msgpack::type::BOOLEAN &&
              frame.map.at("ok").object().via.boolean;
    if (ok) {
      slot->second = Answer(frame.map.contains("result") ? frame.map.at("result") : Value());
    } else {
      Value error = frame.map.contains("error") ? frame.map.at("error") : Value();
      auto text = [&](const char* key) {
        return error.contains(key) && error.at(key).is_string() ? error.at(key).as<std::string>()
                                                                : std::string();
      };
      slot->second = Answer(ServerError(text("code"), text("message")));
    }
  } else if (frame.type == "event") {
    events_.emplace_back(frame.map.contains("event") ? frame.map.at("event") : Value());
  } else if (frame.type == "error") {
    ServerError error = decode_as::error(frame);
    bool failed_any = false;
    for (auto& [id, answer] : pending_)
      if (!answer) {
        answer = Answer(error);
        failed_any = true;
      }
    if (!failed_any) replies_.emplace_back(error);
  } else if (frame.type == "welcome") {
    replies_.emplace_back(std::move(frame));
  }
}

void ControlClient::on_closed() {
  for (auto& [id, answer] : pending_)
    if (!answer) answer = Answer(ConnectionClosed());
  replies_.emplace_back(ConnectionClosed());
  events_.emplace_back(ConnectionClosed());
}

Value ControlClient::next_event() {
  wait([this] { return !events_.empty(); });
  return *try_event();
}

std::optional<Value> ControlClient::try_event() {
  if (events_.empty()) poll();
  if (events_.empty()) return std::nullopt;
  if (std::holds_alternative<ServerError>(events_.front())) raise_front(events_);
  Value event = std::get<Value>(std::move(events_.front()));
  events_.pop_front();
  return event;
}

Value ControlClient::name_op(const char* op, const std::string& name) {
  return request(op, Args().set("name", name));
}

Value ControlClient::startup_all_links() { return request("startup_all_links"); }
Value ControlClient::shutdown_all_links() { return request("shutdown_all_links"); }
Value ControlClient::set_range(std::optional<double> range) {
  return request("set_range", Args().set("range", range));
}
Value ControlClient::set_delay(std::int64_t delay) {
  return request("set_delay", Args().set("delay", delay));
}
Value ControlClient::set_delivery_prob(std::optional<double> prob) {
  return request("set_delivery_prob", Args().set("prob", prob));
}
Value ControlClient::get_system() { return request("get_system"); }
Value ControlClient::startup_send_link(const std::string& n) { return name_op("startup_send_link", n); }
Value ControlClient::shutdown_send_link(const std::string& n) {
  return name_op("shutdown_send_link", n);
}
Value ControlClient::startup_receive_link(const std::string& n) {
  return name_op("startup_receive_link", n);
}
Value ControlClient::shutdown_receive_link(const std::string& n) {
  return name_op("shutdown_receive_link", n);
}
Value ControlClient::enable_broadcast(const std::string& n) { return name_op("enable_broadcast", n); }
Value ControlClient::disable_broadcast(const std::string& n) {
  return name_op("disable_broadcast", n);
}
Value ControlClient::enable_p2p(const std::string& n) { return name_op("enable_p2p", n); }
Value ControlClient::disable_p2p(const std::string& n) { return name_op("disable_p2p", n); }
Value ControlClient::enable_multicast(const std::string& n) { return name_op("enable_multicast", n); }
Value ControlClient::disable_multicast(const std::string& n) {
  return name_op("disable_multicast", n);
}
Value ControlClient::set_robot_range(const std::string& name, std::optional<double> range) {
  return request("set_robot_range", Args().set("name", name).set("range", range));
}
Value ControlClient::get_robot(const std::string& n) { return name_op("get_robot", n); }
bool ControlClient::is_robot_exist(const std::string& n) {
  return name_op("is_robot_exist", n).as<bool>();
}
std::vector<std::string> ControlClient::list_robots() {
  return request("list_robots").as<std::vector<std::string>>();
}
void ControlClient::remove_robot(const std::string& n) { name_op("remove_robot", n); }

Value ControlClient::set_robot_delay(const std::string& robot1, const std::string& robot2,
                                     std::optional<std::int64_t> delay) {
  return request("set_robot_delay",
                 Args().set("robot1", robot1).set("robot2", robot2).set("delay", delay));
}
std::optional<std::int64_t> ControlClient::get_robot_delay(const std::string& robot1,
                                                           const std::string& robot2) {
  return request("get_robot_delay", Args().set("robot1", robot1).set("robot2", robot2))
      .optional<std::int64_t>();
}
Value ControlClient::set_robot_delivery_prob(const std::string& robot1, const std::string& robot2,
                                             std::optional<double> prob) {
  return request("set_robot_delivery_prob",
                 Args().set("robot1", robot1).set("robot2", robot2).set("prob", prob));
}
std::optional<double> ControlClient::get_robot_delivery_prob(const std::string& robot1,
                                                             const std::string& robot2) {
  return request("get_robot_delivery_prob", Args().set("robot1", robot1).set("robot2", robot2))
      .optional<double>();
}

std::map<std::string, std::vector<std::string>> ControlClient::list_groups() {
  return request("list_groups").as<std::map<std::string, std::vector<std::string>>>();
}
bool ControlClient::add_to_group(const std::string& group, const std::string& name) {
  return request("add_to_group", Args().set("group", group).set("name", name)).as<bool>();
}
bool ControlClient::remove_from_group(const std::string& group, const std::string& name) {
  return request("remove_from_group", Args().set("group", group).set("name", name)).as<bool>();
}
Value ControlClient::stats() { return request("stats"); }
std::vector<Value> ControlClient::list_pairs() {
  Value pairs = request("list_pairs");
  std::vector<Value> out;
  for (std::size_t i = 0; i < pairs.size(); ++i) out.push_back(pairs.item(i));
  return out;
}
Value ControlClient::reset(bool remove_robots) {
  return request("reset", Args().set("remove_robots", remove_robots));
}
Value ControlClient::get_config() { return request("get_config"); }
Value ControlClient::create_world(const std::string& name, std::optional<std::int64_t> seed,
                                  const std::optional<Args>& radio) {
  Args args;
  args.set("name", name).set("seed", seed);
  if (radio)
    args.set_args("radio", *radio);
  else
    args.set_nil("radio");
  return request("create_world", args);
}
std::vector<Value> ControlClient::list_worlds() {
  Value worlds = request("list_worlds").at("worlds");
  std::vector<Value> out;
  for (std::size_t i = 0; i < worlds.size(); ++i) out.push_back(worlds.item(i));
  return out;
}
Value ControlClient::remove_world(const std::string& name) {
  return request("remove_world", Args().set("name", name));
}
std::map<std::string, std::string> ControlClient::list_ops() {
  return request("list_ops").as<std::map<std::string, std::string>>();
}

Value ControlClient::set_radio(const std::string& model, const Args& params, const Where& where) {
  Args args;
  for (const auto& [key, name] : where.names) args.set(key, name);
  args.set_args("params", params);
  return request("set_" + where.prefix + model, args);
}
Value ControlClient::get_radio(const std::string& model, const Where& where) {
  Args args;
  for (const auto& [key, name] : where.names) args.set(key, name);
  return request("get_" + where.prefix + model, args);
}
Value ControlClient::get_link_radio(const std::string& sender, const std::string& receiver) {
  return request("get_link_radio", Args().set("sender", sender).set("receiver", receiver));
}
Value ControlClient::set_link_stats(bool enabled) {
  return request("set_link_stats", Args().set("enabled", enabled));
}
Value ControlClient::link_stats(const std::optional<Args>& query) {
  Args args;
  if (query) args.set_args("query", *query);
  return request("link_stats", args);
}
Value ControlClient::get_tx_queue(const std::string& n) { return name_op("get_tx_queue", n); }
Value ControlClient::subscribe(bool detail, bool links, bool positions, std::int64_t sample) {
  return request("subscribe", Args()
                                  .set("detail", detail)
                                  .set("links", links)
                                  .set("positions", positions)
                                  .set("sample", sample));
}
Value ControlClient::unsubscribe() { return request("unsubscribe"); }

}  // namespace commserver
