// Fork-join on std::threads for the core's data-parallel loops.
#pragma once

#include <thread>
#include <vector>

namespace anisoadapt {

// Runs work(k) for k = 0 .. n-1 on n threads (the calling one doing k = 0).
template <class F>
void on_threads(int n, F&& work) {
  std::vector<std::thread> pool;
  for (int k = 1; k < n; ++k) pool.emplace_back(work, k);
  work(0);
  for (auto& th : pool) th.join();
}

}  // namespace anisoadapt
