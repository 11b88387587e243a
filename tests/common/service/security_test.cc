// CURVE keys, key files, allow-lists and the ZAP handler, with real sockets on 127.0.0.1.
#include "common/service/curve_server.h"

#include <sys/stat.h>

#include <filesystem>
#include <fstream>
#include <thread>

#include "absl/strings/str_cat.h"
#include "common/service/endpoint.h"
#include "gmock/gmock.h"
#include "absl/strings/str_format.h"
#include "gtest/gtest.h"

namespace avdrl::service {
namespace {

using namespace std::chrono_literals;
using ::testing::AllOf;
using ::testing::HasSubstr;

template <typename F>
bool WaitUntil(F pred, std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    if (pred()) return true;
    std::this_thread::sleep_for(10ms);
  }
  return pred();
}

class SecurityTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_TRUE(CurveAvailable()) << "libzmq without CURVE";
    std::string tmpl = (std::filesystem::temp_directory_path() / "avdrl_security_XXXXXX").string();
    dir_ = mkdtemp(tmpl.data());
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string Path(const std::string& name) const { return absl::StrCat(dir_, "/", name); }
  CurveKeyPair Keys() {
    absl::StatusOr<CurveKeyPair> k = GenerateCurveKeyPair();
    EXPECT_TRUE(k.ok()) << k.status();
    return *k;
  }
  std::string dir_;
};

TEST_F(SecurityTest, GeneratedKeysAreValidAndDistinct) {
  const CurveKeyPair a = Keys(), b = Keys();
  EXPECT_EQ(a.public_key.size(), 40u);
  EXPECT_EQ(a.secret_key.size(), 40u);
  EXPECT_TRUE(ValidateZ85Key(a.public_key, "a").ok());
  EXPECT_TRUE(ValidateZ85Key(a.secret_key, "a").ok());
  EXPECT_NE(a.public_key, b.public_key);
  EXPECT_NE(a.secret_key, a.public_key);
}

TEST_F(SecurityTest, ValidateZ85KeyNamesTheProblem) {
  absl::Status s = ValidateZ85Key("abc", "learner.pub");
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(s.message()), HasSubstr("learner.pub"));
  EXPECT_THAT(std::string(s.message()), HasSubstr("got 3"));
  s = ValidateZ85Key(std::string(39, 'a') + "~", "k");
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(s.message()), HasSubstr("'~' is not a Z85 character"));
}

TEST_F(SecurityTest, KeyFilesRoundTripWithAPrivateSecretFile) {
  const CurveKeyPair k = Keys();
  ASSERT_TRUE(WriteKeyFiles(k, Path("learner")).ok());
  struct stat st{};
  ASSERT_EQ(stat(Path("learner.key").c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0600u);
  absl::StatusOr<CurveKeyPair> back = ReadKeyPairFile(Path("learner.key"));
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->public_key, k.public_key);
  EXPECT_EQ(back->secret_key, k.secret_key);
  absl::StatusOr<std::string> pub = ReadPublicKeyFile(Path("learner.pub"));
  ASSERT_TRUE(pub.ok()) << pub.status();
  EXPECT_EQ(*pub, k.public_key);
  // The public key of a .key file, and a file with only the bare key.
  EXPECT_EQ(*ReadPublicKeyFile(Path("learner.key")), k.public_key);
  std::ofstream(Path("bare.txt")) << k.public_key << "\n";
  EXPECT_EQ(*ReadPublicKeyFile(Path("bare.txt")), k.public_key);
  // Never overwritten by accident.
  absl::Status again = WriteKeyFiles(Keys(), Path("learner"));
  EXPECT_EQ(again.code(), absl::StatusCode::kAlreadyExists);
  EXPECT_THAT(std::string(again.message()), HasSubstr("--force"));
  EXPECT_TRUE(WriteKeyFiles(Keys(), Path("learner"), /*overwrite=*/true).ok());
  EXPECT_NE(ReadKeyPairFile(Path("learner.key"))->public_key, k.public_key);
}

