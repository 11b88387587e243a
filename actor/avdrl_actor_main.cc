// avdrl-actor: steps env copies with the learner's current policy and streams trajectories to it.
// Needs only the learner's control address; everything else comes from the learner.
#include <csignal>
#include <iostream>

#include "CLI/CLI.hpp"
#include "actor/actor.h"
#include "spdlog/spdlog.h"

namespace {

std::atomic<bool> g_stop{false};
void OnSignal(int) { g_stop = true; }

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"avdrl-actor: runs env copies with the learner's policy and streams trajectories"};
  avdrl::actor::ActorOptions options;
  app.add_option("--learner", options.learner, "the learner's control socket, tcp://HOST:PORT")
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
  CLI11_PARSE(app, argc, argv);
  options.give_up_after = std::chrono::milliseconds(static_cast<int64_t>(give_up_s * 1000));

  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  zmq::context_t context;
  avdrl::actor::Actor actor(&context, options);
  const absl::Status status = actor.Run(&g_stop);
  spdlog::info("actor {}: {} env steps, {} chunks sent, {} registrations", actor.actor_id(),
               actor.env_steps(), actor.chunks_sent(), actor.registrations());
  if (!status.ok()) {
    std::cerr << "avdrl-actor: error: " << status.message() << "\n";
    return 1;
  }
  return 0;
}
