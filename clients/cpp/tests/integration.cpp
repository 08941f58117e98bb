// The C++ clients against a live server: the cases of the Python wire tests
// (tests/server/test_smoke.py, test_sessions.py, test_radio.py), same assertions.
//   integration ROBOT_PORT ENVIRONMENT_PORT CONTROL_PORT CASE
// tests/cpp/test_cpp.py starts `commserver serve` and runs one process per case; each
// case uses its own robot names and removes its robots at the end (reset), so cases
// share one server.  Exit 0 when every check held.
#include <poll.h>

#include <algorithm>
#include <functional>
#include <iostream>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "commserver/commserver.hpp"

using namespace commserver;

namespace {

int failures = 0;

#define CHECK(cond)                                                                   \
  do {                                                                                \
    if (!(cond)) {                                                                    \
      ++failures;                                                                     \
      std::cerr << __FILE__ << ":" << __LINE__ << ": CHECK failed: " #cond << "\n"; \
    }                                                                                 \
  } while (0)

Options at(uint16_t port) {
  Options o;
  o.port = port;
  o.timeout = std::chrono::milliseconds(10000);
  return o;
}

// The harness of tests/server/harness.py: robots, one environment, one panel.
struct Sim {
  Sim(uint16_t robot, uint16_t environment, uint16_t control)
      : robot_port(robot), environment_port(environment), control_port(control) {}
  uint16_t robot_port, environment_port, control_port;
  std::map<std::string, std::unique_ptr<RobotClient>> robots;
  std::unique_ptr<EnvironmentClient> env;
  std::unique_ptr<ControlClient> panel;
  std::int64_t tick = 0;

