// avdrl-model: create, inspect and run policy-network checkpoints.
//
//   avdrl-model init --config C.pbtxt --seed N --out ckpt.pb
//   avdrl-model inspect ckpt.pb
//   avdrl-model forward ckpt.pb --obs obs.csv --out out.csv
//   avdrl-model export ckpt.pb --out model.json [--format json|onnx]
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

#include "CLI/CLI.hpp"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "common/nn/init.h"
#include "common/nn/model_spec.h"
#include "common/nn/onnx_export.h"
#include "common/nn/policy_net.h"
#include "common/rl/checkpoint.h"
#include "common/rl/config.h"
#include "common/rl/ppo.h"
#include "common/rl/seeds.h"
#include "common/sim/observation.h"
#include "common/util/csv.h"
#include "common/util/files.h"
#include "common/util/proto_io.h"
#include "google/protobuf/util/json_util.h"

namespace avdrl {
namespace {

// Rows per Infer call of `forward`.
constexpr int kForwardBatch = 256;

int Fail(const absl::Status& status) {
  std::cerr << "avdrl-model: error: " << status.message() << "\n";
  return 1;
}

const char* RoleName(proto::TensorRole role) {
  switch (role) {
    case proto::ROLE_WEIGHT:
      return "weight";
    case proto::ROLE_BIAS:
      return "bias";
    case proto::ROLE_LOG_STD:
      return "log_std";
    default:
      return "?";
  }
}

const char* PhaseName(proto::TrainingPhase phase) {
  switch (phase) {
    case proto::PHASE_IMITATION:
      return "imitation";
    case proto::PHASE_PPO:
      return "ppo";
    default:
      return "unspecified";
  }
}

int RunInit(const std::string& config_path, uint64_t seed, const std::string& out_path) {
  absl::StatusOr<proto::RunConfig> config = rl::LoadRunConfig(config_path);
  if (!config.ok()) return Fail(config.status());
  config->mutable_train()->set_seed(seed);
  absl::StatusOr<proto::ModelSpec> spec = nn::MakeModelSpec(config->model());
  if (!spec.ok()) return Fail(spec.status());
  // The state avdrl-train starts a run with from this seed (common/rl/seeds.h).
  rl::TrainingState state;
  state.params = nn::InitialParameters(*spec, rl::InitSeed(seed));
  state.adam = nn::Adam(spec->parameter_count(), rl::PpoOptions::FromProto(config->ppo()).adam);
  state.counters.set_phase(config->train().imitation_env_steps() > 0 ? proto::PHASE_IMITATION
                                                                     : proto::PHASE_PPO);
  state.learner_rng = Rng(rl::LearnerSeed(seed));
  for (int i = 0; i < config->train().num_envs(); ++i) {
    state.noise_rngs.emplace_back(rl::ActionNoiseSeed(seed, i));
  }
  const proto::Checkpoint ckpt = rl::MakeCheckpoint(*config, *spec, state, nullptr);
  if (absl::Status s = WriteBinaryProtoFile(out_path, ckpt); !s.ok()) return Fail(s);
  std::printf("%s: %s, %lld parameters, seed %llu\n", out_path.c_str(),
              nn::DescribeArchitecture(*spec).c_str(),
              static_cast<long long>(spec->parameter_count()), static_cast<unsigned long long>(seed));
  return 0;
}

std::string Shape(const proto::TensorInfo& t) {
  std::vector<std::string> dims;
  for (int64_t d : t.shape()) dims.push_back(absl::StrCat(d));
  return absl::StrCat("[", absl::StrJoin(dims, ", "), "]");
}

int RunInspect(const std::string& path) {
  absl::StatusOr<proto::Checkpoint> ckpt = rl::ReadCheckpoint(path);
  if (!ckpt.ok()) return Fail(ckpt.status());
  const proto::ModelSpec& spec = ckpt->spec();
  std::printf("checkpoint: %s (format %u)\n", path.c_str(), ckpt->format_version());
  std::printf("model: %s, %lld parameters, feature size %d", nn::DescribeArchitecture(spec).c_str(),
              static_cast<long long>(spec.parameter_count()), spec.feature_size());
  std::printf(", %s", nn::DescribeArchitectureSizes(spec).c_str());
  std::printf(", heads %d x %d tanh\n", spec.head_hidden_layers(), spec.head_hidden_size());
  std::printf("observation: %d x %d (presence column %d, absent below %g), action dim %d\n",
              spec.observation_rows(), spec.observation_columns(), spec.presence_column(),
              spec.presence_threshold(), spec.action_dim());
  std::printf("FLOPs per sample: forward %lld, training %lld\n",
              static_cast<long long>(nn::ForwardFlopsPerSample(spec)),
              static_cast<long long>(nn::TrainFlopsPerSample(spec)));
  std::printf("\n%-28s %-11s %8s %8s %-8s %6s %11s %11s %11s\n", "tensor", "shape", "offset",
              "size", "role", "gain", "mean", "std", "max |x|");
  for (const proto::TensorInfo& t : spec.tensors()) {
    int64_t size = 1;
    for (int64_t d : t.shape()) size *= d;
    double sum = 0, sum2 = 0, max_abs = 0;
    for (int64_t k = 0; k < size; ++k) {
      const double x = ckpt->parameters(static_cast<int>(t.offset() + k));
      sum += x;
      sum2 += x * x;
      max_abs = std::max(max_abs, std::abs(x));
    }
    const double mean = sum / size;
    const double var = std::max(sum2 / size - mean * mean, 0.0);
    std::printf("%-28s %-11s %8lld %8lld %-8s %6s %11.4g %11.4g %11.4g\n", t.name().c_str(),
                Shape(t).c_str(), static_cast<long long>(t.offset()), static_cast<long long>(size),
                RoleName(t.role()),
                t.role() == proto::ROLE_WEIGHT ? absl::StrFormat("%.4g", t.init_gain()).c_str() : "",
                mean, std::sqrt(var), max_abs);
  }
  const proto::TrainingCounters& c = ckpt->counters();
  std::printf("\ncounters: phase %s, policy version %lld, PPO updates %lld, PPO env steps %lld, "
              "imitation updates %lld, imitation env steps %lld, episodes %lld\n",
              PhaseName(c.phase()), static_cast<long long>(c.policy_version()),
              static_cast<long long>(c.updates()), static_cast<long long>(c.env_steps()),
              static_cast<long long>(c.imitation_updates()),
              static_cast<long long>(c.imitation_env_steps()), static_cast<long long>(c.episodes()));
  std::printf("optimizer: Adam, %lld steps\n", static_cast<long long>(ckpt->adam().step()));
  const proto::TrainConfig& train = ckpt->config().train();
  std::printf("run: seed %llu, %d envs x %d steps per update, %lld PPO env steps in total, "
              "%d action-noise streams\n",
              static_cast<unsigned long long>(train.seed()), train.num_envs(), train.steps_per_env(),
              static_cast<long long>(train.total_env_steps()), ckpt->rng().action_noise_size());
  if (ckpt->has_expert()) {
    std::printf("expert: %s, %lld parameters\n", nn::DescribeArchitecture(ckpt->expert().spec()).c_str(),
                static_cast<long long>(ckpt->expert().spec().parameter_count()));
  }
  return 0;
}

int RunForward(const std::string& ckpt_path, const std::string& obs_path,
               const std::string& out_path) {
  absl::StatusOr<proto::Checkpoint> ckpt = rl::ReadCheckpoint(ckpt_path);
  if (!ckpt.ok()) return Fail(ckpt.status());
  absl::StatusOr<nn::PolicyNet<float>> net = nn::PolicyNet<float>::Create(ckpt->spec());
  if (!net.ok()) return Fail(net.status());
  const std::vector<float> params(ckpt->parameters().begin(), ckpt->parameters().end());
  // Other columns may be infinite (avdrl-sim's ttc_s is inf when the ego is not closing in on a
  // leader); only the observation columns must be finite.
  absl::StatusOr<CsvTable> table = ReadNumericCsv(obs_path, /*has_header=*/true,
                                                  /*allow_non_finite=*/true);
  if (!table.ok()) return Fail(table.status());
  std::vector<int> columns(nn::kObservationSize);
  for (int k = 0; k < nn::kObservationSize; ++k) {
    columns[k] = table->Column(absl::StrCat("o", k));
    if (columns[k] < 0) {
      return Fail(absl::InvalidArgumentError(absl::StrCat(
          obs_path, ": no column 'o", k, "' (the observation columns are o0 .. o34, row-major 7 x 5)")));
    }
  }
  const int step_column = table->Column("step");
  const int rows = static_cast<int>(table->rows.size());
  std::vector<float> obs(static_cast<size_t>(rows) * nn::kObservationSize);
  for (int r = 0; r < rows; ++r) {
    for (int k = 0; k < nn::kObservationSize; ++k) {
      const double v = table->rows[r][columns[k]];
      if (!std::isfinite(v)) {
        return Fail(absl::InvalidArgumentError(absl::StrCat(
            obs_path, ": data row ", r + 1, " column 'o", k, "' is ", v, ", not a finite number")));
      }
      obs[static_cast<size_t>(r) * nn::kObservationSize + k] = static_cast<float>(v);
    }
  }
  std::ofstream out(out_path);
  if (!out) return Fail(absl::InvalidArgumentError(absl::StrCat("cannot open '", out_path, "' for writing")));
  std::vector<std::string> header = {"row"};
  if (step_column >= 0) header.push_back("step");
  header.insert(header.end(), {"mean_throttle", "mean_steering", "log_std_throttle",
                               "log_std_steering", "value"});
  const int heads = net->attention_heads();
  // Heads are numbered 1..H, as in the paper, trace.csv and `avdrl-evaluator causal --head`.
  for (int h = 1; h <= heads; ++h) {
    for (int j = 0; j < sim::kObsRows; ++j) header.push_back(absl::StrCat("attn_h", h, "_", sim::kSlotNames[j]));
  }
  out << absl::StrJoin(header, ",") << "\n";
  nn::InferenceWorkspace<float> ws;
  nn::PolicyOutputs<float> result;
  for (int start = 0; start < rows; start += kForwardBatch) {
    const int n = std::min(kForwardBatch, rows - start);
    net->Infer(params.data(), obs.data() + static_cast<size_t>(start) * nn::kObservationSize, n, &ws,
               &result);
    for (int b = 0; b < n; ++b) {
      std::vector<std::string> cells = {absl::StrCat(start + b)};
      if (step_column >= 0) cells.push_back(FormatDouble17(table->rows[start + b][step_column]));
      cells.push_back(FormatDouble17(result.mean(0, b)));
      cells.push_back(FormatDouble17(result.mean(1, b)));
      cells.push_back(FormatDouble17(result.log_std(0)));
      cells.push_back(FormatDouble17(result.log_std(1)));
      cells.push_back(FormatDouble17(result.value(0, b)));
      for (int k = 0; k < heads * sim::kObsRows; ++k) cells.push_back(FormatDouble17(result.attention(k, b)));
      out << absl::StrJoin(cells, ",") << "\n";
    }
  }
  out.close();
  if (!out) return Fail(absl::InternalError(absl::StrCat("writing '", out_path, "' failed")));
  std::fprintf(stderr, "%s: %d rows through %s (%lld parameters) into %s\n", obs_path.c_str(), rows,
               nn::DescribeArchitecture(ckpt->spec()).c_str(),
               static_cast<long long>(ckpt->spec().parameter_count()), out_path.c_str());
  return 0;
}

int RunExport(const std::string& ckpt_path, const std::string& out_path, const std::string& format) {
  absl::StatusOr<proto::Checkpoint> ckpt = rl::ReadCheckpoint(ckpt_path);
  if (!ckpt.ok()) return Fail(ckpt.status());
  if (format == "onnx") {
    absl::StatusOr<onnx::ModelProto> model = nn::ExportOnnx(
        ckpt->spec(), ckpt->parameters().data(),
        absl::StrCat("avdrl policy from ", ckpt_path, ": ", nn::DescribeArchitecture(ckpt->spec()), ", policy version ",
                     ckpt->counters().policy_version(), " (docs/model.md, \"ONNX\")"));
    if (!model.ok()) return Fail(model.status());
    std::string bytes;
    if (!model->SerializeToString(&bytes)) return Fail(absl::InternalError("cannot serialise the ONNX model"));
    if (absl::Status s = WriteFileAtomic(out_path, bytes); !s.ok()) return Fail(s);
    std::fprintf(stderr, "%s: %s, %lld parameters -> %s (ONNX, opset %d)\n", ckpt_path.c_str(),
                 nn::DescribeArchitecture(ckpt->spec()).c_str(),
                 static_cast<long long>(ckpt->spec().parameter_count()), out_path.c_str(), nn::kOnnxOpset);
    return 0;
  }
  proto::ModelWeights weights;
  *weights.mutable_spec() = ckpt->spec();
  *weights.mutable_parameters() = ckpt->parameters();
  google::protobuf::util::JsonPrintOptions options;
  options.add_whitespace = false;
  options.always_print_primitive_fields = true;
  options.preserve_proto_field_names = true;
  std::string json;
  if (!google::protobuf::util::MessageToJsonString(weights, &json, options).ok()) {
    return Fail(absl::InternalError("cannot convert the model to JSON"));
  }
  if (absl::Status s = WriteFileAtomic(out_path, json + "\n"); !s.ok()) return Fail(s);
  std::fprintf(stderr, "%s: %s, %lld parameters -> %s\n", ckpt_path.c_str(),
               nn::DescribeArchitecture(ckpt->spec()).c_str(),
               static_cast<long long>(ckpt->spec().parameter_count()), out_path.c_str());
  return 0;
}

}  // namespace
}  // namespace avdrl

