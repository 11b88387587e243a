// avdrl-learner: the distributed learner, and `avdrl-learner status` to look at a running one.
#include <csignal>
#include <filesystem>
#include <iostream>
#include <memory>
#include <set>

#include "CLI/CLI.hpp"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/rl/config.h"
#include "common/rl/config_flags.h"
#include "common/service/control_client.h"
#include "common/service/endpoint.h"
#include "common/service/metrics_http.h"
#include "common/service/curve_server.h"
#include "common/service/service_metrics.h"
#include "learner/learner.h"
#include "common/rl/presets.h"
#include "learner/status_client.h"
#include "spdlog/sinks/stdout_color_sinks.h"
#include "common/util/deferred_file_sink.h"
#include "spdlog/spdlog.h"

namespace {

std::atomic<bool> g_stop{false};
std::atomic<bool> g_checkpoint{false};
void OnStop(int) { g_stop = true; }
void OnCheckpoint(int) { g_checkpoint = true; }

int Fail(const std::string& what) {
  std::cerr << "avdrl-learner: error: " << what << "\n";
  return 1;
}

// GetStatus with a CURVE client key.
absl::StatusOr<avdrl::proto::Status> FetchSecureStatus(const std::string& endpoint,
                                                       const std::string& key_file,
                                                       const std::string& server_key_file,
                                                       std::chrono::milliseconds timeout) {
  absl::StatusOr<avdrl::service::CurveKeyPair> keys = avdrl::service::ReadKeyPairFile(key_file);
  if (!keys.ok()) return keys.status();
  absl::StatusOr<std::string> server = avdrl::service::ReadPublicKeyFile(server_key_file);
  if (!server.ok()) return server.status();
  return avdrl::learner::FetchStatus(endpoint, timeout, avdrl::service::CurveClientSetup(*keys, *server));
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "avdrl-learner: the distributed learner. Binds the trajectory (PULL), weights (PUB) and\n"
      "control (ROUTER) sockets, welcomes actors, runs imitation then PPO with the pieces\n"
      "avdrl-train uses, and writes into the run dir: config.pbtxt, checkpoints/ (ckpt-<version>.pb\n"
      "and latest.pb), metrics.csv (a row per update) and learner.log.\n"
      "Ctrl-C / SIGTERM: final checkpoint, then exit. SIGUSR1: checkpoint now and go on.\n"
      "CURVE (--curve-secret-key + --curve-allow) encrypts all three sockets and admits only the\n"
      "listed client keys; --metrics-bind serves Prometheus metrics and /healthz, /readyz.\n"
      "`avdrl-learner status --connect tcp://HOST:PORT` prints a running learner's state."};
  std::string config_path, run_dir, trajectory_bind, weights_bind, control_bind;
  bool resume = false, insecure = false, auto_resume = false;
  std::string curve_key, curve_allow, metrics_bind, control_local_bind;
  std::string preset;
  int64_t total_env_steps = 0;
  auto* config_opt =
      app.add_option("--config", config_path, "RunConfig in protobuf text format")->check(CLI::ExistingFile);
  app.add_option("--preset", preset,
                 "a built-in RunConfig instead of --config: " + absl::StrJoin(avdrl::rl::PresetNames(), ", ") +
                     " (deploy/configs/<name>.pbtxt; paper: the 2-head attention model, paper_baseline: "
                     "the MLP, *_sb3: with Stable-Baselines3's PPO defaults)")
      ->excludes(config_opt);
  app.add_option("--total-env-steps", total_env_steps,
                 "override train.total_env_steps (e.g. for a short run of a preset)")
      ->check(CLI::PositiveNumber);
  app.add_option("--run-dir", run_dir, "the run's folder (created if missing)");
  auto* resume_opt =
      app.add_flag("--resume", resume, "continue the run in --run-dir from checkpoints/latest.pb");
  app.add_flag("--auto-resume", auto_resume,
               "continue the run when --run-dir holds checkpoints/latest.pb, start it otherwise (for "
               "Slurm requeues and pod restarts)")
      ->excludes(resume_opt);
  app.add_option("--trajectory-bind", trajectory_bind, "override learner.trajectory_bind");
  app.add_option("--weights-bind", weights_bind, "override learner.weights_bind");
  app.add_option("--control-bind", control_bind, "override learner.control_bind");
  app.add_flag("--insecure", insecure,
               "allow binding a non-loopback address without CURVE keys (traffic in the clear)");
  auto* key_opt = app.add_option("--curve-secret-key", curve_key,
                                 "the learner's CURVE key pair (NAME.key from avdrl-keygen): encrypts "
                                 "all three sockets")
                      ->check(CLI::ExistingFile);
  auto* allow_opt = app.add_option("--curve-allow", curve_allow,
                                   "the client public keys let in: a folder of NAME.pub files, or a file "
                                   "with one key per line")
                        ->check(CLI::ExistingPath);
  key_opt->needs(allow_opt);
  allow_opt->needs(key_opt);
  app.add_option("--metrics-bind", metrics_bind,
                 "override learner.metrics_bind: serve Prometheus metrics, /healthz and /readyz on "
                 "HOST:PORT (e.g. 0.0.0.0:9100)");
  app.add_option("--control-local-bind", control_local_bind,
                 "override learner.control_local_bind: an extra control endpoint without CURVE, "
                 "loopback only (a sidecar evaluator, status on this machine)");

