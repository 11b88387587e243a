#include "common/rl/run_start.h"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

#include <cmath>
#include <algorithm>
#include <filesystem>

#include "absl/strings/str_cat.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "common/util/files.h"
#include "common/nn/init.h"
#include "common/rl/imitation.h"
#include "common/rl/ppo.h"
#include "common/rl/seeds.h"
#include "common/util/proto_io.h"
#include "google/protobuf/util/message_differencer.h"

namespace avdrl::rl {

bool SameRun(const proto::RunConfig& a, const proto::RunConfig& b) {
  proto::RunConfig x = a, y = b;
  for (proto::RunConfig* c : {&x, &y}) {
    c->mutable_train()->clear_total_env_steps();
    c->mutable_train()->clear_checkpoint_every_updates();
    c->mutable_train()->clear_keep_checkpoints();
    c->clear_learner();
    c->clear_actor();
  }
  return google::protobuf::util::MessageDifferencer::Equivalent(x, y);
}

std::string FormatMetricValue(double v) {
  if (std::isnan(v)) return "nan";
  return absl::StrFormat("%.9g", v);
}

absl::StatusOr<std::unique_ptr<RunDirLock>> RunDirLock::Acquire(const std::string& run_dir) {
  const std::string path = absl::StrCat(run_dir, "/.lock");
  const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0) return absl::InternalError(absl::StrCat("cannot open ", path, ": ", std::strerror(errno)));
  if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
    char buf[32] = {0};
    const ssize_t n = ::pread(fd, buf, sizeof(buf) - 1, 0);
    ::close(fd);
    std::string pid = n > 0 ? std::string(buf, static_cast<size_t>(n)) : std::string("?");
    while (!pid.empty() && (pid.back() == '\n' || pid.back() == ' ')) pid.pop_back();
    return absl::FailedPreconditionError(absl::StrCat("run dir '", run_dir, "' is in use by another process (pid ",
                                                      pid, ", holding ", path, "); stop it or choose another --run-dir"));
  }
  const std::string pid = absl::StrCat(::getpid(), "\n");
  if (::ftruncate(fd, 0) != 0 || ::pwrite(fd, pid.data(), pid.size(), 0) < 0) {
    // The lock holds without the pid; only the message of a second process loses it.
  }
  return std::unique_ptr<RunDirLock>(new RunDirLock(fd));
}

RunDirLock::~RunDirLock() { ::close(fd_); }

absl::StatusOr<int> TruncateMetricsCsv(const std::string& path, int64_t version) {
  if (!std::filesystem::exists(path)) return 0;
  absl::StatusOr<std::string> text = ReadFile(path);
  if (!text.ok()) return text.status();
  std::vector<absl::string_view> lines = absl::StrSplit(*text, '\n', absl::SkipEmpty());
  if (lines.empty()) return 0;
  const std::vector<absl::string_view> header = absl::StrSplit(lines[0], ',');
  const auto col = std::find(header.begin(), header.end(), "policy_version");
  if (col == header.end()) {
    return absl::DataLossError(absl::StrCat(path, " has no policy_version column"));
  }
  const size_t k = static_cast<size_t>(col - header.begin());
  std::string kept = absl::StrCat(lines[0], "\n");
  int dropped = 0;
  for (size_t i = 1; i < lines.size(); ++i) {
    const std::vector<absl::string_view> cells = absl::StrSplit(lines[i], ',');
    int64_t v = 0;
    // A row that is torn (a crash mid-write) or after the checkpoint is dropped.
    if (cells.size() != header.size() || !absl::SimpleAtoi(cells[k], &v) || v > version) {
      ++dropped;
      continue;
    }
    absl::StrAppend(&kept, lines[i], "\n");
  }
  if (dropped == 0) return 0;
  if (absl::Status s = WriteFileAtomic(path, kept); !s.ok()) return s;
  return dropped;
}

