// A simulator's fixed-step loop with commserver as its radio: the template to copy into a
// gz-sim system plugin or an ARGoS loop function (docs/cpp.md shows where each part goes).
//
// N robots drive round a circle; each step the simulator pushes their positions with the
// tick (PreUpdate), then every robot reads what it received and broadcasts its pose
// (PostUpdate).  The radio: range RANGE and delivery probability PROB %.  At the end it
// prints the share of copies delivered beside what the model predicts from the geometry.
//
//   step_loop [ROBOTS [STEPS [RANGE [PROB]]]]      (defaults 6 100 12 80)
// Ports: $COMMSERVER_ROBOT_PORT, _ENVIRONMENT_PORT, _CONTROL_PORT (defaults 7100-7102).
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <vector>

#include "commserver/commserver.hpp"

namespace {

struct Pose {
  double x, y;
};

class RadioBridge {
 public:
  RadioBridge(int robots, double range, double prob) : range_(range), prob_(prob) {
    panel_.connect();
    panel_.set_range(range);
    panel_.set_delivery_prob(prob);
    environment_.connect();
    tick_ = environment_.welcome().tick;
    for (int i = 0; i < robots; ++i) {
      auto robot = std::make_unique<commserver::RobotClient>(
          "bot-" + std::to_string(i), 7, commserver::Options{},
          commserver::RobotSettings{/*step_markers=*/true, /*radio_metadata=*/false});
      robot->connect();
      robots_.push_back(std::move(robot));
    }
  }

  // ISystemPreUpdate / before the physics step: the world's geometry for this tick.
  void pre_update(const std::vector<Pose>& poses) {
    commserver::Geometry geometry;
    for (std::size_t i = 0; i < poses.size(); ++i)
      geometry.position(robots_[i]->name(), poses[i].x, poses[i].y);
    environment_.tick(++tick_, geometry);  // returns once the tick's copies were handed out
  }

  // ISystemPostUpdate / after the step: each robot's inbox, then its controller's messages.
  void post_update(const std::vector<Pose>& poses) {
    for (auto& robot : robots_) received_ += robot->until_tick(tick_).size();
    for (std::size_t i = 0; i < robots_.size(); ++i) {
      robots_[i]->broadcast(std::vector<double>{poses[i].x, poses[i].y});
      sent_ += robots_.size() - 1;
      expected_ += in_range(poses, i) * prob_ / 100.0;  // the model: range, then a draw
    }
    for (auto& robot : robots_) robot->ping();  // sent before the next tick
  }

  // One more tick so every copy of the last step arrives.
  void finish(const std::vector<Pose>& poses) {
    pre_update(poses);
    for (auto& robot : robots_) received_ += robot->until_tick(tick_).size();
  }

  double delivered_share() const { return double(received_) / double(sent_); }
  double model_share() const { return expected_ / double(sent_); }
  std::size_t copies() const { return sent_; }

 private:
  double in_range(const std::vector<Pose>& poses, std::size_t i) const {
    int n = 0;
    for (std::size_t j = 0; j < poses.size(); ++j)
      if (j != i && std::hypot(poses[i].x - poses[j].x, poses[i].y - poses[j].y) <= range_) ++n;
    return n;
  }
  double range_, prob_;
  commserver::ControlClient panel_;
  commserver::EnvironmentClient environment_;
  std::vector<std::unique_ptr<commserver::RobotClient>> robots_;
  std::int64_t tick_ = 0;
  std::size_t sent_ = 0, received_ = 0;
  double expected_ = 0;
};

// The "physics": robot i at angle 2 pi i / n + speed_i * t on a circle of radius 10.
std::vector<Pose> move(int robots, int step) {
  std::vector<Pose> poses;
  for (int i = 0; i < robots; ++i) {
    const double pi = 3.14159265358979323846;
    double angle = 2 * pi * i / robots + 0.02 * (i + 1) * step;
    poses.push_back({10 * std::cos(angle), 10 * std::sin(angle)});
  }
  return poses;
}

}  // namespace

int main(int argc, char** argv) {
  int robots = argc > 1 ? std::atoi(argv[1]) : 6;
  int steps = argc > 2 ? std::atoi(argv[2]) : 100;
  double range = argc > 3 ? std::atof(argv[3]) : 12.0;
  double prob = argc > 4 ? std::atof(argv[4]) : 80.0;
  try {
    RadioBridge radio(robots, range, prob);
    for (int step = 0; step < steps; ++step) {
      std::vector<Pose> poses = move(robots, step);
      radio.pre_update(poses);
      radio.post_update(poses);
    }
    radio.finish(move(robots, steps));
    std::printf("robots %d  steps %d  range %g  prob %g%%\n", robots, steps, range, prob);
    std::printf("copies %zu  delivered share %.4f  model %.4f\n", radio.copies(),
                radio.delivered_share(), radio.model_share());
  } catch (const commserver::ServerError& e) {
    std::fprintf(stderr, "server refused: %s (code %s)\n", e.what(), e.code().c_str());
    return 1;
  } catch (const commserver::Error& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return 1;
  }
  return 0;
}
