# The run's config (one RunConfig in protobuf text format): the paper preset
# (deploy/configs/paper.pbtxt, the 2-head ego-attention model with PPO) and the learner's sockets
# for the cluster. train.num_envs env slots are shared by the actors: replicas x --envs of
# actors.yaml should cover them (the first batch waits for all of them).
apiVersion: v1
kind: ConfigMap
metadata:
  name: avdrl-config
  namespace: avdrl
  labels:
    app.kubernetes.io/part-of: avdrl
data:
  run.pbtxt: |
    # The paper's preset (RunConfig, proto/run.proto): the 2-head ego-attention model trained with PPO on
    # the paper's highway (the sim section is deploy/configs/paper_sim.pbtxt).
    #   build/bin/avdrl-train --config deploy/configs/paper.pbtxt --run-dir runs/attention2
    # For the paper's two-stage training, first train deploy/configs/paper_baseline.pbtxt, then add
    #   train { expert_checkpoint: "runs/baseline/checkpoints/latest.pb" imitation_env_steps: 200000 }
    # (see docs/training.md).

    # highway-env's highway: 3 lanes, 50 other vehicles at density 1, 15 Hz simulation, 5 Hz policy,
    # 40 s episodes, the paper's reward; leaving the road ends the episode.
    sim {
      lanes_count: 3
      vehicles_count: 50
      vehicles_density: 1
      simulation_frequency_hz: 15
      policy_frequency_hz: 5
      duration_s: 40
      offroad_terminal: true
      reward: REWARD_PAPER
    }

    # 42,309 parameters (section III-B).
    model {
      architecture: ARCH_EGO_ATTENTION
      attention_heads: 2
      feature_size: 64
      embedding_hidden_size: 64
      head_hidden_layers: 2
      head_hidden_size: 64
      log_std_init: -1          # exploration standard deviation 0.37 at the start (SB3: 0, i.e. 1)
    }

    # PPO tuned for competent drivers (docs/tuning.md: the sweeps, five seeds a setting, and why each
    # value won); every field is listed so the preset reads on its own. The first reproduction's
    # Stable-Baselines3 defaults are paper_sb3*.pbtxt.
    ppo {
      learning_rate: 3e-4
      learning_rate_schedule: LR_LINEAR   # annealed to 0 at the end (SB3: constant)
      minibatch_size: 256                 # SB3: 64
      num_epochs: 10
      gamma: 0.99
      gae_lambda: 0.95
      clip_range: 0.2
      clip_range_vf: 0          # off
      normalize_advantage: true
      ent_coef: 0
      # The value loss is ~99% of the gradient of the extractor the actor and critic share at SB3's
      # 0.5; at 0.01 the actor's gradient shapes the features too.
      vf_coef: 0.01
      max_grad_norm: 5          # SB3: 0.5, below every minibatch's norm (3-9 at vf_coef 0.01)
      # Stop an update's epochs once approx_kl > 1.5 x this (SB3: off). The baseline's preset has
      # 0.015; after imitation, the attention models' PPO with 0.015 left 4 of 15 runs not competent,
      # with 0.0075 and the value weight below 2 of 15 (docs/tuning.md section 6, attention_value_kl75).
      target_kl: 0.0075
      adam_eps: 1e-5
      # Both cores in the update (the actors wait meanwhile in synchronous mode): each minibatch's
      # gradient in two halves added in a fixed order (docs/training.md section 5). Results depend
      # on the thread count, never on timing.
      num_threads: 2
    }

    # The imitation stage (when train.expert_checkpoint is set): the value's squared error weighted
    # 0.1 (at 1 it is 99.6% of the loss, and the action's error is what makes the student drive like
    # the expert; at 0.01, the first tuned presets' value, PPO starts with a critic that has hardly
    # learnt the expert's values: docs/tuning.md section 6); on both cores too.
    # (imitation.inherit_log_std, tried on the 12-model check-in and with DAgger, was not better:
    # docs/tuning.md sections 5 and 6.)
    imitation {
      value_weight: 0.1
      num_threads: 2
    }

    # 16 copies x 256 steps = 4096 samples per update (twice SB3's n_steps with one env: with 8
    # copies 2 of the 15 attention model-seeds were not competent, with 16 none failed:
    # docs/tuning.md section 6); the paper trains for 3M environment steps.
    train {
      seed: 0
      num_envs: 16
      steps_per_env: 256
      total_env_steps: 3000000
      checkpoint_every_updates: 10
      keep_checkpoints: 5
    }

    # The cluster's sockets (see learner.yaml's ports). CURVE keys come from the avdrl-curve Secret;
    # the local control endpoint (no CURVE) is reachable only inside the learner's pod, by the
    # evaluator sidecar.
    learner {
      trajectory_bind: "tcp://0.0.0.0:5555"
      weights_bind: "tcp://0.0.0.0:5556"
      control_bind: "tcp://0.0.0.0:5557"
      control_local_bind: "tcp://127.0.0.1:5558"
      metrics_bind: "0.0.0.0:9100"
      health_stall_s: 900
    }