  avdrl::rl::ConfigOverrides overrides;
  avdrl::rl::AddConfigOverrideFlags(&app, &overrides);

  CLI::App* status = app.add_subcommand("status", "print a running learner's live state");
  std::string connect;
  bool json = false;
  double timeout_s = 3;
  status->add_option("--connect", connect,
                     "the learner's control socket, tcp://HOST:PORT (or HOST:PORT)")->required();
  status->add_flag("--json", json, "print JSON instead of text");
  status->add_option("--timeout-s", timeout_s, "deadline of the request")
      ->check(CLI::PositiveNumber)->capture_default_str();
  std::string status_key, status_server_key;
  auto* skey = status->add_option("--curve-secret-key", status_key,
                                  "this client's CURVE key pair (NAME.key), for a learner with CURVE")
                   ->check(CLI::ExistingFile);
  auto* sserver = status->add_option("--curve-server-key", status_server_key,
                                     "the learner's public key (learner.pub)")
                      ->check(CLI::ExistingFile);
  skey->needs(sserver);
  sserver->needs(skey);
  CLI11_PARSE(app, argc, argv);

  if (status->parsed()) {
    // HOST:PORT means tcp://HOST:PORT; anything else that is not a tcp endpoint is refused here.
    absl::StatusOr<avdrl::service::Endpoint> ep = avdrl::service::ParseConnectEndpoint(connect);
    if (!ep.ok()) return Fail(absl::StrCat("--connect: ", ep.status().message()));
    connect = ep->ToString();
    const auto timeout = std::chrono::milliseconds(static_cast<int64_t>(timeout_s * 1000));
    absl::StatusOr<avdrl::proto::Status> st =
        status_key.empty() ? avdrl::learner::FetchStatus(connect, timeout)
                           : FetchSecureStatus(connect, status_key, status_server_key, timeout);
    if (!st.ok()) return Fail(std::string(st.status().message()));
    std::cout << (json ? avdrl::learner::StatusToJson(*st) : avdrl::learner::FormatStatus(*st));
    return 0;
  }
  if ((config_path.empty() && preset.empty()) || run_dir.empty()) {
    return Fail("--run-dir and one of --config / --preset are required (or use the status "
                "subcommand); see --help");
  }
  if (total_env_steps > 0) {
    overrides.sets.insert(overrides.sets.begin(), absl::StrCat("train.total_env_steps=", total_env_steps));
  }
  absl::StatusOr<avdrl::proto::RunConfig> config = avdrl::rl::LoadConfigOrPreset(config_path, preset, overrides);
  if (!config.ok()) return Fail(std::string(config.status().message()));
  avdrl::proto::LearnerConfig* lc = config->mutable_learner();
  if (!trajectory_bind.empty()) lc->set_trajectory_bind(trajectory_bind);
  if (!weights_bind.empty()) lc->set_weights_bind(weights_bind);
  if (!control_bind.empty()) lc->set_control_bind(control_bind);
  if (!metrics_bind.empty()) lc->set_metrics_bind(metrics_bind);
  if (!control_local_bind.empty()) lc->set_control_local_bind(control_local_bind);
  if (absl::Status s = avdrl::learner::ValidateServiceConfig(*config); !s.ok()) {
    return Fail(std::string(s.message()));
  }
  const bool curve = !curve_key.empty();
  for (const std::string& addr : {lc->trajectory_bind(), lc->weights_bind(), lc->control_bind()}) {
    absl::StatusOr<avdrl::service::Endpoint> ep = avdrl::service::ParseEndpoint(addr, true);
    if (!ep.ok()) return Fail(std::string(ep.status().message()));
    if (!ep->IsLoopback() && !insecure && !curve) {
      return Fail("binding " + addr +
                  " exposes the learner beyond this machine without CURVE keys; configure keys "
                  "(--curve-secret-key, --curve-allow) or pass --insecure");
    }
  }
  if (!lc->metrics_bind().empty()) {
    if (absl::StatusOr<avdrl::service::HttpBind> b = avdrl::service::ParseHttpBind(lc->metrics_bind()); !b.ok()) {
      return Fail(absl::StrCat("learner.metrics_bind: ", b.status().message()));
    }
  }
  if (auto_resume) {
    resume = std::filesystem::exists(std::filesystem::path(run_dir) / "checkpoints" / "latest.pb");
  }

