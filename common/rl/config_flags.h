// The command-line flags that change a RunConfig, one definition for every command that reads one
// (avdrl-train, avdrl-learner; the launchers pass them through): --set FIELD=VALUE (repeatable)
// and --seed N. Applied and validated by rl::ApplyConfigOverrides (common/rl/config.h).
#ifndef AVDRL_COMMON_RL_CONFIG_FLAGS_H_
#define AVDRL_COMMON_RL_CONFIG_FLAGS_H_

#include <cstdint>
#include <string>

#include "CLI/CLI.hpp"
#include "common/rl/config.h"

namespace avdrl::rl {

inline void AddConfigOverrideFlags(CLI::App* app, ConfigOverrides* overrides) {
  app->add_option("--set", overrides->sets,
                  "change one config field, FIELD=VALUE with FIELD a protobuf field path of the "
                  "RunConfig (e.g. ppo.learning_rate=1e-4, sim.paper_reward.weight_lateral=0.3, "
                  "model.log_std_init=-1, ppo.learning_rate_schedule=LR_LINEAR); repeatable, "
                  "applied in order after the file, validated like it; config.pbtxt in the run dir "
                  "records the result")
      ->allow_extra_args(false)
      ->type_name("FIELD=VALUE");
  app->add_option_function<uint64_t>(
         "--seed", [overrides](const uint64_t& seed) { overrides->seed = seed; },
         "the run seed (train.seed), applied after every --set; everything random derives from it")
      ->type_name("N");
}

}  // namespace avdrl::rl

#endif  // AVDRL_COMMON_RL_CONFIG_FLAGS_H_
