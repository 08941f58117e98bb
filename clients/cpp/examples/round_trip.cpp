// Round trips through a live server, for the C++ vs Python comparison
// (scripts/bench_cpp.py runs both on the same workload, side by side).
//   round_trip ping|echo COUNT PREFIX
// ping: one robot's ping -> pong.  echo: robot A sends to B, B's client reads it and sends
// it back, A's client reads it (two messages through the server, delay 0).
// Prints one line: "<mode> <count> median_us <m> p90_us <p>".
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "commserver/commserver.hpp"

int main(int argc, char** argv) {
  if (argc != 4) {
    std::fprintf(stderr, "usage: round_trip ping|echo COUNT PREFIX\n");
    return 2;
  }
  std::string mode = argv[1], prefix = argv[3];
  int count = std::atoi(argv[2]);
  commserver::RobotClient a(prefix + "-a"), b(prefix + "-b");
  a.connect();
  b.connect();
  std::vector<double> samples;
  samples.reserve(count);
  for (int i = 0; i < count + count / 10; ++i) {  // the first tenth warms up
    auto start = std::chrono::steady_clock::now();
    if (mode == "ping") {
      a.ping();
    } else {
      a.send(b.name(), i);
      auto got = std::get<commserver::Delivery>(b.receive());
      b.send_packed(a.name(), got.content);
      std::get<commserver::Delivery>(a.receive());
    }
    auto took = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - start);
    if (i >= count / 10) samples.push_back(took.count());
  }
  std::sort(samples.begin(), samples.end());
  std::printf("%s %d median_us %.1f p90_us %.1f\n", mode.c_str(), count,
              samples[samples.size() / 2], samples[samples.size() * 9 / 10]);
  return 0;
}
