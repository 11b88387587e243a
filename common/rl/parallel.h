// PartRunner: runs a function on parts 0..n-1 of a job, part 0 on the calling thread and the
// others on persistent worker threads, and returns when all parts are done. The updates use it
// to split each minibatch's gradient over the cores: whole parts are handed over (a hand-off
// costs about 150 us on the 2-core machine), never single samples, and the caller reduces the
// parts' results in part order, so results depend on the number of parts but never on timing.
//
// Waits poll for a short while before blocking on a condition variable (see parallel.cc).
//
// Thread safety: Run must not be called concurrently; the function must be safe to run
// concurrently for different parts.
#ifndef AVDRL_COMMON_RL_PARALLEL_H_
#define AVDRL_COMMON_RL_PARALLEL_H_

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace avdrl::rl {

class PartRunner {
 public:
  // REQUIRES: num_parts >= 1. Starts num_parts - 1 worker threads.
  explicit PartRunner(int num_parts);
  ~PartRunner();  // stops and joins the workers

  PartRunner(const PartRunner&) = delete;
  PartRunner& operator=(const PartRunner&) = delete;

  int num_parts() const { return num_parts_; }

  // Runs fn(part) for every part; returns when all have returned.
  void Run(const std::function<void(int part)>& fn);

 private:
  void WorkerLoop(int part);

  const int num_parts_;
  std::vector<std::thread> workers_;
  std::mutex mu_;
  std::condition_variable start_cv_;
  std::condition_variable done_cv_;
  // Written under mu_; atomics so that the waits can poll them before blocking.
  const std::function<void(int)>* job_ = nullptr;  // guarded by mu_
  std::atomic<uint64_t> generation_{0};
  std::atomic<int> pending_{0};
  std::atomic<bool> stop_{false};
};

}  // namespace avdrl::rl

#endif  // AVDRL_COMMON_RL_PARALLEL_H_
