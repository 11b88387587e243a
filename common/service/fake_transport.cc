#include "common/service/fake_transport.h"

#include <condition_variable>
#include <deque>
#include <map>
#include <mutex>
#include <optional>
#include <random>
#include <string>
#include <utility>

#include "absl/strings/str_cat.h"
#include "common/service/messages.h"

namespace avdrl::service {

struct FakeNetwork::State {
  explicit State(int capacity) : chunk_capacity(capacity) {}

  std::mutex mu;
  std::condition_variable cv;  // signalled on every change
  const int chunk_capacity;
  bool learner_bound = false;
  std::deque<ControlRequest> requests;
  std::map<std::string, std::deque<std::string>> replies;  // by peer
  std::deque<std::string> chunks;
  std::optional<std::string> held;                         // a chunk held back (reorder)
  std::map<std::string, std::optional<std::string>> subscribers;  // the unread broadcast, by peer
  uint64_t next_peer = 1;
  ChunkFaults faults;
  std::mt19937_64 rng{1};
  FakeNetworkCounts counts;

  bool Draw(double p) {
    return p > 0 && std::uniform_real_distribution<double>(0, 1)(rng) < p;
  }
};

namespace {

using State = FakeNetwork::State;

class FakeLearnerTransport : public LearnerTransport {
 public:
  explicit FakeLearnerTransport(std::shared_ptr<State> s) : s_(std::move(s)) {}
  ~FakeLearnerTransport() override { Close(); }

  absl::Status Bind() override {
    std::lock_guard<std::mutex> lock(s_->mu);
    if (s_->learner_bound) return absl::UnavailableError("cannot bind fake://learner: already bound");
    s_->learner_bound = bound_ = true;
    s_->cv.notify_all();
    return absl::OkStatus();
  }
  int trajectory_port() const override { return 1; }
  int weights_port() const override { return 2; }
  int control_port() const override { return 3; }

  void Wait(std::chrono::milliseconds wait, bool chunks) override {
    std::unique_lock<std::mutex> lock(s_->mu);
    s_->cv.wait_for(lock, wait, [&] { return !s_->requests.empty() || (chunks && !s_->chunks.empty()); });
  }

  std::optional<ControlRequest> NextRequest() override {
    std::lock_guard<std::mutex> lock(s_->mu);
    if (s_->requests.empty()) return std::nullopt;
    ControlRequest r = std::move(s_->requests.front());
    s_->requests.pop_front();
    return r;
  }

  std::optional<std::string> NextChunk() override {
    std::lock_guard<std::mutex> lock(s_->mu);
    if (s_->chunks.empty()) return std::nullopt;
    std::string c = std::move(s_->chunks.front());
    s_->chunks.pop_front();
    s_->cv.notify_all();  // room for a waiting sender
    return c;
  }

  void Reply(const std::string& peer, const std::string& bytes) override {
    std::lock_guard<std::mutex> lock(s_->mu);
    s_->replies[peer].push_back(bytes);
    s_->cv.notify_all();
  }

  void Publish(const std::string& bytes) override {
    std::lock_guard<std::mutex> lock(s_->mu);
    for (auto& [peer, unread] : s_->subscribers) unread = bytes;
    ++s_->counts.broadcasts;
    s_->cv.notify_all();
  }

  void Close() override {
    std::lock_guard<std::mutex> lock(s_->mu);
    if (!bound_) return;
    bound_ = s_->learner_bound = false;
    // What the learner had not read goes with it, as with a closed socket.
    s_->requests.clear();
    s_->chunks.clear();
    s_->held.reset();
    s_->cv.notify_all();
  }

 private:
  std::shared_ptr<State> s_;
  bool bound_ = false;
};

class FakeActorTransport : public ActorTransport {
 public:
  explicit FakeActorTransport(std::shared_ptr<State> s) : s_(std::move(s)) {
    std::lock_guard<std::mutex> lock(s_->mu);
    peer_ = absl::StrCat("actor-", s_->next_peer++);
  }
  ~FakeActorTransport() override {
    std::lock_guard<std::mutex> lock(s_->mu);
    s_->subscribers.erase(peer_);
    s_->replies.erase(peer_);
  }

