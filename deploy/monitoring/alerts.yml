# Alerting rules for avdrl (Prometheus rule file; see prometheus.yml).
groups:
  - name: avdrl
    rules:
      - alert: AvdrlLearnerStuck
        # No update for 15 minutes while actors are connected and training is not done.
        expr: (time() - avdrl_learner_last_update_timestamp_seconds > 900) and (avdrl_learner_actors_alive > 0) and (avdrl_learner_done == 0)
        for: 5m
        labels: {severity: page}
        annotations:
          summary: "avdrl learner {{ $labels.instance }} has not updated for 15 min with actors connected"
      - alert: AvdrlTrainingLoopSilent
        # The training thread stopped reporting (also what /healthz turns into a 503).
        expr: avdrl_learner_status_age_seconds > 600
        for: 2m
        labels: {severity: page}
        annotations:
          summary: "avdrl learner {{ $labels.instance }}: training loop silent for {{ $value }} s"
      - alert: AvdrlNoActors
        expr: avdrl_learner_actors_alive == 0 and avdrl_learner_done == 0
        for: 10m
        labels: {severity: warning}
        annotations:
          summary: "avdrl learner {{ $labels.instance }} has no actors"
      - alert: AvdrlMessagesRejected
        # Stale chunks are normal around actor deaths; anything else is a bug or an attack.
        expr: sum by (instance, reason) (rate(avdrl_learner_rejected_messages_total{reason!="stale"}[10m])) > 0
        for: 10m
        labels: {severity: warning}
        annotations:
          summary: "avdrl learner {{ $labels.instance }} rejects {{ $labels.reason }} messages"
      - alert: AvdrlUnauthorisedClients
        expr: sum by (instance) (increase(avdrl_learner_auth_total{result=~"refused_key|refused_other|failed_handshake"}[10m])) > 0
        labels: {severity: warning}
        annotations:
          summary: "avdrl learner {{ $labels.instance }} refused clients without an allowed CURVE key"
      - alert: AvdrlHighPolicyLag
        expr: avdrl_learner_policy_lag{stat="max"} > 30
        for: 15m
        labels: {severity: warning}
        annotations:
          summary: "avdrl: chunks up to {{ $value }} versions old (Sample Factory: < 20-30 is fine)"
      - alert: AvdrlActorReconnecting
        expr: increase(avdrl_actor_reconnects_total[15m]) > 3
        labels: {severity: warning}
        annotations:
          summary: "avdrl actor {{ $labels.instance }} reconnected {{ $value }} times in 15 min"
