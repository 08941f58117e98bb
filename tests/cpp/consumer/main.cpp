// Prints the frame of {"type": "bye"} in hex: the test compares it with
// protocol/golden/bye.bin, so the installed headers and library are the ones built.
#include <commserver/commserver.hpp>

#include <cstdio>

int main() {
  for (unsigned char c : commserver::frame(commserver::encode::bye())) std::printf("%02x", c);
  std::printf("\n");
  return 0;
}