  absl::StatusOr<proto::Envelope> Request(proto::Envelope request,
                                          std::chrono::milliseconds timeout) override {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    const uint64_t id = next_request_id_++;
    request.set_protocol(kProtocolVersion);
    request.set_request_id(id);
    std::unique_lock<std::mutex> lock(s_->mu);
    if (!s_->learner_bound) {
      s_->cv.wait_until(lock, deadline, [&] { return s_->learner_bound; });
      if (!s_->learner_bound) {
        return absl::UnavailableError("cannot reach the learner at fake://learner (no connection)");
      }
    }
    s_->replies[peer_].clear();  // late replies to earlier requests
    s_->requests.push_back({peer_, request.SerializeAsString()});
    ++s_->counts.requests;
    s_->cv.notify_all();
    while (true) {
      std::deque<std::string>& mine = s_->replies[peer_];
      while (!mine.empty()) {
        std::string bytes = std::move(mine.front());
        mine.pop_front();
        absl::StatusOr<proto::Envelope> env = ParseEnvelope(bytes.data(), bytes.size());
        if (!env.ok()) return env.status();
        if (env->request_id() == id) return env;
      }
      if (s_->cv.wait_until(lock, deadline) == std::cv_status::timeout && s_->replies[peer_].empty()) {
        return absl::DeadlineExceededError(
            absl::StrCat("no reply from the learner at fake://learner within ", timeout.count(), " ms"));
      }
    }
  }

  absl::Status OpenData(int, int, const proto::ActorConfig&) override {
    std::lock_guard<std::mutex> lock(s_->mu);
    s_->subscribers.emplace(peer_, std::nullopt);
    return absl::OkStatus();
  }

  bool SendChunk(const std::string& bytes, std::chrono::milliseconds wait) override {
    std::unique_lock<std::mutex> lock(s_->mu);
    const bool room = s_->cv.wait_for(lock, wait, [&] {
      return s_->learner_bound && static_cast<int>(s_->chunks.size()) < s_->chunk_capacity;
    });
    if (!room) return false;
    ++s_->counts.chunks_sent;
    if (s_->Draw(s_->faults.drop)) {
      ++s_->counts.dropped;
      return true;
    }
    std::string c = bytes;
    const bool twice = s_->Draw(s_->faults.duplicate);
    if (s_->Draw(s_->faults.corrupt) && !c.empty()) {
      const size_t at = std::uniform_int_distribution<size_t>(0, c.size() - 1)(s_->rng);
      c[at] = static_cast<char>(~c[at]);
      ++s_->counts.corrupted;
    }
    if (!s_->held.has_value() && s_->Draw(s_->faults.reorder)) {
      s_->held = std::move(c);
      ++s_->counts.reordered;
      return true;
    }
    s_->chunks.push_back(c);
    if (twice) {
      s_->chunks.push_back(c);
      ++s_->counts.duplicated;
    }
    if (s_->held.has_value()) {
      s_->chunks.push_back(std::move(*s_->held));
      s_->held.reset();
    }
    s_->cv.notify_all();
    return true;
  }

  std::optional<std::string> NextBroadcast(std::chrono::milliseconds wait) override {
    std::unique_lock<std::mutex> lock(s_->mu);
    auto it = s_->subscribers.find(peer_);
    if (it == s_->subscribers.end()) return std::nullopt;
    s_->cv.wait_for(lock, wait, [&] { return it->second.has_value(); });
    if (!it->second.has_value()) return std::nullopt;
    std::string w = std::move(*it->second);
    it->second.reset();
    return w;
  }

 private:
  std::shared_ptr<State> s_;
  std::string peer_;
  uint64_t next_request_id_ = 1;
};

}  // namespace

FakeNetwork::FakeNetwork(int chunk_capacity) : state_(std::make_shared<State>(chunk_capacity)) {}
FakeNetwork::~FakeNetwork() = default;

void FakeNetwork::SetChunkFaults(const ChunkFaults& faults) {
  std::lock_guard<std::mutex> lock(state_->mu);
  state_->faults = faults;
  state_->rng.seed(faults.seed);
}

FakeNetworkCounts FakeNetwork::counts() const {
  std::lock_guard<std::mutex> lock(state_->mu);
  return state_->counts;
}

std::unique_ptr<LearnerTransport> FakeNetwork::NewLearnerTransport() {
  return std::make_unique<FakeLearnerTransport>(state_);
}

std::unique_ptr<ActorTransport> FakeNetwork::NewActorTransport() {
  return std::make_unique<FakeActorTransport>(state_);
}

}  // namespace avdrl::service
