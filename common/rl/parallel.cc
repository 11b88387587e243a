#include "common/rl/parallel.h"

#include "common/nn/check.h"

namespace avdrl::rl {

PartRunner::PartRunner(int num_parts) : num_parts_(num_parts) {
  AVDRL_CHECK(num_parts >= 1);
  for (int part = 1; part < num_parts; ++part) workers_.emplace_back([this, part] { WorkerLoop(part); });
}

PartRunner::~PartRunner() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stop_ = true;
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
    pending_ = num_parts_ - 1;
    ++generation_;
  }
  start_cv_.notify_all();
  fn(0);
  std::unique_lock<std::mutex> lock(mu_);
  done_cv_.wait(lock, [this] { return pending_ == 0; });
  job_ = nullptr;
}

void PartRunner::WorkerLoop(int part) {
  uint64_t seen = 0;
  while (true) {
    const std::function<void(int)>* job;
    {
      std::unique_lock<std::mutex> lock(mu_);
      start_cv_.wait(lock, [&] { return stop_ || generation_ != seen; });
      if (stop_) return;
      seen = generation_;
      job = job_;
    }
    (*job)(part);
    {
      std::lock_guard<std::mutex> lock(mu_);
      --pending_;
    }
    done_cv_.notify_one();
  }
}

}  // namespace avdrl::rl
