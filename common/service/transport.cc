#include "common/service/transport.h"

#include <utility>

#include "absl/strings/str_cat.h"
#include "common/service/control_client.h"
#include "common/service/endpoint.h"

namespace avdrl::service {
namespace {

using namespace std::chrono_literals;

// Never wait longer than this for a chunk to leave when the actor's PUSH socket closes.
constexpr std::chrono::milliseconds kPushLinger{200};

class ZmqActorTransport : public ActorTransport {
 public:
  ZmqActorTransport(std::string host, const std::string& endpoint, SocketSetup setup)
      : host_(std::move(host)), setup_(std::move(setup)), control_(&context_, endpoint, setup_) {}

  ~ZmqActorTransport() override {
    for (auto* s : {&push_, &sub_}) {
      if (*s) (*s)->close();
    }
  }

  absl::StatusOr<proto::Envelope> Request(proto::Envelope request,
                                          std::chrono::milliseconds timeout) override {
    return control_.Request(std::move(request), timeout);
  }

  absl::Status OpenData(int trajectory_port, int weights_port, const proto::ActorConfig& config) override {
    try {
      if (!push_ || trajectory_port != trajectory_port_) {
        if (push_) push_->close();
        trajectory_port_ = trajectory_port;
        push_ = std::make_unique<zmq::socket_t>(context_, zmq::socket_type::push);
        SetLinger(*push_, kPushLinger);
        push_->set(zmq::sockopt::sndhwm, config.send_hwm());
        // A small kernel buffer too, so that back-pressure reaches the actor within a few chunks.
        push_->set(zmq::sockopt::sndbuf, config.send_buffer_kb() * 1024);
        push_->set(zmq::sockopt::immediate, 1);
        if (setup_) setup_(*push_);
        push_->connect(Endpoint{host_, trajectory_port_}.ToString());
      }
      if (!sub_ || weights_port != weights_port_) {
        if (sub_) sub_->close();
        weights_port_ = weights_port;
        sub_ = std::make_unique<zmq::socket_t>(context_, zmq::socket_type::sub);
        SetLinger(*sub_, 0ms);
        sub_->set(zmq::sockopt::conflate, 1);  // only the newest weights matter
        if (setup_) setup_(*sub_);
        sub_->set(zmq::sockopt::subscribe, "");
        sub_->connect(Endpoint{host_, weights_port_}.ToString());
      }
    } catch (const zmq::error_t& e) {
      return absl::UnavailableError(absl::StrCat("cannot connect to the learner's ports ",
                                                 trajectory_port, "/", weights_port, " on ", host_,
                                                 ": ", e.what()));
    }
    return absl::OkStatus();
  }

  bool SendChunk(const std::string& bytes, std::chrono::milliseconds wait) override {
    if (!push_) return false;
    zmq::pollitem_t item{static_cast<void*>(*push_), 0, ZMQ_POLLOUT, 0};
    Poll(&item, 1, wait);
    if (!(item.revents & ZMQ_POLLOUT)) return false;
    zmq::message_t msg(bytes.data(), bytes.size());
    return TrySend(*push_, msg);
  }

  std::optional<std::string> NextBroadcast(std::chrono::milliseconds wait) override {
    if (!sub_) return std::nullopt;
    zmq::message_t msg;
    if (!TryRecv(*sub_, &msg)) {
      if (wait.count() <= 0) return std::nullopt;
      zmq::pollitem_t item{static_cast<void*>(*sub_), 0, ZMQ_POLLIN, 0};
      Poll(&item, 1, wait);
      if (!TryRecv(*sub_, &msg)) return std::nullopt;
    }
    return std::string(static_cast<const char*>(msg.data()), msg.size());
  }

 private:
  zmq::context_t context_;
  const std::string host_;
  const SocketSetup setup_;
  ControlClient control_;
  std::unique_ptr<zmq::socket_t> push_, sub_;
  int trajectory_port_ = 0, weights_port_ = 0;
};

class ZmqLearnerTransport : public LearnerTransport {
 public:
  ZmqLearnerTransport(LearnerTransportOptions options, zmq::context_t* context)
      : own_context_(context == nullptr ? std::make_unique<zmq::context_t>() : nullptr),
        context_(context == nullptr ? own_context_.get() : context),
        options_(std::move(options)) {}
  ~ZmqLearnerTransport() override { Close(); }

  absl::Status Bind() override {
    if (absl::Status s = Make(zmq::socket_type::pull, options_.trajectory_bind, &pull_, &trajectory_port_);
        !s.ok()) {
      return s;
    }
    if (absl::Status s = Make(zmq::socket_type::pub, options_.weights_bind, &pub_, &weights_port_); !s.ok()) {
      return s;
    }
    return Make(zmq::socket_type::router, options_.control_bind, &router_, &control_port_);
  }
  int trajectory_port() const override { return trajectory_port_; }
  int weights_port() const override { return weights_port_; }
  int control_port() const override { return control_port_; }