  auto console = std::make_shared<spdlog::sinks::stdout_color_sink_mt>();
  // learner.log opens once the learner owns the run dir (its lock and binds succeeded): a learner
  // that fails to start next to a live one writes nothing into that run's dir.
  auto file = std::make_shared<avdrl::util::DeferredFileSink>();
  auto log = std::make_shared<spdlog::logger>("learner", spdlog::sinks_init_list{console, file});
  log->flush_on(spdlog::level::info);
  spdlog::set_default_logger(log);
  if (!overrides.empty()) {
    log->info("config {} with {}", preset.empty() ? config_path : "preset " + preset, overrides.ToString());
  }
  if (insecure && !curve) log->warn("--insecure: traffic to and from this learner is not encrypted");
  if (auto_resume) {
    log->info("--auto-resume: {}", resume ? "continuing the run from checkpoints/latest.pb"
                                          : "no checkpoint in the run dir, starting the run");
  }

  std::signal(SIGINT, OnStop);
  std::signal(SIGTERM, OnStop);
  std::signal(SIGUSR1, OnCheckpoint);
  avdrl::learner::LearnerOptions options;
  options.run_dir = run_dir;
  options.resume = resume;
  options.stop = &g_stop;
  options.checkpoint_now = &g_checkpoint;
  options.on_run_dir_ready = [&file, &run_dir] { file->Open(run_dir + "/learner.log"); };
  // Declared in this order so that they go away in the other: metrics, then the ZAP handler (only
  // after RunLearner closed the sockets it guards), then the context.
  zmq::context_t context;
  avdrl::service::LearnerTransportOptions transport =
      avdrl::service::LearnerTransportOptions::FromConfig(*lc);
  std::unique_ptr<avdrl::service::CurveServer> curve_server;
  if (curve) {
    absl::StatusOr<avdrl::service::CurveKeyPair> keys = avdrl::service::ReadKeyPairFile(curve_key);
    if (!keys.ok()) return Fail(std::string(keys.status().message()));
    absl::StatusOr<std::set<std::string>> allowed = avdrl::service::ReadAllowList(curve_allow);
    if (!allowed.ok()) return Fail(std::string(allowed.status().message()));
    avdrl::service::CurveServer::Options co;
    co.keys = *keys;
    co.allowed = *allowed;
    absl::StatusOr<std::unique_ptr<avdrl::service::CurveServer>> cs =
        avdrl::service::CurveServer::Start(&context, std::move(co));
    if (!cs.ok()) return Fail(std::string(cs.status().message()));
    curve_server = std::move(*cs);
    transport.setup = curve_server->AsSocketSetup();
    log->info("CURVE on: public key {}, {} client key(s) allowed ({})", keys->public_key, allowed->size(),
              curve_allow);
  }
  std::shared_ptr<avdrl::service::LearnerMetrics> metrics;
  std::unique_ptr<avdrl::service::MetricsHttpServer> metrics_server;
  if (!lc->metrics_bind().empty()) {
    avdrl::service::LearnerMetrics::Options mo;
    mo.stall_after = std::chrono::milliseconds(static_cast<int64_t>(lc->health_stall_s() * 1000));
    if (curve_server) mo.auth = [cs = curve_server.get()] { return cs->counts(); };
    metrics = std::make_shared<avdrl::service::LearnerMetrics>(mo);
    avdrl::service::MetricsHttpServer::Options ho;
    ho.bind = lc->metrics_bind();
    ho.collectables = {metrics};
    ho.health = [m = metrics.get()] { return m->Health(); };
    ho.ready = [m = metrics.get()] { return m->Ready(); };
    absl::StatusOr<std::unique_ptr<avdrl::service::MetricsHttpServer>> ms =
        avdrl::service::MetricsHttpServer::Start(std::move(ho));
    if (!ms.ok()) return Fail(std::string(ms.status().message()));
    metrics_server = std::move(*ms);
    options.on_update = [m = metrics.get()](const std::map<std::string, double>& row) { m->OnUpdate(row); };
    options.on_status = [m = metrics.get()](const avdrl::proto::Status& st) { m->OnStatus(st); };
    log->info("metrics: {}/metrics (port {}), health {}/healthz, readiness {}/readyz", metrics_server->Url(),
              metrics_server->port(), metrics_server->Url(), metrics_server->Url());
  }
  if (absl::Status s = avdrl::learner::RunLearner(
          *config, options, avdrl::service::NewZmqLearnerTransport(std::move(transport), &context), log);
      !s.ok()) {
    log->error("{}", s.ToString());
    return 1;
  }
  return 0;
}
