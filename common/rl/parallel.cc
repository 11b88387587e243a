#include "common/rl/parallel.h"

#include <chrono>

#include "common/nn/check.h"

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif

namespace avdrl::rl {
namespace {

// Waking a thread blocked on a condition variable costs about 150 us on the 2-core VM, which is a
// sizeable part of a 64-sample minibatch's gradient (about 0.5 ms). So both sides first poll for
// up to this long, which covers the gap between consecutive minibatches (gathering and the Adam
// step, tens of microseconds), and only then block.
constexpr std::chrono::microseconds kSpin(200);

inline void CpuRelax() {
#if defined(__x86_64__) || defined(__i386__)
  _mm_pause();
#endif
}

template <typename F>
bool SpinUntil(F done) {
  const auto deadline = std::chrono::steady_clock::now() + kSpin;
  int polls = 0;
  while (!done()) {
    CpuRelax();
    if (++polls % 64 == 0 && std::chrono::steady_clock::now() > deadline) return false;
  }
  return true;
}

}  // namespace

PartRunner::PartRunner(int num_parts) : num_parts_(num_parts) {
  AVDRL_CHECK(num_parts >= 1);
  for (int part = 1; part < num_parts; ++part) {
    workers_.emplace_back([this, part] { WorkerLoop(part); });
  }
}

PartRunner::~PartRunner() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stop_.store(true);
  }
  start_cv_.notify_all();
  for (std::thread& t : workers_) t.join();
}

void PartRunner::Run(const std::function<void(int part)>& fn) {
  if (num_parts_ == 1) {
    fn(0);
    return;
  }
  {
    std::lock_guard<std::mutex> lock(mu_);
    job_ = &fn;
    pending_.store(num_parts_ - 1);
    generation_.fetch_add(1);
  }
  start_cv_.notify_all();
  fn(0);
  if (!SpinUntil([this] { return pending_.load() == 0; })) {
    std::unique_lock<std::mutex> lock(mu_);
    done_cv_.wait(lock, [this] { return pending_.load() == 0; });
  }
  std::lock_guard<std::mutex> lock(mu_);
  job_ = nullptr;
}

void PartRunner::WorkerLoop(int part) {
  uint64_t seen = 0;
  while (true) {
    auto ready = [&] { return stop_.load() || generation_.load() != seen; };
    if (!SpinUntil(ready)) {
      std::unique_lock<std::mutex> lock(mu_);
      start_cv_.wait(lock, ready);
    }
    const std::function<void(int)>* job;
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (stop_.load()) return;
      seen = generation_.load();
      job = job_;
    }
    (*job)(part);
    {
      std::lock_guard<std::mutex> lock(mu_);
      pending_.fetch_sub(1);
    }
    done_cv_.notify_one();
  }
}

}  // namespace avdrl::rl
