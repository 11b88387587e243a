// Checkpoints (proto/checkpoint.proto): building, validating, writing atomically, keeping the
// newest K numbered files plus latest.pb, and reading them back with checks.
#ifndef AVDRL_COMMON_RL_CHECKPOINT_H_
#define AVDRL_COMMON_RL_CHECKPOINT_H_

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/nn/adam.h"
#include "common/rl/obs_normalizer.h"
#include "common/util/rng.h"
#include "proto/checkpoint.pb.h"

namespace avdrl::rl {

inline constexpr uint32_t kCheckpointFormatVersion = 1;

// Everything that changes while a run trains (the config and spec do not).
struct TrainingState {
  std::vector<float> params;
  nn::Adam adam{0, nn::AdamOptions{}};
  proto::TrainingCounters counters;
  Rng learner_rng;
  std::vector<Rng> noise_rngs;  // one per env copy
  // With train.normalize_observations: the observation statistics (params are folded with them).
  std::optional<ObsNormalizer> obs_normalizer;
};

proto::Checkpoint MakeCheckpoint(const proto::RunConfig& config, const proto::ModelSpec& spec,
                                 const TrainingState& state, const proto::ModelWeights* expert);

// OK when the checkpoint is usable: known format version, a valid spec, parameters (and Adam
// moments, expert parameters) of the right sizes and finite, RNG states that parse. Errors are
// DataLoss naming what is wrong.
absl::Status ValidateCheckpoint(const proto::Checkpoint& checkpoint);

// Restores the TrainingState; adam_options are the run's (they are config, not state).
// REQUIRES: ValidateCheckpoint(checkpoint) is OK.
TrainingState RestoreTrainingState(const proto::Checkpoint& checkpoint,
                                   const nn::AdamOptions& adam_options);

// The CRC-32 of a checkpoint (proto/checkpoint.proto, field crc32), and whether a checkpoint's
// stored one matches (true when it has none: files from before the field).
uint32_t CheckpointCrc(const proto::Checkpoint& checkpoint);
bool CheckpointCrcMatches(const proto::Checkpoint& checkpoint);

// Reads and validates a checkpoint file (NotFound, DataLoss with the path in the message).
absl::StatusOr<proto::Checkpoint> ReadCheckpoint(const std::string& path);

// An expert for imitation: the model of a checkpoint file.
absl::StatusOr<proto::ModelWeights> ReadExpertModel(const std::string& path);

// A folder of numbered checkpoints: ckpt-<number, 10 digits>.pb, the newest `keep` of them kept,
// and latest.pb, a copy of the newest. Every file is written atomically (temp, fsync, rename), so
// a crash leaves either the old or the new file, never a torn one.
class CheckpointStore {
 public:
  CheckpointStore(std::string dir, int keep);

  const std::string& dir() const { return dir_; }
  std::string LatestPath() const;
  std::string NumberedPath(int64_t number) const;

  // Creates the folder if needed, writes ckpt-<number>.pb then latest.pb, then deletes numbered
  // checkpoints beyond the newest `keep`.
  absl::Status Save(const proto::Checkpoint& checkpoint, int64_t number);

  // The numbered checkpoints present, oldest first. A name whose number does not fit int64 is
  // not a checkpoint.
  std::vector<int64_t> List() const;

  // The newest checkpoint that reads and validates: latest.pb, else the numbered ones newest
  // first. `skipped` (if not null) gets one line per file passed over and why. NotFound when
  // there is no checkpoint at all; DataLoss listing the reasons when none is valid.
  // `path` (if not null) gets the file read.
  absl::StatusOr<proto::Checkpoint> ReadNewestValid(std::vector<std::string>* skipped,
                                                    std::string* path = nullptr) const;

  // Deletes the temporary files an interrupted atomic write leaves (".<name>.tmpXXXXXX"); returns
  // how many. Only for the folder's one writer (the run's trainer or learner).
  int RemoveTemporaries() const;

 private:
  std::string dir_;
  int keep_;
};

}  // namespace avdrl::rl

#endif  // AVDRL_COMMON_RL_CHECKPOINT_H_
