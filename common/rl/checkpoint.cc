#include "common/rl/checkpoint.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <system_error>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "google/protobuf/io/coded_stream.h"
#include "google/protobuf/io/zero_copy_stream_impl_lite.h"
#include "zlib.h"
#include "common/nn/model_spec.h"
#include "common/util/proto_io.h"

namespace avdrl::rl {
namespace {

constexpr char kLatestName[] = "latest.pb";
constexpr char kPrefix[] = "ckpt-";
constexpr char kSuffix[] = ".pb";

template <typename Repeated>
absl::Status CheckFinite(const Repeated& values, int64_t expected, const std::string& what) {
  if (values.size() != expected) {
    return absl::DataLossError(
        absl::StrCat("checkpoint ", what, " has ", values.size(), " values, expected ", expected));
  }
  for (int k = 0; k < values.size(); ++k) {
    if (!std::isfinite(values.Get(k))) {
      return absl::DataLossError(absl::StrCat("checkpoint ", what, "[", k, "] is not finite"));
    }
  }
  return absl::OkStatus();
}

absl::Status CheckModel(const proto::ModelSpec& spec, const google::protobuf::RepeatedField<float>& params,
                        const std::string& what) {
  if (absl::Status s = nn::ValidateModelSpec(spec); !s.ok()) {
    return absl::DataLossError(absl::StrCat("checkpoint ", what, " spec: ", s.message()));
  }
  return CheckFinite(params, spec.parameter_count(), what + " parameters");
}

bool ParseNumber(const std::string& name, int64_t* number) {
  const std::string prefix = kPrefix, suffix = kSuffix;
  if (name.size() <= prefix.size() + suffix.size() || name.rfind(prefix, 0) != 0 ||
      name.compare(name.size() - suffix.size(), suffix.size(), suffix) != 0) {
    return false;
  }
  const std::string digits = name.substr(prefix.size(), name.size() - prefix.size() - suffix.size());
  if (digits.empty() || !std::all_of(digits.begin(), digits.end(), [](char c) { return c >= '0' && c <= '9'; })) {
    return false;
  }
  // At most 18 digits fit int64 whatever they are; longer names are not checkpoints.
  if (digits.size() > 18) return false;
  *number = std::stoll(digits);
  return true;
}

}  // namespace

proto::Checkpoint MakeCheckpoint(const proto::RunConfig& config, const proto::ModelSpec& spec,
                                 const TrainingState& state, const proto::ModelWeights* expert) {
  proto::Checkpoint c;
  c.set_format_version(kCheckpointFormatVersion);
  *c.mutable_config() = config;
  *c.mutable_spec() = spec;
  c.mutable_parameters()->Add(state.params.begin(), state.params.end());
  proto::AdamState* adam = c.mutable_adam();
  adam->mutable_m()->Add(state.adam.m().begin(), state.adam.m().end());
  adam->mutable_v()->Add(state.adam.v().begin(), state.adam.v().end());
  adam->set_step(state.adam.step());
  *c.mutable_counters() = state.counters;
  c.mutable_rng()->set_learner(state.learner_rng.SaveState());
  for (const Rng& r : state.noise_rngs) c.mutable_rng()->add_action_noise(r.SaveState());
  if (expert != nullptr) *c.mutable_expert() = *expert;
  if (state.obs_normalizer.has_value()) *c.mutable_obs_normalizer() = state.obs_normalizer->ToProto();
  return c;
}

uint32_t CheckpointCrc(const proto::Checkpoint& checkpoint) {
  proto::Checkpoint copy = checkpoint;
  copy.clear_crc32();
  std::string bytes;
  {
    google::protobuf::io::StringOutputStream stream(&bytes);
    google::protobuf::io::CodedOutputStream out(&stream);
    out.SetSerializationDeterministic(true);
    copy.SerializeWithCachedSizes(&out);
  }
  return static_cast<uint32_t>(
      crc32(crc32(0L, Z_NULL, 0), reinterpret_cast<const Bytef*>(bytes.data()), static_cast<uInt>(bytes.size())));
}

bool CheckpointCrcMatches(const proto::Checkpoint& checkpoint) {
  return !checkpoint.has_crc32() || checkpoint.crc32() == CheckpointCrc(checkpoint);
}

absl::Status ValidateCheckpoint(const proto::Checkpoint& c) {
  if (!CheckpointCrcMatches(c)) {
    return absl::DataLossError(absl::StrFormat(
        "checkpoint checksum mismatch (stored %08x, computed %08x): the file is corrupt", c.crc32(), CheckpointCrc(c)));
  }
  if (c.format_version() != kCheckpointFormatVersion) {
    return absl::DataLossError(absl::StrCat("checkpoint format_version ", c.format_version(),
                                            " is not supported (", kCheckpointFormatVersion, " is)"));
  }
  if (absl::Status s = CheckModel(c.spec(), c.parameters(), "model"); !s.ok()) return s;
  const int64_t n = c.spec().parameter_count();
  if (absl::Status s = CheckFinite(c.adam().m(), n, "adam.m"); !s.ok()) return s;
  if (absl::Status s = CheckFinite(c.adam().v(), n, "adam.v"); !s.ok()) return s;
  if (c.adam().step() < 0) return absl::DataLossError("checkpoint adam.step is negative");
  Rng probe;
  if (!probe.LoadState(c.rng().learner())) {
    return absl::DataLossError("checkpoint rng.learner does not parse");
  }
  for (int k = 0; k < c.rng().action_noise_size(); ++k) {
    if (!probe.LoadState(c.rng().action_noise(k))) {
      return absl::DataLossError(absl::StrCat("checkpoint rng.action_noise[", k, "] does not parse"));
    }
  }
  if (c.has_expert()) {
    if (absl::Status s = CheckModel(c.expert().spec(), c.expert().parameters(), "expert"); !s.ok()) {
      return s;
    }
  }
  if (c.has_obs_normalizer()) {
    ObsNormalizer n;
    if (absl::Status s = ObsNormalizer::FromProto(c.obs_normalizer(), &n); !s.ok()) return s;
  }
  // The statistics are there exactly when the run normalises: otherwise a resume would silently
  // train with or without normalisation against its config.
  if (c.config().train().normalize_observations() != c.has_obs_normalizer()) {
    return absl::DataLossError(c.has_obs_normalizer()
                                   ? "obs_normalizer present but train.normalize_observations is off"
                                   : "train.normalize_observations is on but the checkpoint has no obs_normalizer");
  }
  return absl::OkStatus();
}

TrainingState RestoreTrainingState(const proto::Checkpoint& c, const nn::AdamOptions& adam_options) {
  TrainingState s;
  s.params.assign(c.parameters().begin(), c.parameters().end());
  s.adam = nn::Adam(static_cast<int64_t>(s.params.size()), adam_options);
  // Sizes were validated.
  (void)s.adam.Restore(std::vector<float>(c.adam().m().begin(), c.adam().m().end()),
                       std::vector<float>(c.adam().v().begin(), c.adam().v().end()), c.adam().step());
  s.counters = c.counters();
  s.learner_rng.LoadState(c.rng().learner());
  for (const std::string& state : c.rng().action_noise()) {
    s.noise_rngs.emplace_back();
    s.noise_rngs.back().LoadState(state);
  }
  if (c.has_obs_normalizer()) {
    s.obs_normalizer.emplace();
    (void)ObsNormalizer::FromProto(c.obs_normalizer(), &*s.obs_normalizer);  // validated
  }
  return s;
}

absl::StatusOr<proto::Checkpoint> ReadCheckpoint(const std::string& path) {
  proto::Checkpoint c;
  if (absl::Status s = ReadBinaryProtoFile(path, &c); !s.ok()) return s;
  if (absl::Status s = ValidateCheckpoint(c); !s.ok()) {
    return absl::Status(s.code(), absl::StrCat(path, ": ", s.message()));
  }
  return c;
}

absl::StatusOr<proto::ModelWeights> ReadExpertModel(const std::string& path) {
  absl::StatusOr<proto::Checkpoint> c = ReadCheckpoint(path);
  if (!c.ok()) return c.status();
  proto::ModelWeights w;
  *w.mutable_spec() = c->spec();
  *w.mutable_parameters() = c->parameters();
  return w;
}

CheckpointStore::CheckpointStore(std::string dir, int keep) : dir_(std::move(dir)), keep_(keep) {}

std::string CheckpointStore::LatestPath() const { return absl::StrCat(dir_, "/", kLatestName); }

std::string CheckpointStore::NumberedPath(int64_t number) const {
  return absl::StrFormat("%s/%s%010d%s", dir_, kPrefix, number, kSuffix);
}

std::vector<int64_t> CheckpointStore::List() const {
  std::vector<int64_t> numbers;
  std::error_code ec;
  for (const auto& entry : std::filesystem::directory_iterator(dir_, ec)) {
    int64_t number;
    if (entry.is_regular_file() && ParseNumber(entry.path().filename().string(), &number)) {
      numbers.push_back(number);
    }
  }
  std::sort(numbers.begin(), numbers.end());
  return numbers;
}

absl::Status CheckpointStore::Save(const proto::Checkpoint& checkpoint, int64_t number) {
  std::error_code ec;
  std::filesystem::create_directories(dir_, ec);
  if (ec) {
    return absl::InternalError(absl::StrCat("cannot create '", dir_, "': ", ec.message()));
  }
  // Never write what could not be read back: a non-finite model or optimiser state would make
  // every later resume refuse the run.
  for (const auto* values : {&checkpoint.parameters(), &checkpoint.adam().m(), &checkpoint.adam().v()}) {
    for (float v : *values) {
      if (!std::isfinite(v)) {
        return absl::InternalError(absl::StrCat("not writing checkpoint ", number,
                                                ": its parameters or optimiser state are not finite"));
      }
    }
  }
  proto::Checkpoint sealed = checkpoint;
  sealed.set_crc32(CheckpointCrc(checkpoint));
  if (absl::Status s = WriteBinaryProtoFile(NumberedPath(number), sealed); !s.ok()) return s;
  if (absl::Status s = WriteBinaryProtoFile(LatestPath(), sealed); !s.ok()) return s;
  std::vector<int64_t> numbers = List();
  for (size_t k = 0; k + keep_ < numbers.size(); ++k) {
    std::filesystem::remove(NumberedPath(numbers[k]), ec);
    if (ec) {
      return absl::InternalError(
          absl::StrCat("cannot delete '", NumberedPath(numbers[k]), "': ", ec.message()));
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<proto::Checkpoint> CheckpointStore::ReadNewestValid(std::vector<std::string>* skipped,
                                                                   std::string* path_read) const {
  std::vector<std::string> paths;
  if (std::filesystem::exists(LatestPath())) paths.push_back(LatestPath());
  const std::vector<int64_t> numbers = List();
  for (auto it = numbers.rbegin(); it != numbers.rend(); ++it) paths.push_back(NumberedPath(*it));
  if (paths.empty()) return absl::NotFoundError(absl::StrCat("no checkpoint in ", dir_));
  std::vector<std::string> reasons;
  for (const std::string& path : paths) {
    absl::StatusOr<proto::Checkpoint> c = ReadCheckpoint(path);
    if (c.ok()) {
      if (skipped != nullptr) *skipped = reasons;
      if (path_read != nullptr) *path_read = path;
      return c;
    }
    reasons.push_back(std::string(c.status().message()));
  }
  if (skipped != nullptr) *skipped = reasons;
  return absl::DataLossError(absl::StrCat("no valid checkpoint in ", dir_, ": ", absl::StrJoin(reasons, "; ")));
}

int CheckpointStore::RemoveTemporaries() const {
  int removed = 0;
  std::error_code ec;
  for (const auto& entry : std::filesystem::directory_iterator(dir_, ec)) {
    const std::string name = entry.path().filename().string();
    // WriteFileAtomic's temporaries: "." + target name + ".tmp" + 6 characters.
    const size_t at = name.rfind(".tmp");
    if (name.size() > 1 && name[0] == '.' && at != std::string::npos && at + 10 == name.size() &&
        entry.is_regular_file()) {
      std::error_code rm;
      if (std::filesystem::remove(entry.path(), rm)) ++removed;
    }
  }
  return removed;
}

}  // namespace avdrl::rl
