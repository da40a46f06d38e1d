#pragma once
// The link tests' wait for something the receive thread does: polls `done` every 2 ms until it
// holds or `timeout` passes, and returns its last value.
#include <chrono>
#include <thread>

namespace safeland::mavlink::testing {

template <class Predicate>
bool waitFor(Predicate done, std::chrono::milliseconds timeout = std::chrono::milliseconds(3000)) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    if (done()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return done();
}

}  // namespace safeland::mavlink::testing
