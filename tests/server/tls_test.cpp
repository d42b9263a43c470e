// TLS and mutual TLS with certificates made for the test by the openssl command line (skipped
// when it is not installed).
#include <cstdlib>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>

#include "gsh/server/server.h"
#include "server/test_server.h"

namespace gsh::server {
namespace {

namespace fs = std::filesystem;

std::string Read(const fs::path& path) {
  std::ifstream in(path);
  std::ostringstream out;
  out << in.rdbuf();
  return out.str();
}

// A CA, a server certificate for localhost and a client certificate signed by it, and a
// self-signed "stranger" certificate.
class Certificates {
 public:
  Certificates() : dir_(fs::temp_directory_path() / ("gsh_tls_test_" + std::to_string(::getpid()))) {
    fs::create_directories(dir_);
    std::ofstream(dir_ / "server.ext") << "subjectAltName=DNS:localhost,IP:127.0.0.1\n";
    const std::string d = dir_.string();
    const std::string key = " -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes";
    const std::string script =
        "cd '" + d + "' && openssl req -x509" + key + " -keyout ca.key -out ca.pem -days 2 -subj /CN=gsh-test-ca" +
        " && openssl req" + key + " -keyout server.key -out server.csr -subj /CN=localhost" +
        " && openssl x509 -req -in server.csr -CA ca.pem -CAkey ca.key -CAcreateserial -out server.pem -days 2"
        " -extfile server.ext" +
        " && openssl req" + key + " -keyout client.key -out client.csr -subj /CN=gsh-test-client" +
        " && openssl x509 -req -in client.csr -CA ca.pem -CAkey ca.key -CAcreateserial -out client.pem -days 2" +
        " && openssl req -x509" + key + " -keyout stranger.key -out stranger.pem -days 2 -subj /CN=stranger";
    ok_ = std::system(("(" + script + ") > /dev/null 2>&1").c_str()) == 0;
  }
  ~Certificates() { fs::remove_all(dir_); }

  bool ok() const { return ok_; }
  std::string Path(const char* name) const { return (dir_ / name).string(); }
  std::string Pem(const char* name) const { return Read(dir_ / name); }

 private:
  fs::path dir_;
  bool ok_ = false;
};

bool OpensslAvailable() { return std::system("openssl version > /dev/null 2>&1") == 0; }

grpc::Status Info(const std::shared_ptr<grpc::ChannelCredentials>& credentials, int port) {
  auto stub = v1::Classifier::NewStub(grpc::CreateChannel("127.0.0.1:" + std::to_string(port), credentials));
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(20));
  v1::GetModelInfoResponse info;
  return stub->GetModelInfo(&context, {}, &info);
}

class TlsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!OpensslAvailable()) GTEST_SKIP() << "openssl is not installed";
    certificates_ = std::make_unique<Certificates>();
    ASSERT_TRUE(certificates_->ok());
  }
  std::unique_ptr<Certificates> certificates_;
};

TEST_F(TlsTest, ServerCertificateOnly) {
  ServerConfig config = test::TestConfig();
  config.tls_cert = certificates_->Path("server.pem");
  config.tls_key = certificates_->Path("server.key");
  auto server = test::StartServer(config);
  ASSERT_TRUE(server);
  grpc::SslCredentialsOptions trusted;
  trusted.pem_root_certs = certificates_->Pem("ca.pem");
  const grpc::Status ok = Info(grpc::SslCredentials(trusted), server->port());
  EXPECT_TRUE(ok.ok()) << ok.error_message();
  EXPECT_FALSE(Info(grpc::InsecureChannelCredentials(), server->port()).ok());
}

TEST_F(TlsTest, MutualTlsRequiresAClientCertificateFromTheCa) {
  ServerConfig config = test::TestConfig();
  config.tls_cert = certificates_->Path("server.pem");
  config.tls_key = certificates_->Path("server.key");
  config.tls_client_ca = certificates_->Path("ca.pem");
  auto server = test::StartServer(config);
  ASSERT_TRUE(server);
  grpc::SslCredentialsOptions with_cert;
  with_cert.pem_root_certs = certificates_->Pem("ca.pem");
  with_cert.pem_private_key = certificates_->Pem("client.key");
  with_cert.pem_cert_chain = certificates_->Pem("client.pem");
  const grpc::Status ok = Info(grpc::SslCredentials(with_cert), server->port());
  EXPECT_TRUE(ok.ok()) << ok.error_message();
  grpc::SslCredentialsOptions without_cert;
  without_cert.pem_root_certs = certificates_->Pem("ca.pem");
  EXPECT_FALSE(Info(grpc::SslCredentials(without_cert), server->port()).ok());
  // A self-signed certificate the CA did not sign is refused too.
  grpc::SslCredentialsOptions stranger;
  stranger.pem_root_certs = certificates_->Pem("ca.pem");
  stranger.pem_private_key = certificates_->Pem("stranger.key");
  stranger.pem_cert_chain = certificates_->Pem("stranger.pem");
  EXPECT_FALSE(Info(grpc::SslCredentials(stranger), server->port()).ok());
}

}  // namespace
}  // namespace gsh::server