TEST_F(SecurityTest, KeyFileErrorsAreSpecific) {
  const CurveKeyPair k = Keys();
  ASSERT_TRUE(WriteKeyFiles(k, Path("actor")).ok());
  absl::StatusOr<CurveKeyPair> pub_only = ReadKeyPairFile(Path("actor.pub"));
  EXPECT_EQ(pub_only.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(pub_only.status().message()), HasSubstr("no secret-key"));
  EXPECT_EQ(ReadKeyPairFile(Path("missing.key")).status().code(), absl::StatusCode::kNotFound);
  // A public key that does not belong to the secret key.
  std::ofstream(Path("mixed.key")) << "curve\n    public-key = \"" << Keys().public_key
                                   << "\"\n    secret-key = \"" << k.secret_key << "\"\n";
  absl::StatusOr<CurveKeyPair> mixed = ReadKeyPairFile(Path("mixed.key"));
  EXPECT_EQ(mixed.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(mixed.status().message()), HasSubstr("does not belong"));
}

// A secret key file that its group or other users can read (or anyone else can write) is refused,
// naming the mode; it once only warned.
TEST_F(SecurityTest, SecretKeyFilesOthersCanReadAreRefused) {
  ASSERT_TRUE(WriteKeyFiles(Keys(), Path("k")).ok());
  const std::string key = Path("k.key");
  for (const unsigned mode : {0640u, 0644u, 0604u, 0620u, 0660u, 0666u}) {
    std::filesystem::permissions(key, std::filesystem::perms(mode));
    absl::StatusOr<CurveKeyPair> r = ReadKeyPairFile(key);
    EXPECT_EQ(r.status().code(), absl::StatusCode::kPermissionDenied) << std::oct << mode;
    EXPECT_THAT(std::string(r.status().message()),
                AllOf(HasSubstr(absl::StrFormat("mode %04o", mode)), HasSubstr("chmod 600")));
  }
  for (const unsigned mode : {0600u, 0400u}) {
    std::filesystem::permissions(key, std::filesystem::perms(mode));
    EXPECT_TRUE(ReadKeyPairFile(key).ok()) << std::oct << mode;
  }
}

TEST_F(SecurityTest, AKeyPrefixMustNameAFile) {
  for (const std::string& prefix : std::vector<std::string>{"", Path("") + "/", Path("."), Path("..")}) {
    const absl::Status s = WriteKeyFiles(Keys(), prefix);
    EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << "'" << prefix << "'";
    EXPECT_THAT(std::string(s.message()), HasSubstr("names no file")) << prefix;
  }
  EXPECT_FALSE(std::filesystem::exists(".key"));
  EXPECT_TRUE(ValidateKeyPrefix(Path("keys/learner")).ok());
}

TEST_F(SecurityTest, AllowListFromAFolderOrAFile) {
  const CurveKeyPair a = Keys(), b = Keys(), hidden = Keys();
  std::filesystem::create_directories(Path("allow"));
  ASSERT_TRUE(WriteKeyFiles(a, Path("allow/a")).ok());  // a.key is not read, a.pub is
  ASSERT_TRUE(WriteKeyFiles(b, Path("allow/b")).ok());
  std::filesystem::create_directories(Path("allow/..data"));
  std::ofstream(Path("allow/.hidden.pub")) << hidden.public_key;
  absl::StatusOr<std::set<std::string>> dir = ReadAllowList(Path("allow"));
  ASSERT_TRUE(dir.ok()) << dir.status();
  EXPECT_EQ(*dir, (std::set<std::string>{a.public_key, b.public_key}));

  std::ofstream(Path("allow.txt")) << "# actors\n" << a.public_key << "\n\n  public-key = \"" << b.public_key
                                   << "\"\n";
  absl::StatusOr<std::set<std::string>> file = ReadAllowList(Path("allow.txt"));
  ASSERT_TRUE(file.ok()) << file.status();
  EXPECT_EQ(*file, (std::set<std::string>{a.public_key, b.public_key}));

  std::ofstream(Path("bad.txt")) << a.public_key << "\nnot-a-key\n";
  absl::StatusOr<std::set<std::string>> bad = ReadAllowList(Path("bad.txt"));
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(bad.status().message()), HasSubstr("bad.txt:2"));

  std::filesystem::create_directories(Path("empty"));
  absl::StatusOr<std::set<std::string>> empty = ReadAllowList(Path("empty"));
  EXPECT_EQ(empty.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(empty.status().message()), HasSubstr("holds no public key"));
}