  void Wait(std::chrono::milliseconds wait, bool chunks) override {
    zmq::pollitem_t items[2] = {{static_cast<void*>(*router_), 0, ZMQ_POLLIN, 0},
                                {static_cast<void*>(*pull_), 0, ZMQ_POLLIN, 0}};
    Poll(items, chunks ? 2 : 1, wait);
  }

  std::optional<ControlRequest> NextRequest() override {
    zmq::message_t id, body;
    while (true) {
      if (!TryRecv(*router_, &id)) return std::nullopt;
      if (id.more() && TryRecv(*router_, &body)) break;
    }
    while (body.more()) {  // a client sent more frames than one: drop the rest
      zmq::message_t extra;
      if (!TryRecv(*router_, &extra)) break;
    }
    return ControlRequest{std::string(static_cast<const char*>(id.data()), id.size()),
                          std::string(static_cast<const char*>(body.data()), body.size())};
  }

  std::optional<std::string> NextChunk() override {
    zmq::message_t body;
    if (!TryRecv(*pull_, &body)) return std::nullopt;
    return std::string(static_cast<const char*>(body.data()), body.size());
  }

  void Reply(const std::string& peer, const std::string& bytes) override {
    zmq::message_t id(peer.data(), peer.size());
    zmq::message_t body(bytes.data(), bytes.size());
    // A reply to a vanished peer is dropped by ROUTER; that is what we want (it will retry).
    if (TrySend(*router_, id, /*more=*/true)) TrySend(*router_, body);
  }

  void Publish(const std::string& bytes) override {
    zmq::message_t msg(bytes.data(), bytes.size());
    TrySend(*pub_, msg);
  }

  void Close() override {
    for (auto* s : {&pull_, &pub_, &router_}) {
      if (*s) (*s)->close();
      s->reset();
    }
  }

 private:
  absl::Status Make(zmq::socket_type type, const std::string& addr, std::unique_ptr<zmq::socket_t>* out,
                    int* port) {
    auto s = std::make_unique<zmq::socket_t>(*context_, type);
    SetLinger(*s, options_.linger);
    s->set(zmq::sockopt::maxmsgsize, options_.max_message_bytes);
    if (type == zmq::socket_type::pull) {  // options reach connections accepted after bind
      s->set(zmq::sockopt::rcvhwm, options_.receive_hwm);
      s->set(zmq::sockopt::rcvbuf, options_.receive_buffer_bytes);
    }
    if (type == zmq::socket_type::router || type == zmq::socket_type::pub) {
      s->set(zmq::sockopt::sndhwm, options_.send_hwm);
    }
    if (type == zmq::socket_type::router && !options_.control_local_bind.empty()) {
      // Security options only reach later binds: this endpoint stays without CURVE.
      try {
        s->bind(options_.control_local_bind);
      } catch (const zmq::error_t& e) {
        return absl::UnavailableError(
            absl::StrCat("cannot bind ", options_.control_local_bind, ": ", e.what()));
      }
    }
    if (options_.setup) options_.setup(*s);
    try {
      s->bind(addr);
    } catch (const zmq::error_t& e) {
      return absl::UnavailableError(absl::StrCat("cannot bind ", addr, ": ", e.what()));
    }
    *port = BoundPort(*s);
    *out = std::move(s);
    return absl::OkStatus();
  }

  std::unique_ptr<zmq::context_t> own_context_;
  zmq::context_t* context_;
  LearnerTransportOptions options_;
  std::unique_ptr<zmq::socket_t> pull_, pub_, router_;
  int trajectory_port_ = 0, weights_port_ = 0, control_port_ = 0;
};

}  // namespace

absl::StatusOr<std::unique_ptr<ActorTransport>> NewZmqActorTransport(const std::string& endpoint,
                                                                     SocketSetup setup) {
  absl::StatusOr<Endpoint> ep = ParseEndpoint(endpoint);
  if (!ep.ok()) return ep.status();
  return std::unique_ptr<ActorTransport>(new ZmqActorTransport(ep->host, endpoint, std::move(setup)));
}

LearnerTransportOptions LearnerTransportOptions::FromConfig(const proto::LearnerConfig& c) {
  LearnerTransportOptions o;
  o.trajectory_bind = c.trajectory_bind();
  o.weights_bind = c.weights_bind();
  o.control_bind = c.control_bind();
  o.control_local_bind = c.control_local_bind();
  o.max_message_bytes = static_cast<int64_t>(c.max_message_mb()) << 20;
  o.receive_hwm = c.receive_hwm();
  o.receive_buffer_bytes = c.receive_buffer_kb() * 1024;
  o.linger = std::chrono::milliseconds(static_cast<int64_t>(c.linger_s() * 1000));
  return o;
}

std::unique_ptr<LearnerTransport> NewZmqLearnerTransport(LearnerTransportOptions options,
                                                         zmq::context_t* context) {
  return std::make_unique<ZmqLearnerTransport>(std::move(options), context);
}

}  // namespace avdrl::service