int main(int argc, char** argv) {
  CLI::App app{
      "avdrl-model: create, inspect and run policy-network checkpoints (docs/model.md).\n"
      "Models: the MLP baseline and the 1-, 2- and 4-head ego-attention networks, one flat float32\n"
      "parameter vector described by the checkpoint's tensor table."};
  app.require_subcommand(1);

  std::string config, out, ckpt, obs;
  uint64_t seed = 0;
  CLI::App* init = app.add_subcommand(
      "init", "initialise a model (orthogonal weights, as avdrl-train does for train.seed = --seed) "
              "and write it as a checkpoint");
  init->add_option("--config", config, "RunConfig in protobuf text format (its model section is used)")
      ->required()->check(CLI::ExistingFile);
  init->add_option("--seed", seed, "run seed")->required();
  init->add_option("--out", out, "checkpoint file to write")->required();

  CLI::App* inspect = app.add_subcommand(
      "inspect", "print a checkpoint's model spec, tensor table (with value statistics) and counters");
  inspect->add_option("checkpoint", ckpt, "checkpoint file")->required()->check(CLI::ExistingFile);

  std::string fwd_ckpt;
  CLI::App* forward = app.add_subcommand(
      "forward", "run the model on observations: for every CSV row the action mean, log-std, "
                 "value and attention weights (heads x the 7 slots)");
  forward->add_option("checkpoint", fwd_ckpt, "checkpoint file")->required()->check(CLI::ExistingFile);
  forward->add_option("--obs", obs,
                      "CSV with a header and columns o0..o34 (the observation, row-major 7 x 5, as "
                      "avdrl-sim replay --obs-out writes it); other columns are ignored, 'step' is copied")
      ->required()->check(CLI::ExistingFile);
  std::string fwd_out;
  forward->add_option("--out", fwd_out, "output CSV")->required();

  std::string exp_ckpt, exp_out;
  CLI::App* exp = app.add_subcommand(
      "export", "write a checkpoint's model (ModelWeights: spec with the tensor table, and the flat "
                "parameters) as JSON, for rebuilding it in another framework (docs/model.md)");
  exp->add_option("checkpoint", exp_ckpt, "checkpoint file")->required()->check(CLI::ExistingFile);
  exp->add_option("--out", exp_out, "file to write")->required();
  std::string exp_format = "json";
  exp->add_option("--format", exp_format,
                  "json (ModelWeights) or onnx (a standard ONNX model, opset 13: obs [N,7,5] -> mean, log_std, "
                  "value, attention)")
      ->check(CLI::IsMember({"json", "onnx"}))
      ->capture_default_str();

  CLI11_PARSE(app, argc, argv);
  if (init->parsed()) return avdrl::RunInit(config, seed, out);
  if (inspect->parsed()) return avdrl::RunInspect(ckpt);
  if (exp->parsed()) return avdrl::RunExport(exp_ckpt, exp_out, exp_format);
  return avdrl::RunForward(fwd_ckpt, obs, fwd_out);
}