  RobotClient& robot(const std::string& name, bool markers = true, bool metadata = false) {
    auto client = std::make_unique<RobotClient>(name, 7, at(robot_port),
                                                RobotClient::Settings{markers, metadata});
    client->connect();
    return *(robots[name] = std::move(client));
  }
  EnvironmentClient& environment() {
    if (!env) {
      env = std::make_unique<EnvironmentClient>(at(environment_port));
      tick = env->connect().tick;
    }
    return *env;
  }
  ControlClient& control() {
    if (!panel) {
      panel = std::make_unique<ControlClient>(at(control_port));
      panel->connect();
    }
    return *panel;
  }
  // Sync every robot, push the next tick, collect each robot's deliveries of it.
  std::map<std::string, std::vector<Delivery>> step(const Geometry& geometry = {}) {
    environment();
    for (auto& [name, r] : robots) r->ping();
    ++tick;
    CHECK(env->tick(tick, geometry).tick == tick);
    std::map<std::string, std::vector<Delivery>> got;
    for (auto& [name, r] : robots) got[name] = r->until_tick(tick);
    return got;
  }
  ~Sim() {
    robots.clear();
    if (panel && panel->is_open()) control().reset(true);
  }
};

std::vector<std::string> senders(const std::vector<Delivery>& ds) {
  std::vector<std::string> out;
  for (const auto& d : ds) out.push_back(d.from);
  return out;
}

template <class F>
std::string code_of(F call) {
  try {
    call();
  } catch (const ServerError& e) {
    return e.code();
  }
  return "no error";
}

using Names = std::vector<std::string>;

// test_smoke.py: test_broadcast_reaches_the_others
void broadcast_reaches_the_others(Sim& sim) {
  RobotClient& a = sim.robot("bc-a");
  sim.robot("bc-b");
  sim.robot("bc-c");
  a.broadcast(std::string("hello"));
  auto got = sim.step();
  CHECK(senders(got["bc-a"]).empty());
  CHECK(senders(got["bc-b"]) == Names{"bc-a"});
  CHECK(senders(got["bc-c"]) == Names{"bc-a"});
  CHECK(got["bc-b"].at(0).content_as<std::string>() == "hello");
  CHECK(got["bc-b"].at(0).kind == "broadcast" && got["bc-b"].at(0).to == "broadcast");
}

// test_sessions.py: test_multicast_join_and_leave
void multicast_join_and_leave(Sim& sim) {
  RobotClient& a = sim.robot("mc-a");
  RobotClient& b = sim.robot("mc-b");
  RobotClient& c = sim.robot("mc-c");
  b.join("team");
  c.join("team");
  a.multicast("team", "one");
  auto first = sim.step();
  c.leave("team");
  a.multicast("team", "two");
  auto second = sim.step();
  auto rows = [](std::map<std::string, std::vector<Delivery>>& got) {
    std::vector<std::string> out;
    for (auto& [name, ds] : got)
      for (auto& d : ds) out.push_back(name + " " + d.content_as<std::string>() + " " + d.to + " " + d.kind);
    return out;
  };
  CHECK(rows(first) == (Names{"mc-b one team multicast", "mc-c one team multicast"}));
  CHECK(rows(second) == Names{"mc-b two team multicast"});
}

// test_sessions.py: test_step_marker_follows_the_ticks_deliveries
void step_marker_follows_the_ticks_deliveries(Sim& sim) {
  RobotClient& a = sim.robot("sm-a");
  RobotClient& b = sim.robot("sm-b");
  sim.control().set_delay(1);
  a.send("sm-b", "late");
  a.ping();
  EnvironmentClient& env = sim.environment();
  env.tick(++sim.tick);
  Event first = b.receive(), second = b.receive();
  CHECK(std::holds_alternative<Delivery>(first));
  CHECK(std::holds_alternative<StepMarker>(second));
  if (auto* d = std::get_if<Delivery>(&first)) CHECK(d->received_tick == d->sent_tick + 1);
  if (auto* m = std::get_if<StepMarker>(&second)) CHECK(m->tick == sim.tick);
}

// test_sessions.py: test_tick_not_increasing_is_not_fatal_and_ignores_the_frame
void tick_not_increasing_is_not_fatal(Sim& sim) {
  EnvironmentClient& env = sim.environment();
  env.tick(++sim.tick);
  std::string code = code_of([&] { env.tick(sim.tick, Geometry().position("tn-a", 1, 1)); });
  CHECK(code == "tick_not_increasing");
  CHECK(env.tick(sim.tick + 1).tick == sim.tick + 1);
  ++sim.tick;
  // the refused frame's geometry was ignored: the panel's tick event shows no position
  sim.control().subscribe(false, false, true, 200);
  env.tick(++sim.tick);
  Value event = sim.control().next_event();
  while (event.at("kind").as<std::string>() != "tick") event = sim.control().next_event();
  CHECK(!event.at("positions").contains("tn-a"));
  sim.control().unsubscribe();
}

// test_sessions.py: test_name_in_use_is_fatal, test_second_environment_is_refused
void refusals_carry_the_servers_code(Sim& sim) {
  sim.robot("ref-a");
  CHECK(code_of([&] { sim.robot("ref-a"); }) == "name_in_use");
  CHECK(code_of([&] { sim.robot("bad name"); }) == "bad_hello");
  sim.environment();
  EnvironmentClient second(at(sim.environment_port));
  CHECK(code_of([&] { second.connect(); }) == "environment_busy");
  CHECK(!second.is_open());
  CHECK(code_of([&] { sim.control().get_robot("ghost"); }) == "unknown_robot");
}

// test_sessions.py: test_bad_request_is_not_fatal
void bad_request_is_not_fatal(Sim& sim) {
  RobotClient& a = sim.robot("br-a");
  sim.robot("br-b");
  a.multicast("bad group!", 1);  // a group name that breaks the naming rules
  CHECK(code_of([&] { a.receive(); }) == "invalid_args");
  a.send("br-b", "still here");
  auto got = sim.step();
  CHECK(got["br-b"].size() == 1 && got["br-b"].at(0).content_as<std::string>() == "still here");
}

// test_sessions.py: test_resume_gets_pending_copies
void resume_gets_pending_copies(Sim& sim) {
  RobotClient& a = sim.robot("rs-a");
  sim.robot("rs-b", false);
  sim.robots.at("rs-b")->close();
  sim.robots.erase("rs-b");
  while (sim.control().get_robot("rs-b").at("connected").as<bool>()) {
  }  // each round trip is an acknowledged request, not a sleep
  a.send("rs-b", "kept for you");
  a.ping();
  RobotClient again("rs-b", 7, at(sim.robot_port));
  CHECK(again.connect().resumed);
  Event event = again.receive();
  CHECK(std::get<Delivery>(event).content_as<std::string>() == "kept for you");
}

// test_radio.py: test_the_environment_blocks_a_link_and_a_panel_reads_it
void the_environment_blocks_a_link(Sim& sim) {
  sim.robot("bl-a");
  sim.robot("bl-b");
  ControlClient& panel = sim.control();
  CHECK(panel.set_link_stats(true).at("enabled").as<bool>());
  sim.environment().update(Geometry().obstruction({"bl-a", "bl-b", true, {}, {}}));
  sim.robots.at("bl-a")->send("bl-b", "through the wall");
  auto got = sim.step();
  CHECK(got["bl-b"].empty());
  Value stats = panel.link_stats(Args().set("sender", "bl-a").set("receiver", "bl-b"));
  CHECK(stats.at("links").item(0).at("dropped").at("blocked").as<int>() == 1);
  sim.environment().update(Geometry().obstruction({"bl-a", "bl-b", {}, {}, {}}));
  sim.robots.at("bl-a")->send("bl-b", "open again");
  got = sim.step();
  CHECK(got["bl-b"].size() == 1 && got["bl-b"].at(0).content_as<std::string>() == "open again");
  panel.set_link_stats(false);
}

// Radio metadata, pair delay and range through the typed control ops.
void metadata_delay_and_typed_ops(Sim& sim) {
  RobotClient& a = sim.robot("md-a");
  sim.robot("md-b", true, true);
  ControlClient& panel = sim.control();
  Value pair = panel.set_robot_delay("md-a", "md-b", 2);
  CHECK(pair.at("delay").as<int>() == 2);
  CHECK(panel.get_robot_delay("md-a", "md-b") == std::optional<std::int64_t>(2));
  CHECK(!panel.get_robot_delivery_prob("md-a", "md-b"));
  CHECK(panel.is_robot_exist("md-a") && !panel.is_robot_exist("md-zz"));
  Names robots = panel.list_robots();
  CHECK(std::count(robots.begin(), robots.end(), "md-b") == 1);
  CHECK(panel.add_to_group("g", "md-b") && !panel.add_to_group("g", "md-b"));
  CHECK(panel.list_groups().at("g") == Names{"md-b"});
  CHECK(panel.list_ops().count("set_delay") == 1);
  CHECK(panel.get_system().at("delay").as<int>() == 0);
  // the distance is the one known when the message is sent
  sim.environment().update(Geometry().position("md-a", 0, 0).position("md-b", 3, 4));
  a.send("md-b", std::map<std::string, double>{{"x", 1.5}});
  auto got = sim.step();
  CHECK(got["md-b"].empty());  // due two ticks after it was sent
  got = sim.step();
  CHECK(got["md-b"].size() == 1);
  if (got["md-b"].size() == 1) {
    const Delivery& d = got["md-b"][0];
    CHECK(d.received_tick == d.sent_tick + 2);
    CHECK(d.content_value().at("x").as<double>() == 1.5);
    CHECK(d.radio && d.radio->distance == 5.0);
    CHECK(d.radio && d.radio->delay && d.radio->delay->base == 2);
  }
  Value record = panel.get_robot("md-b");
  CHECK(record.at("received").as<int>() == 1 && record.at("connected").as<bool>());
}

// The poll/fd() API: one thread, one poll(2) over every socket, nothing blocks.
void non_blocking_loop(Sim& sim) {
  RobotClient& a = sim.robot("nb-a");
  RobotClient& b = sim.robot("nb-b");
  EnvironmentClient& env = sim.environment();
  ControlClient& panel = sim.control();
  // Delay 1: the message sent before tick t is handed out by tick t, so each ack counts it.
  std::int64_t request = panel.send_request("set_delay", Args().set("delay", 1));
  std::optional<Value> answer;
  while (!(answer = panel.try_response(request))) {
    pollfd p{panel.fd(), POLLIN, 0};
    CHECK(::poll(&p, 1, 10000) == 1);
  }
  CHECK(answer->at("delay").as<int>() == 1);
  std::vector<std::string> got;
  std::optional<TickAck> ack;
  const std::int64_t rounds = 5;
  for (std::int64_t i = 0; i < rounds; ++i) {  // a simulator's step loop
    a.send("nb-b", i);
    a.ping();  // sent before the tick (the harness's barrier)
    env.send_tick(++sim.tick);
    bool marker = false;
    ack.reset();
    while (!marker || !ack) {
      std::vector<pollfd> fds;
      for (Connection* c : std::initializer_list<Connection*>{&b, &env, &panel})
        fds.push_back({c->fd(), static_cast<short>(POLLIN | (c->wants_write() ? POLLOUT : 0)), 0});
      CHECK(::poll(fds.data(), fds.size(), 10000) > 0);
      while (auto event = b.try_receive()) {
        if (auto* d = std::get_if<Delivery>(&*event)) got.push_back(std::to_string(d->content_as<int>()));
        else marker = std::get<StepMarker>(*event).tick >= sim.tick;
      }
      if (!ack) ack = env.try_ack();
    }
    CHECK(ack->tick == sim.tick && ack->delivered == 1);
  }
  CHECK(got == (Names{"0", "1", "2", "3", "4"}));
  CHECK(!b.try_receive());  // nothing more, and it did not block
}

// test_robot_content.py's promise: content comes back byte for byte, here near the cap
// (800 kB: the kernel takes it in parts, the decoder reassembles it).
void large_content_arrives_byte_for_byte(Sim& sim) {
  RobotClient& a = sim.robot("lc-a");
  sim.robot("lc-b");
  std::string blob(800000, '\0');
  for (std::size_t i = 0; i < blob.size(); ++i) blob[i] = static_cast<char>(i * 7 + 3);
  Buffer buffer;
  Packer packer(buffer);
  packer.pack_map(2);
  packer.pack(std::string("f32")).pack(1.0f);  // a float32 stays a float32
  packer.pack(std::string("blob")).pack_bin(static_cast<uint32_t>(blob.size()));
  packer.pack_bin_body(blob.data(), static_cast<uint32_t>(blob.size()));
  a.send_packed("lc-b", buffer.str());
  auto got = sim.step();
  CHECK(got["lc-b"].size() == 1);
  if (got["lc-b"].size() == 1) {
    CHECK(got["lc-b"][0].content == buffer.str());
    CHECK(got["lc-b"][0].content_value().at("f32").object().type == msgpack::type::FLOAT32);
  }
}

}  // namespace