// A ROUTER as the learner's control socket, behind CurveServer.
class CurveServerTest : public SecurityTest {
 protected:
  void SetUp() override {
    SecurityTest::SetUp();
    server_keys_ = Keys();
    client_keys_ = Keys();
    CurveServer::Options o;
    o.keys = server_keys_;
    o.allowed = {client_keys_.public_key};
    absl::StatusOr<std::unique_ptr<CurveServer>> s = CurveServer::Start(&ctx_, o);
    ASSERT_TRUE(s.ok()) << s.status();
    curve_ = std::move(*s);
    router_ = std::make_unique<zmq::socket_t>(ctx_, zmq::socket_type::router);
    SetLinger(*router_, 0ms);
    curve_->Setup(*router_);
    router_->bind("tcp://127.0.0.1:*");
    endpoint_ = absl::StrCat("tcp://127.0.0.1:", BoundPort(*router_));
  }
  void TearDown() override {
    for (auto& c : clients_) c->close();
    router_->close();  // before the ZAP handler goes (see ~CurveServer)
    curve_.reset();
    SecurityTest::TearDown();
  }

  zmq::socket_t& Client(const SocketSetup& setup) {
    auto s = std::make_unique<zmq::socket_t>(ctx_, zmq::socket_type::dealer);
    SetLinger(*s, 0ms);
    if (setup) setup(*s);
    s->connect(endpoint_);
    zmq::message_t m("hello", 5);
    s->send(m, zmq::send_flags::dontwait);  // queued until the handshake completes, if ever
    clients_.push_back(std::move(s));
    return *clients_.back();
  }

  // The messages the router received within `wait`.
  int Received(std::chrono::milliseconds wait) {
    int n = 0;
    const auto deadline = std::chrono::steady_clock::now() + wait;
    while (std::chrono::steady_clock::now() < deadline) {
      zmq::pollitem_t item{router_->handle(), 0, ZMQ_POLLIN, 0};
      Poll(&item, 1, 20ms);
      zmq::message_t id, body;
      while (TryRecv(*router_, &id)) {
        if (id.more() && TryRecv(*router_, &body)) ++n;
      }
    }
    return n;
  }

  zmq::context_t ctx_;
  CurveKeyPair server_keys_, client_keys_;
  std::unique_ptr<CurveServer> curve_;
  std::unique_ptr<zmq::socket_t> router_;
  std::vector<std::unique_ptr<zmq::socket_t>> clients_;
  std::string endpoint_;
};

TEST_F(CurveServerTest, AnAllowedClientGetsThrough) {
  Client(CurveClientSetup(client_keys_, server_keys_.public_key));
  ASSERT_TRUE(WaitUntil([&] { return curve_->counts().accepted >= 1; }, 10s));
  EXPECT_TRUE(WaitUntil([&] { return Received(50ms) > 0; }, 10s));
  EXPECT_EQ(curve_->counts().refused_key, 0);
}

TEST_F(CurveServerTest, AKeyNotOnTheListIsRefusedAndNothingArrives) {
  Client(CurveClientSetup(Keys(), server_keys_.public_key));
  ASSERT_TRUE(WaitUntil([&] { return curve_->counts().refused_key >= 1; }, 10s));
  EXPECT_EQ(Received(300ms), 0);
  EXPECT_EQ(curve_->counts().accepted, 0);
}

