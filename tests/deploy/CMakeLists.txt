# Deployment tests: CURVE and Prometheus with real processes, the Kubernetes manifests (structure),
# the plain-hosts launcher, a real single-node Slurm cluster, and hosts made of network namespaces.
# The last two are `slow` (the sanitizer run of CI skips them) and skip themselves, naming the
# reason, where Slurm cannot be installed or started / without root or `ip netns`.
find_package(CURL REQUIRED)          # HTTP client for the scrapes (libcurl4-openssl-dev)
find_package(yaml-cpp REQUIRED)      # parsing the manifests (libyaml-cpp-dev)

set(AVDRL_DEPLOY_BINARIES avdrl-learner avdrl-actor avdrl-keygen)

avdrl_add_test(deploy_secure_service_test SOURCES secure_service_test.cc
               DEPS avdrl_service CURL::libcurl LABELS service)
avdrl_add_test(deploy_metrics_test SOURCES metrics_test.cc
               DEPS avdrl_service CURL::libcurl yaml-cpp LABELS service)
avdrl_add_test(deploy_k8s_manifest_test SOURCES k8s_manifest_test.cc
               DEPS avdrl_learner avdrl_rl yaml-cpp)
avdrl_add_test(deploy_hosts_test SOURCES hosts_test.cc DEPS avdrl_rl LABELS service)
avdrl_add_test(deploy_slurm_test SOURCES slurm_test.cc DEPS avdrl_rl LABELS slow)
avdrl_add_test(deploy_netns_test SOURCES netns_test.cc DEPS avdrl_rl avdrl_service CURL::libcurl LABELS slow)
foreach(t deploy_secure_service_test deploy_metrics_test deploy_k8s_manifest_test deploy_hosts_test
          deploy_slurm_test deploy_netns_test)
  add_dependencies(${t} ${AVDRL_DEPLOY_BINARIES})
endforeach()
add_dependencies(deploy_k8s_manifest_test avdrl-evaluator)  # its flags are checked too
add_dependencies(deploy_secure_service_test avdrl-evaluator)  # it pulls a checkpoint with CURVE

# deploy/local/run.sh end to end with real processes on 127.0.0.1 (short paper-preset runs: a run to
# the end, a second run on its ports, Ctrl-C and --resume, failed starts; about 40 s). `slow`: the
# sanitised build would train for minutes.
add_test(NAME deploy_local_run_test
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/local_run_test.sh $<TARGET_FILE_DIR:avdrl-learner>)
set_tests_properties(deploy_local_run_test PROPERTIES LABELS "deploy;slow" TIMEOUT 600)

# deploy/bench/train_speed.sh on a tiny budget (about 15 s): its table and its argument errors.
# `slow`: the sanitised build would train for minutes.
add_test(NAME deploy_train_speed_test
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/train_speed_test.sh $<TARGET_FILE_DIR:avdrl-learner>)
set_tests_properties(deploy_train_speed_test PROPERTIES LABELS "deploy;slow" TIMEOUT 300)

# deploy/hosts/run.sh over real OpenSSH: two sshd daemons on 127.0.0.1 started by the test (two
# "hosts"), a short run to its end and a Ctrl-C (about 15 s); skipped without openssh-server.
# `slow`: the sanitised build would train for minutes.
add_test(NAME deploy_real_ssh_test
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/real_ssh_test.sh ${PROJECT_SOURCE_DIR} $<TARGET_FILE_DIR:avdrl-learner>)
set_tests_properties(deploy_real_ssh_test PROPERTIES LABELS "deploy;ssh;slow" TIMEOUT 300 SKIP_RETURN_CODE 77)

# The container image and the Kubernetes manifests for real (tests/deploy/container_test.sh, about
# 1 min once the base image exists; making it with debootstrap takes about 5 min more): podman with
# runc, the base image from Debian's archive, the image around this build's binaries, a CURVE
# training run in containers, then deploy/k8s under `podman kube play` (rendered by kubectl
# kustomize): readiness, 2 actors, a killed actor replaced, the learner pod restarted and resumed
# from its volume. Root only; skipped without podman, runc, debootstrap or catatonit (.ci/run
# installs them).
add_test(NAME deploy_container_test
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/container_test.sh ${PROJECT_SOURCE_DIR} $<TARGET_FILE_DIR:avdrl-learner>)
set_tests_properties(deploy_container_test PROPERTIES LABELS "deploy;container;slow" TIMEOUT 1200 SKIP_RETURN_CODE 77)
