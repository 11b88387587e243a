// avdrl-actor: steps env copies with the learner's current policy and streams trajectories to it.
// Needs only the learner's control address; everything else comes from the learner.
#include <csignal>
#include <iostream>
#include <memory>

#include "CLI/CLI.hpp"
#include "absl/strings/str_cat.h"
#include "actor/actor.h"
#include "common/service/endpoint.h"
#include "common/service/metrics_http.h"
#include "common/service/curve_keys.h"
#include "common/service/service_metrics.h"
#include "spdlog/spdlog.h"

namespace {

std::atomic<bool> g_stop{false};
void OnSignal(int) { g_stop = true; }

int Fail(const std::string& what) {
  std::cerr << "avdrl-actor: error: " << what << "\n";
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "avdrl-actor: runs env copies with the learner's policy and streams trajectories.\n"
      "With a CURVE learner pass --curve-secret-key (this actor's NAME.key, whose .pub is on the\n"
      "learner's allow-list) and --curve-server-key (the learner's .pub). --metrics-bind serves\n"
      "Prometheus metrics and /healthz, /readyz. SIGINT/SIGTERM: stop; SIGUSR1 is ignored."};
  avdrl::actor::ActorOptions options;
  app.add_option("--learner", options.learner,
                 "the learner's control socket, tcp://HOST:PORT (or HOST:PORT)")
      ->required();
  app.add_option("--envs", options.num_envs, "env copies to run (0: all the learner has free)")
      ->check(CLI::Range(0, 4096))
      ->capture_default_str();
  app.add_option("--threads", options.threads, "threads stepping the env copies")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  app.add_option("--hostname", options.hostname, "name reported to the learner (default: hostname)");
  double give_up_s = 0;
  app.add_option("--give-up-after-s", give_up_s,
                 "exit when no learner answers for this long (0: keep retrying forever)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  std::string curve_key, curve_server_key, metrics_bind;
  auto* key_opt = app.add_option("--curve-secret-key", curve_key,
                                 "this actor's CURVE key pair (NAME.key from avdrl-keygen)")
                      ->check(CLI::ExistingFile);
  auto* server_opt = app.add_option("--curve-server-key", curve_server_key,
                                    "the learner's CURVE public key (learner.pub)")
                         ->check(CLI::ExistingFile);
  key_opt->needs(server_opt);
  server_opt->needs(key_opt);
  app.add_option("--metrics-bind", metrics_bind,
                 "serve Prometheus metrics, /healthz and /readyz on HOST:PORT (e.g. 0.0.0.0:9101)");
  CLI11_PARSE(app, argc, argv);
  options.give_up_after = std::chrono::milliseconds(static_cast<int64_t>(give_up_s * 1000));

  // HOST:PORT means tcp://HOST:PORT; other schemes and malformed addresses are refused here.
  absl::StatusOr<avdrl::service::Endpoint> learner = avdrl::service::ParseConnectEndpoint(options.learner);
  if (!learner.ok()) return Fail(absl::StrCat("--learner: ", learner.status().message()));
  options.learner = learner->ToString();
  avdrl::service::SocketSetup socket_setup;
  if (!curve_key.empty()) {
    absl::StatusOr<avdrl::service::CurveKeyPair> keys = avdrl::service::ReadKeyPairFile(curve_key);
    if (!keys.ok()) return Fail(std::string(keys.status().message()));
    absl::StatusOr<std::string> server = avdrl::service::ReadPublicKeyFile(curve_server_key);
    if (!server.ok()) return Fail(std::string(server.status().message()));
    socket_setup = avdrl::service::CurveClientSetup(*keys, *server);
    spdlog::info("actor: CURVE on (public key {})", keys->public_key);
  } else if (!learner->IsLoopback()) {
    spdlog::warn("actor: no CURVE keys: traffic to {} is not encrypted", options.learner);
  }

  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  std::signal(SIGUSR1, SIG_IGN);  // Slurm's --signal=USR1 without B: reaches every step
  absl::StatusOr<std::unique_ptr<avdrl::service::ActorTransport>> transport =
      avdrl::service::NewZmqActorTransport(options.learner, socket_setup);
  if (!transport.ok()) return Fail(absl::StrCat("--learner: ", transport.status().message()));
  avdrl::actor::Actor actor(*std::move(transport), options);
  std::shared_ptr<avdrl::service::ActorMetrics> metrics;
  std::unique_ptr<avdrl::service::MetricsHttpServer> metrics_server;  // goes away before `actor`
  if (!metrics_bind.empty()) {
    // Read while the actor runs: plain counters, at worst a scrape sees them a moment old.
    metrics = std::make_shared<avdrl::service::ActorMetrics>([&actor, &options] {
      avdrl::service::ActorSample s;
      s.actor_id = actor.actor_id();
      s.env_steps = actor.env_steps();
      s.chunks_sent = actor.chunks_sent();
      s.registrations = actor.registrations();
      s.policy_version = actor.version();
      s.envs = options.num_envs;
      s.threads = options.threads;
      return s;
    });
    avdrl::service::MetricsHttpServer::Options ho;
    ho.bind = metrics_bind;
    ho.collectables = {metrics};
    ho.ready = [m = metrics.get()] { return m->Ready(); };
    absl::StatusOr<std::unique_ptr<avdrl::service::MetricsHttpServer>> ms =
        avdrl::service::MetricsHttpServer::Start(std::move(ho));
    if (!ms.ok()) return Fail(std::string(ms.status().message()));
    metrics_server = std::move(*ms);
    spdlog::info("actor: metrics on {}/metrics", metrics_server->Url());
  }
  const absl::Status status = actor.Run(&g_stop);
  metrics_server.reset();
  spdlog::info("actor {}: {} env steps, {} chunks sent, {} registrations", actor.actor_id(),
               actor.env_steps(), actor.chunks_sent(), actor.registrations());
  if (!status.ok()) {
    std::cerr << "avdrl-actor: error: " << status.message() << "\n";
    return 1;
  }
  return 0;
}