absl::StatusOr<RunStart> StartRun(const proto::RunConfig& config, const proto::ModelSpec& spec,
                                  const std::string& run_dir, const CheckpointStore& store,
                                  bool resume) {
  const proto::TrainConfig& train = config.train();
  std::error_code ec;
  std::filesystem::create_directories(run_dir, ec);
  if (ec) {
    return absl::InternalError(absl::StrCat("cannot create run dir '", run_dir, "': ", ec.message()));
  }
  absl::StatusOr<std::unique_ptr<RunDirLock>> lock = RunDirLock::Acquire(run_dir);
  if (!lock.ok()) return lock.status();
  const bool has_checkpoint = std::filesystem::exists(store.LatestPath()) || !store.List().empty();
  const nn::AdamOptions ppo_adam = PpoOptions::FromProto(config.ppo()).adam;
  const nn::AdamOptions imitation_adam = ImitationOptions::FromProto(config.imitation()).adam;
  RunStart start;
  start.lock = std::move(*lock);
  if (resume) {
    if (!has_checkpoint) {
      return absl::NotFoundError(absl::StrCat("--resume: no checkpoint at ", store.LatestPath()));
    }
    std::vector<std::string> skipped;
    absl::StatusOr<proto::Checkpoint> ckpt = store.ReadNewestValid(&skipped, &start.resumed_from);
    for (const std::string& why : skipped) start.notes.push_back(absl::StrCat("skipped an invalid checkpoint: ", why));
    if (!ckpt.ok()) return absl::Status(ckpt.status().code(), absl::StrCat("--resume: ", ckpt.status().message()));
    if (!SameRun(ckpt->config(), config)) {
      return absl::InvalidArgumentError(absl::StrCat(
          "--resume: the config differs from the run's (", run_dir, "/", kRunConfigName,
          ") in more than train.total_env_steps / checkpoint_every_updates / keep_checkpoints "
          "and the learner/actor sections"));
    }
    if (ckpt->spec().SerializeAsString() != spec.SerializeAsString()) {
      return absl::InvalidArgumentError("--resume: the checkpoint's model spec is not the config's");
    }
    if (ckpt->rng().action_noise_size() != train.num_envs()) {
      return absl::InvalidArgumentError("--resume: the checkpoint has a different number of envs");
    }
    const bool imitation = ckpt->counters().phase() == proto::PHASE_IMITATION;
    start.state = RestoreTrainingState(*ckpt, imitation ? imitation_adam : ppo_adam);
    if (ckpt->has_expert()) start.expert = ckpt->expert();
    start.resumed = true;
    start.resumed_version = ckpt->counters().policy_version();
  } else {
    if (has_checkpoint) {
      return absl::FailedPreconditionError(absl::StrCat(
          "run dir '", run_dir, "' already holds a run (", store.LatestPath(),
          "); pass --resume to continue it or choose another --run-dir"));
    }
    start.state.params = nn::InitialParameters(spec, InitSeed(train.seed()));
    if (train.normalize_observations()) start.state.obs_normalizer.emplace();
    const bool imitation = train.imitation_env_steps() > 0;
    start.state.adam = nn::Adam(spec.parameter_count(), imitation ? imitation_adam : ppo_adam);
    start.state.counters.set_phase(imitation ? proto::PHASE_IMITATION : proto::PHASE_PPO);
    start.state.learner_rng = Rng(LearnerSeed(train.seed()));
    for (int i = 0; i < train.num_envs(); ++i) {
      start.state.noise_rngs.emplace_back(ActionNoiseSeed(train.seed(), i));
    }
  }
  if (start.state.counters.phase() == proto::PHASE_IMITATION && !start.expert.has_value()) {
    absl::StatusOr<proto::ModelWeights> expert = ReadExpertModel(train.expert_checkpoint());
    if (!expert.ok()) {
      return absl::InvalidArgumentError(
          absl::StrCat("train.expert_checkpoint: ", expert.status().message()));
    }
    start.expert = *expert;
    if (!start.resumed && config.imitation().inherit_log_std()) {
      if (absl::Status s = InheritLogStd(*start.expert, spec, &start.state.params); !s.ok()) {
        return absl::InvalidArgumentError(absl::StrCat("imitation.inherit_log_std: ", s.message()));
      }
    }
  }
  return start;
}

absl::Status InheritLogStd(const proto::ModelWeights& expert, const proto::ModelSpec& spec,
                           std::vector<float>* params) {
  auto find = [](const proto::ModelSpec& s) -> const proto::TensorInfo* {
    for (const proto::TensorInfo& t : s.tensors()) {
      if (t.role() == proto::ROLE_LOG_STD) return &t;
    }
    return nullptr;
  };
  const proto::TensorInfo* from = find(expert.spec());
  const proto::TensorInfo* to = find(spec);
  if (from == nullptr || to == nullptr) return absl::InvalidArgumentError("a model without a log-std tensor");
  const int64_t n = to->shape_size() == 1 ? to->shape(0) : -1;
  if (from->shape_size() != 1 || from->shape(0) != n) {
    return absl::InvalidArgumentError("the expert's log-std has another shape than the student's");
  }
  if (from->offset() < 0 || from->offset() + n > expert.parameters_size() || to->offset() < 0 ||
      to->offset() + n > static_cast<int64_t>(params->size())) {
    return absl::InvalidArgumentError("a log-std tensor lies outside its parameter vector");
  }
  for (int64_t k = 0; k < n; ++k) {
    (*params)[to->offset() + k] = expert.parameters(static_cast<int>(from->offset() + k));
  }
  return absl::OkStatus();
}

absl::Status CommitRunStart(const proto::RunConfig& config, const std::string& run_dir,
                            const CheckpointStore& store, RunStart* start) {
  if (!start->resumed) return WriteTextProtoFile(absl::StrCat(run_dir, "/", kRunConfigName), config);
  if (const int removed = store.RemoveTemporaries(); removed > 0) {
    start->notes.push_back(absl::StrCat("removed ", removed, " temporary file(s) of interrupted checkpoint writes"));
  }
  absl::StatusOr<int> dropped =
      TruncateMetricsCsv(absl::StrCat(run_dir, "/metrics.csv"), start->resumed_version);
  if (!dropped.ok()) return dropped.status();
  if (*dropped > 0) {
    start->notes.push_back(absl::StrCat("metrics.csv: dropped ", *dropped, " row(s) after policy version ",
                                        start->resumed_version, " (redone from the checkpoint)"));
  }
  return absl::OkStatus();
}

}  // namespace avdrl::rl