int main(int argc, char** argv) {
  std::map<std::string, std::function<void(Sim&)>> cases{
      {"broadcast_reaches_the_others", broadcast_reaches_the_others},
      {"multicast_join_and_leave", multicast_join_and_leave},
      {"step_marker_follows_the_ticks_deliveries", step_marker_follows_the_ticks_deliveries},
      {"tick_not_increasing_is_not_fatal", tick_not_increasing_is_not_fatal},
      {"refusals_carry_the_servers_code", refusals_carry_the_servers_code},
      {"bad_request_is_not_fatal", bad_request_is_not_fatal},
      {"resume_gets_pending_copies", resume_gets_pending_copies},
      {"the_environment_blocks_a_link", the_environment_blocks_a_link},
      {"metadata_delay_and_typed_ops", metadata_delay_and_typed_ops},
      {"non_blocking_loop", non_blocking_loop},
      {"large_content_arrives_byte_for_byte", large_content_arrives_byte_for_byte},
  };
  if (argc == 2 && std::string(argv[1]) == "--list") {
    for (auto& [name, run] : cases) std::cout << name << "\n";
    return 0;
  }
  if (argc != 5 || !cases.count(argv[4])) {
    std::cerr << "usage: integration ROBOT_PORT ENVIRONMENT_PORT CONTROL_PORT CASE | --list\n";
    return 2;
  }
  try {
    Sim sim{static_cast<uint16_t>(std::stoi(argv[1])), static_cast<uint16_t>(std::stoi(argv[2])),
            static_cast<uint16_t>(std::stoi(argv[3]))};
    cases.at(argv[4])(sim);
  } catch (const std::exception& exc) {
    ++failures;
    std::cerr << "unexpected exception: " << exc.what() << "\n";
  }
  std::cout << argv[4] << ": " << (failures ? "FAILED" : "ok") << "\n";
  return failures == 0 ? 0 : 1;
}
