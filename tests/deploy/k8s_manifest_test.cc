// deploy/k8s/ checked structurally (no cluster runs here): every manifest parses; names, labels,
// ports, probes, volumes and mounts agree with each other; every flag a container passes exists in
// that binary's --help; every file a container reads lies on a volume that provides it; the
// ConfigMap's run config is valid and is the paper preset; the Secret make_secret.sh writes holds
// the keys the pods mount; the Dockerfile builds on Debian 12 and installs the binaries used.
#include <filesystem>
#include <map>
#include <set>

#include "absl/strings/escaping.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "common/rl/config.h"
#include "common/service/endpoint.h"
#include "common/service/metrics_http.h"
#include "common/service/curve_keys.h"
#include "gmock/gmock.h"
#include "google/protobuf/util/message_differencer.h"
#include "gtest/gtest.h"
#include "learner/learner.h"
#include "common/rl/presets.h"
#include "tests/deploy/deploy_util.h"
#include "yaml-cpp/yaml.h"

namespace avdrl {
namespace {

using namespace std::chrono_literals;
using ::testing::HasSubstr;

const std::string kDir = std::string(AVDRL_SOURCE_DIR) + "/deploy/k8s";
constexpr char kNamespace[] = "avdrl";

struct Manifests {
  std::vector<YAML::Node> docs;
  YAML::Node Find(const std::string& kind, const std::string& name) const {
    for (const YAML::Node& d : docs) {
      if (d["kind"].as<std::string>() == kind && d["metadata"]["name"].as<std::string>() == name) return d;
    }
    ADD_FAILURE() << "no " << kind << " named " << name;
    return YAML::Node();
  }
};

Manifests Load() {
  Manifests m;
  YAML::Node k = YAML::LoadFile(kDir + "/kustomization.yaml");
  for (const YAML::Node& r : k["resources"]) {
    for (const YAML::Node& d : YAML::LoadAllFromFile(kDir + "/" + r.as<std::string>())) {
      if (d.IsNull()) continue;
      m.docs.push_back(d);
    }
  }
  return m;
}

std::string Str(const YAML::Node& n) { return n ? n.as<std::string>() : std::string(); }

// "--name=value" -> (name, value); "--flag" -> (flag, "").
std::pair<std::string, std::string> SplitFlag(const std::string& arg) {
  const size_t eq = arg.find('=');
  if (eq == std::string::npos) return {arg, ""};
  return {arg.substr(0, eq), arg.substr(eq + 1)};
}

// The container's port number for a port name (or a number given directly).
int PortOf(const YAML::Node& container, const YAML::Node& port) {
  int n = 0;
  if (absl::SimpleAtoi(port.as<std::string>(), &n)) return n;
  for (const YAML::Node& p : container["ports"]) {
    if (Str(p["name"]) == port.as<std::string>()) return p["containerPort"].as<int>();
  }
  ADD_FAILURE() << "no container port named " << port.as<std::string>();
  return -1;
}

// The files a volume makes visible, relative to its mount (empty set: anything, e.g. a PVC).
std::set<std::string> VolumeFiles(const YAML::Node& volume, const Manifests& m) {
  std::set<std::string> files;
  if (volume["configMap"]) {
    const YAML::Node cm = m.Find("ConfigMap", Str(volume["configMap"]["name"]));
    for (const auto& kv : cm["data"]) files.insert(kv.first.as<std::string>());
  } else if (volume["secret"]) {
    for (const YAML::Node& item : volume["secret"]["items"]) files.insert(Str(item["path"]));
  }
  return files;
}

class K8sManifestTest : public ::testing::Test {
 protected:
  void SetUp() override { m_ = Load(); }

  YAML::Node PodSpec(const std::string& kind, const std::string& name) {
    return m_.Find(kind, name)["spec"]["template"]["spec"];
  }
  YAML::Node Container(const YAML::Node& pod, const std::string& name) {
    for (const YAML::Node& c : pod["containers"]) {
      if (Str(c["name"]) == name) return c;
    }
    ADD_FAILURE() << "no container " << name;
    return YAML::Node();
  }
  // The args' flags, as name -> value.
  std::map<std::string, std::string> Flags(const YAML::Node& container) {
    std::map<std::string, std::string> f;
    for (const YAML::Node& a : container["args"]) {
      const std::string s = a.as<std::string>();
      if (absl::StartsWith(s, "--")) f.insert(SplitFlag(s));
    }
    return f;
  }
  proto::RunConfig Config() {
    const YAML::Node cm = m_.Find("ConfigMap", "avdrl-config");
    const std::string path = testing::MakeTempDir("avdrl_k8s") + "/run.pbtxt";
    testing::WriteText(path, Str(cm["data"]["run.pbtxt"]));
    absl::StatusOr<proto::RunConfig> c = rl::LoadRunConfig(path);
    std::filesystem::remove_all(std::filesystem::path(path).parent_path());
    EXPECT_TRUE(c.ok()) << c.status();
    return c.ok() ? *c : proto::RunConfig();
  }

