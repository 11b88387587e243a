# Prometheus scrape configuration for avdrl (merge into yours). The learner serves /metrics on
# --metrics-bind (9100 in deploy/), each actor on its own --metrics-bind (9101).
global:
  scrape_interval: 15s
rule_files:
  - alerts.yml
scrape_configs:
  # Plain hosts (deploy/hosts/): list the learner and actor hosts.
  - job_name: avdrl-learner
    static_configs:
      - targets: ["learner-host:9100"]
  - job_name: avdrl-actor
    static_configs:
      - targets: ["actor-host-1:9101", "actor-host-2:9101"]
  # Kubernetes (deploy/k8s/): pods annotated prometheus.io/scrape: "true" with prometheus.io/port.
  - job_name: avdrl-pods
    kubernetes_sd_configs:
      - role: pod
        namespaces:
          names: [avdrl]
    relabel_configs:
      - source_labels: [__meta_kubernetes_pod_annotation_prometheus_io_scrape]
        action: keep
        regex: "true"
      - source_labels: [__address__, __meta_kubernetes_pod_annotation_prometheus_io_port]
        action: replace
        regex: ([^:]+)(?::\d+)?;(\d+)
        replacement: $1:$2
        target_label: __address__
      - source_labels: [__meta_kubernetes_pod_label_app_kubernetes_io_component]
        target_label: component
      - source_labels: [__meta_kubernetes_pod_name]
        target_label: pod