TEST_F(CurveServerTest, AClientWithoutKeysFailsTheHandshake) {
  Client(nullptr);
  ASSERT_TRUE(WaitUntil([&] { return curve_->counts().failed_handshakes >= 1; }, 10s));
  EXPECT_EQ(Received(300ms), 0);
  EXPECT_EQ(curve_->counts().accepted, 0);
}

TEST_F(CurveServerTest, AClientWithTheWrongServerKeyFailsTheHandshake) {
  Client(CurveClientSetup(client_keys_, Keys().public_key));
  ASSERT_TRUE(WaitUntil([&] { return curve_->counts().failed_handshakes >= 1; }, 10s));
  EXPECT_EQ(Received(300ms), 0);
  EXPECT_EQ(curve_->counts().accepted, 0);
}

TEST_F(CurveServerTest, OneZapHandlerPerContext) {
  CurveServer::Options o;
  o.keys = Keys();
  o.allowed = {Keys().public_key};
  absl::StatusOr<std::unique_ptr<CurveServer>> second = CurveServer::Start(&ctx_, o);
  EXPECT_EQ(second.status().code(), absl::StatusCode::kAlreadyExists);
  EXPECT_THAT(std::string(second.status().message()), HasSubstr("zeromq.zap.01"));
}

TEST_F(CurveServerTest, AnEndpointBoundBeforeSetupStaysPlain) {
  // What learner.control_local_bind relies on: security options reach only later binds.
  zmq::socket_t router(ctx_, zmq::socket_type::router);
  SetLinger(router, 0ms);
  router.bind("tcp://127.0.0.1:*");
  const std::string plain = absl::StrCat("tcp://127.0.0.1:", BoundPort(router));
  curve_->Setup(router);
  router.bind("tcp://127.0.0.1:*");
  const std::string secure = router.get(zmq::sockopt::last_endpoint);
  zmq::socket_t a(ctx_, zmq::socket_type::dealer), b(ctx_, zmq::socket_type::dealer);
  SetLinger(a, 0ms);
  SetLinger(b, 0ms);
  a.connect(plain);  // no keys, on the plain endpoint: accepted
  b.connect(secure);  // no keys, on the CURVE endpoint: refused
  zmq::message_t ma("a", 1), mb("b", 1);
  a.send(ma, zmq::send_flags::dontwait);
  b.send(mb, zmq::send_flags::dontwait);
  std::string got;
  ASSERT_TRUE(WaitUntil(
      [&] {
        zmq::pollitem_t item{router.handle(), 0, ZMQ_POLLIN, 0};
        Poll(&item, 1, 20ms);
        zmq::message_t id, body;
        while (TryRecv(router, &id) && id.more() && TryRecv(router, &body)) got += body.to_string();
        return !got.empty() && curve_->counts().failed_handshakes >= 1;
      },
      10s));
  EXPECT_EQ(got, "a");
  a.close();
  b.close();
  router.close();
}

TEST(CurveServerStartTest, RefusesAnEmptyAllowListAndBadKeys) {
  zmq::context_t ctx;
  absl::StatusOr<CurveKeyPair> k = GenerateCurveKeyPair();
  ASSERT_TRUE(k.ok());
  CurveServer::Options o;
  o.keys = *k;
  absl::StatusOr<std::unique_ptr<CurveServer>> s = CurveServer::Start(&ctx, o);
  EXPECT_EQ(s.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(s.status().message()), HasSubstr("allow-list"));
  o.allowed = {k->public_key};
  o.keys.secret_key = "short";
  s = CurveServer::Start(&ctx, o);
  EXPECT_EQ(s.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(s.status().message()), HasSubstr("secret key"));
}

}  // namespace
}  // namespace avdrl::service