  Manifests m_;
};

TEST_F(K8sManifestTest, EveryDocumentIsNamedAndInTheNamespace) {
  ASSERT_GE(m_.docs.size(), 6u);
  std::set<std::string> kinds;
  for (const YAML::Node& d : m_.docs) {
    ASSERT_TRUE(d["apiVersion"] && d["kind"] && d["metadata"]["name"]) << YAML::Dump(d);
    kinds.insert(Str(d["kind"]));
    if (Str(d["kind"]) == "Namespace") {
      EXPECT_EQ(Str(d["metadata"]["name"]), kNamespace);
    } else {
      EXPECT_EQ(Str(d["metadata"]["namespace"]), kNamespace) << Str(d["kind"]) << " " << Str(d["metadata"]["name"]);
    }
  }
  EXPECT_EQ(kinds, (std::set<std::string>{"Namespace", "ConfigMap", "Service", "StatefulSet",
                                          "PodDisruptionBudget", "Deployment"}));
  // Every yaml in the folder is part of the kustomization (nothing forgotten).
  std::set<std::string> listed;
  for (const YAML::Node& r : YAML::LoadFile(kDir + "/kustomization.yaml")["resources"]) listed.insert(r.as<std::string>());
  for (const auto& e : std::filesystem::directory_iterator(kDir)) {
    const std::string f = e.path().filename().string();
    if (absl::EndsWith(f, ".yaml") && f != "kustomization.yaml") {
      EXPECT_TRUE(listed.count(f)) << f;
    }
  }
}

TEST_F(K8sManifestTest, LearnerStatefulSetAndHeadlessServiceAgree) {
  const YAML::Node sts = m_.Find("StatefulSet", "avdrl-learner");
  const YAML::Node svc = m_.Find("Service", Str(sts["spec"]["serviceName"]));
  EXPECT_EQ(sts["spec"]["replicas"].as<int>(), 1);
  EXPECT_EQ(Str(svc["spec"]["clusterIP"]), "None");
  const YAML::Node labels = sts["spec"]["template"]["metadata"]["labels"];
  for (const YAML::Node& sel : {YAML::Node(svc["spec"]["selector"]), YAML::Node(sts["spec"]["selector"]["matchLabels"])}) {
    for (const auto& kv : sel) {
      EXPECT_EQ(Str(labels[kv.first.as<std::string>()]), kv.second.as<std::string>()) << kv.first.as<std::string>();
    }
  }
  const YAML::Node pdb = m_.Find("PodDisruptionBudget", "avdrl-learner");
  for (const auto& kv : pdb["spec"]["selector"]["matchLabels"]) {
    EXPECT_EQ(Str(labels[kv.first.as<std::string>()]), kv.second.as<std::string>());
  }
  EXPECT_GE(sts["spec"]["template"]["spec"]["terminationGracePeriodSeconds"].as<int>(), 60);
  const YAML::Node learner = Container(sts["spec"]["template"]["spec"], "learner");
  // The Service's ports are the container's.
  std::set<std::string> names;
  for (const YAML::Node& p : svc["spec"]["ports"]) {
    names.insert(Str(p["name"]));
    EXPECT_EQ(PortOf(learner, p["targetPort"]), p["port"].as<int>()) << Str(p["name"]);
  }
  EXPECT_EQ(names, (std::set<std::string>{"trajectory", "weights", "control", "metrics"}));
  // The run dir lies on the claimed volume.
  const std::string claim = Str(sts["spec"]["volumeClaimTemplates"][0]["metadata"]["name"]);
  bool mounted = false;
  for (const YAML::Node& vm : learner["volumeMounts"]) {
    if (Str(vm["name"]) == claim) {
      mounted = absl::StartsWith(Flags(learner)["--run-dir"], Str(vm["mountPath"]) + "/");
    }
  }
  EXPECT_TRUE(mounted) << "--run-dir is not on the " << claim << " volume";
  EXPECT_TRUE(Flags(learner).count("--auto-resume"));
  EXPECT_EQ(Str(sts["spec"]["template"]["metadata"]["annotations"]["prometheus.io/port"]),
            std::to_string(PortOf(learner, YAML::Node("metrics"))));
}

TEST_F(K8sManifestTest, TheConfigIsThePaperPresetWithTheContainersPorts) {
  const proto::RunConfig c = Config();
  EXPECT_TRUE(rl::ValidateRunConfig(c).ok()) << rl::ValidateRunConfig(c);
  EXPECT_TRUE(learner::ValidateServiceConfig(c).ok()) << learner::ValidateServiceConfig(c);
  absl::StatusOr<proto::RunConfig> paper = rl::LoadPreset("paper");
  ASSERT_TRUE(paper.ok());
  proto::RunConfig a = c, b = *paper;
  a.clear_learner();
  b.clear_learner();
  EXPECT_TRUE(google::protobuf::util::MessageDifferencer::Equivalent(a, b))
      << "the ConfigMap's run.pbtxt drifted from deploy/configs/paper.pbtxt";

  const YAML::Node pod = PodSpec("StatefulSet", "avdrl-learner");
  const YAML::Node learner = Container(pod, "learner");
  auto port = [](const std::string& endpoint) { return service::ParseEndpoint(endpoint)->port; };
  EXPECT_EQ(port(c.learner().trajectory_bind()), PortOf(learner, YAML::Node("trajectory")));
  EXPECT_EQ(port(c.learner().weights_bind()), PortOf(learner, YAML::Node("weights")));
  EXPECT_EQ(port(c.learner().control_bind()), PortOf(learner, YAML::Node("control")));
  absl::StatusOr<service::HttpBind> metrics = service::ParseHttpBind(c.learner().metrics_bind());
  ASSERT_TRUE(metrics.ok()) << metrics.status();
  EXPECT_EQ(metrics->host, "0.0.0.0");
  EXPECT_EQ(metrics->port, PortOf(learner, YAML::Node("metrics")));
  EXPECT_EQ(Str(learner["livenessProbe"]["httpGet"]["path"]), service::kHealthPath);
  EXPECT_EQ(Str(learner["readinessProbe"]["httpGet"]["path"]), service::kReadyPath);
  EXPECT_EQ(PortOf(learner, learner["livenessProbe"]["httpGet"]["port"]), metrics->port);
  EXPECT_EQ(PortOf(learner, learner["readinessProbe"]["httpGet"]["port"]), metrics->port);
  // The evaluator follows the learner through the loopback control endpoint of the same pod.
  const YAML::Node evaluator = Container(pod, "evaluator");
  absl::StatusOr<service::Endpoint> local = service::ParseEndpoint(c.learner().control_local_bind());
  ASSERT_TRUE(local.ok()) << local.status();
  EXPECT_TRUE(local->IsLoopback());
  EXPECT_EQ(Flags(evaluator)["--follow"], c.learner().control_local_bind());
}

TEST_F(K8sManifestTest, ActorsReachTheLearnerAndCoverItsEnvSlots) {
  const proto::RunConfig c = Config();
  const YAML::Node sts = m_.Find("StatefulSet", "avdrl-learner");
  const YAML::Node deploy = m_.Find("Deployment", "avdrl-actor");
  const YAML::Node actor = Container(deploy["spec"]["template"]["spec"], "actor");
  auto flags = Flags(actor);
  // <statefulset>-0.<service>: the stable DNS name of the learner's pod.
  EXPECT_EQ(flags["--learner"], absl::StrCat("tcp://", Str(sts["metadata"]["name"]), "-0.",
                                             Str(sts["spec"]["serviceName"]), ":",
                                             service::ParseEndpoint(c.learner().control_bind())->port));
  int envs = 0;
  ASSERT_TRUE(absl::SimpleAtoi(flags["--envs"], &envs));
  EXPECT_EQ(deploy["spec"]["replicas"].as<int>() * envs, c.train().num_envs());
  absl::StatusOr<service::HttpBind> metrics = service::ParseHttpBind(flags["--metrics-bind"]);
  ASSERT_TRUE(metrics.ok()) << metrics.status();
  EXPECT_EQ(metrics->port, PortOf(actor, YAML::Node("metrics")));
  EXPECT_EQ(Str(actor["livenessProbe"]["httpGet"]["path"]), service::kHealthPath);
  EXPECT_EQ(Str(actor["readinessProbe"]["httpGet"]["path"]), service::kReadyPath);
  EXPECT_EQ(PortOf(actor, actor["livenessProbe"]["httpGet"]["port"]), metrics->port);
  EXPECT_EQ(Str(deploy["spec"]["template"]["metadata"]["annotations"]["prometheus.io/port"]),
            std::to_string(metrics->port));
  for (const auto& kv : deploy["spec"]["selector"]["matchLabels"]) {
    EXPECT_EQ(Str(deploy["spec"]["template"]["metadata"]["labels"][kv.first.as<std::string>()]),
              kv.second.as<std::string>());
  }
}

// Every container: a binary the image installs, flags its --help lists, files on its volumes.
TEST_F(K8sManifestTest, FlagsExistAndFilesAreMounted) {
  const std::string dockerfile = testing::ReadText(kDir + "/Dockerfile");
  for (const auto& [kind, name] : std::vector<std::pair<std::string, std::string>>{
           {"StatefulSet", "avdrl-learner"}, {"Deployment", "avdrl-actor"}}) {
    const YAML::Node pod = PodSpec(kind, name);
    std::map<std::string, YAML::Node> volumes;
    for (const YAML::Node& v : pod["volumes"]) volumes[Str(v["name"])] = v;
    for (const YAML::Node& t : m_.Find(kind, name)["spec"]["volumeClaimTemplates"]) {
      volumes[Str(t["metadata"]["name"])] = YAML::Node(YAML::NodeType::Map);
    }
    for (const YAML::Node& c : pod["containers"]) {
      const std::string where = absl::StrCat(name, "/", Str(c["name"]));
      EXPECT_FALSE(c["command"]) << where << ": keep the image's entrypoint (tini) as PID 1";
      ASSERT_TRUE(c["args"] && c["args"].size() > 0) << where;
      const std::string binary = c["args"][0].as<std::string>();
      ASSERT_TRUE(std::filesystem::exists(testing::Bin(binary))) << where << ": " << binary << " is not built";
      std::vector<std::string> help_argv = {testing::Bin(binary)};
      if (c["args"].size() > 1 && !absl::StartsWith(c["args"][1].as<std::string>(), "-")) {
        help_argv.push_back(c["args"][1].as<std::string>());  // a subcommand
      }
      help_argv.push_back("--help");
      const testing::CommandResult help = testing::RunCommand(help_argv, 20s);
      ASSERT_EQ(help.code, 0) << help.output;
      for (const auto& [flag, value] : Flags(c)) {
        EXPECT_THAT(help.output, HasSubstr(flag + " ")) << where << ": " << binary << " has no " << flag;
        if (!absl::StartsWith(value, "/")) continue;
        // A path: on one of the container's mounts, and provided by that volume.
        bool found = false;
        for (const YAML::Node& vm : c["volumeMounts"]) {
          const std::string mount = Str(vm["mountPath"]);
          if (!absl::StartsWith(value, mount + "/") && value != mount) continue;
          ASSERT_TRUE(volumes.count(Str(vm["name"]))) << where << ": no volume " << Str(vm["name"]);
          const std::set<std::string> files = VolumeFiles(volumes[Str(vm["name"])], m_);
          const std::string rel = value == mount ? "" : value.substr(mount.size() + 1);
          found = files.empty() || rel.empty() || files.count(rel);
          EXPECT_TRUE(found) << where << ": " << flag << "=" << value << " is not in volume " << Str(vm["name"]);
        }
        EXPECT_TRUE(found) << where << ": " << flag << "=" << value << " is on no mount";
      }
      // The image runs as the pods' user.
      EXPECT_EQ(pod["securityContext"]["runAsUser"].as<int>(), 10001);
      EXPECT_THAT(dockerfile, HasSubstr("USER 10001"));
    }
  }
}

TEST_F(K8sManifestTest, TheSecretScriptWritesTheKeysThePodsMount) {
  const std::string keys = testing::MakeTempDir("avdrl_k8s_keys");
  const testing::CommandResult r = testing::RunCommand(
      {kDir + "/make_secret.sh", "--bin", std::string(AVDRL_BINARY_DIR) + "/bin", "--keys", keys}, 30s);
  ASSERT_EQ(r.code, 0) << r.output;
  // stdout and stderr come together: keep the YAML part.
  const std::string yaml = r.output.substr(r.output.find("apiVersion:"));
  const YAML::Node secret = YAML::Load(yaml);
  EXPECT_EQ(Str(secret["kind"]), "Secret");
  EXPECT_EQ(Str(secret["metadata"]["namespace"]), kNamespace);
  const std::string secret_name = Str(secret["metadata"]["name"]);
  std::map<std::string, std::string> data;
  for (const auto& kv : secret["data"]) {
    std::string bytes;
    ASSERT_TRUE(absl::Base64Unescape(kv.second.as<std::string>(), &bytes)) << kv.first.as<std::string>();
    data[kv.first.as<std::string>()] = bytes;
  }
  // The keys decode to a pair the learner and the actors can use.
  testing::WriteText(keys + "/decoded.key", data["learner.key"]);
  std::filesystem::permissions(keys + "/decoded.key", std::filesystem::perms(0600));  // a secret key
  absl::StatusOr<service::CurveKeyPair> learner_keys = service::ReadKeyPairFile(keys + "/decoded.key");
  ASSERT_TRUE(learner_keys.ok()) << learner_keys.status();
  testing::WriteText(keys + "/decoded.pub", data["learner.pub"]);
  EXPECT_EQ(*service::ReadPublicKeyFile(keys + "/decoded.pub"), learner_keys->public_key);
  // Every secret item a pod mounts exists in it.
  int items = 0;
  for (const auto& [kind, name] : std::vector<std::pair<std::string, std::string>>{
           {"StatefulSet", "avdrl-learner"}, {"Deployment", "avdrl-actor"}}) {
    for (const YAML::Node& v : PodSpec(kind, name)["volumes"]) {
      if (!v["secret"]) continue;
      EXPECT_EQ(Str(v["secret"]["secretName"]), secret_name);
      for (const YAML::Node& item : v["secret"]["items"]) {
        EXPECT_TRUE(data.count(Str(item["key"]))) << Str(item["key"]);
        ++items;
      }
    }
  }
  EXPECT_EQ(items, 4);  // learner.key + actor.pub (learner), actor.key + learner.pub (actors)
  std::filesystem::remove_all(keys);
}

TEST_F(K8sManifestTest, TheDockerfilesBuildOnTheDebian12BaseImage) {
  // Both build on the image deploy/k8s/make_base_image.sh makes (deploy_container_test builds the
  // prebuilt one for real); here: what they say, and that their libraries are what the binaries load.
  const std::string d = testing::ReadText(kDir + "/Dockerfile");
  const std::string pre = testing::ReadText(kDir + "/Dockerfile.prebuilt");
  EXPECT_THAT(d, HasSubstr("FROM localhost/avdrl-base:bookworm AS build"));
  EXPECT_THAT(d, HasSubstr("FROM localhost/avdrl-base:bookworm\n"));  // the runtime stage
  EXPECT_THAT(pre, HasSubstr("FROM localhost/avdrl-base:bookworm\n"));
  EXPECT_THAT(testing::ReadText(kDir + "/make_base_image.sh"), HasSubstr("localhost/avdrl-base:bookworm"));
  EXPECT_THAT(d, HasSubstr("scripts/setup.sh --deps"));
  EXPECT_THAT(d, HasSubstr("-DAVDRL_NATIVE=OFF"));
  EXPECT_THAT(d, HasSubstr("COPY --from=build /opt/avdrl/bin/ /usr/local/bin/"));
  EXPECT_THAT(pre, HasSubstr("COPY bin/ /usr/local/bin/"));
  for (const std::string* f : {&d, &pre}) {
    EXPECT_THAT(*f, HasSubstr("ENTRYPOINT [\"/usr/bin/tini\", \"--\"]"));
    EXPECT_THAT(*f, HasSubstr("USER 10001:10001"));
  }
  // The runtime libraries are those the binaries load (checked against this build's ldd).
  std::string ldd_all;
  for (const char* b : {"avdrl-learner", "avdrl-actor", "avdrl-evaluator", "avdrl-model"}) {
    const testing::CommandResult ldd = testing::RunCommand({"/usr/bin/ldd", testing::Bin(b)}, 20s);
    ASSERT_EQ(ldd.code, 0) << ldd.output;
    ldd_all += ldd.output;
  }
  for (const auto& [so, pkg] : std::vector<std::pair<std::string, std::string>>{
           {"libzmq.so.5", "libzmq5"}, {"libprotobuf.so.32", "libprotobuf32"}, {"libspdlog.so.1.10", "libspdlog1.10"},
           {"libfmt.so.9", "libfmt9"}, {"libprometheus-cpp-core.so.1.0", "libprometheus-cpp-core1.0"},
           {"libcivetweb-cpp.so.1", "libcivetweb1"}, {"libcairo.so.2", "libcairo2"}, {"libonnx_proto.so", "libonnx1"},
           {"libabsl_", "libabsl20220623"}}) {
    if (ldd_all.find(so) != std::string::npos) {
      EXPECT_THAT(d, HasSubstr(pkg)) << so;
      EXPECT_THAT(pre, HasSubstr(pkg)) << so;
    }
  }
  EXPECT_TRUE(std::filesystem::exists(kDir + "/Dockerfile.dockerignore"));
}

}  // namespace
}  // namespace avdrl
