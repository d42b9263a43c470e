// gsh-client's TLS options against gsh-server with TLS and with mutual TLS, using a throw-away CA
// and certificates made by the openssl command line for each test.

#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "e2e/e2e_env.h"

namespace gsh::e2e {
namespace {

// A CA, a server certificate for localhost / 127.0.0.1 / gsh.test, and a client certificate,
// all P-256 (fast to make) and valid for two days.
class TestPki {
 public:
  TestPki() {
    std::ofstream(dir_ / "server.ext") << "subjectAltName=DNS:localhost,DNS:gsh.test,IP:127.0.0.1\n"
                                          "extendedKeyUsage=serverAuth\n";
    std::ofstream(dir_ / "client.ext") << "extendedKeyUsage=clientAuth\n";
    Openssl({"req", "-x509", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes", "-keyout",
             Path("ca.key"), "-out", Path("ca.pem"), "-days", "2", "-subj", "/CN=gsh test CA"});
    MakeSigned("server", "/CN=localhost");
    MakeSigned("client", "/CN=gsh test client");
  }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }

 private:
  void MakeSigned(const std::string& name, const std::string& subject) {
    Openssl({"req", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes", "-keyout",
             Path(name + ".key"), "-out", Path(name + ".csr"), "-subj", subject});
    Openssl({"x509", "-req", "-in", Path(name + ".csr"), "-CA", Path("ca.pem"), "-CAkey", Path("ca.key"),
             "-CAcreateserial", "-out", Path(name + ".pem"), "-days", "2", "-extfile", Path(name + ".ext")});
  }
  static void Openssl(std::vector<std::string> args) {
    args.insert(args.begin(), "/usr/bin/openssl");
    const ProcessResult r = RunProcess(args);
    if (r.exit_code != 0) throw std::runtime_error("openssl " + args[1] + " failed:\n" + r.err);
  }

  TempDir dir_;
};

client::ConnectionOptions Probe(const TestPki& pki, bool client_certificate) {
  client::ConnectionOptions o;
  o.tls_ca = pki.Path("ca.pem");
  if (client_certificate) {
    o.tls_cert = pki.Path("client.pem");
    o.tls_key = pki.Path("client.key");
  }
  return o;
}

class TlsE2eTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!std::filesystem::exists("/usr/bin/openssl")) GTEST_SKIP() << "no /usr/bin/openssl to make certificates";
  }
  TestPki pki_;
};

TEST_F(TlsE2eTest, ClientVerifiesTheServerAgainstItsCa) {
  ServerProcess server(kServerBinary, kDefaultModel,
                       {"--workers", "1", "--tls-cert", pki_.Path("server.pem"), "--tls-key", pki_.Path("server.key")},
                       Probe(pki_, false));
  const std::string ca = pki_.Path("ca.pem");
  ProcessResult r = RunClient(server.address(), {"--tls-ca", ca, "health"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.out, "SERVING\n");
  r = RunClient(server.address(), {"--tls-ca", ca, "--tls-server-name", "gsh.test", "info"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("model_id"), std::string::npos) << r.out;

  // Plain text to a TLS port, and a name the certificate does not carry, both fail.
  r = RunClient(server.address(), {"--timeout", "10", "health"});
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("error: UNAVAILABLE: "), std::string::npos) << r.err;
  r = RunClient(server.address(), {"--timeout", "10", "--tls-ca", ca, "--tls-server-name", "other.test", "health"});
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.err.find("error: UNAVAILABLE: "), std::string::npos) << r.err;
  EXPECT_EQ(server.Terminate(), 0) << server.Log();
}

TEST_F(TlsE2eTest, MutualTlsNeedsTheClientCertificate) {
  ServerProcess server(kServerBinary, kDefaultModel,
                       {"--workers", "1", "--tls-cert", pki_.Path("server.pem"), "--tls-key", pki_.Path("server.key"),
                        "--tls-client-ca", pki_.Path("ca.pem")},
                       Probe(pki_, true));
  const std::string ca = pki_.Path("ca.pem");
  ProcessResult r = RunClient(server.address(), {"--tls-ca", ca, "--tls-cert", pki_.Path("client.pem"), "--tls-key",
                                                 pki_.Path("client.key"), "health"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.out, "SERVING\n");
  r = RunClient(server.address(), {"--timeout", "10", "--tls-ca", ca, "health"});
  EXPECT_NE(r.exit_code, 0) << r.out;
  EXPECT_NE(r.err.find("error: UNAVAILABLE: "), std::string::npos) << r.err;
  EXPECT_EQ(server.Terminate(), 0) << server.Log();
}

// TLS mistakes stop the server at start-up (exit 2) with a message that names the problem,
// instead of serving plaintext or failing later as a bind error.
TEST_F(TlsE2eTest, MistakesInTheTlsSetUpRefuseToStart) {
  const auto start = [&](std::vector<std::string> args, std::vector<std::string> env = {}) {
    args.insert(args.begin(), {kServerBinary, "--model", kDefaultModel, "--address", "127.0.0.1:0"});
    return RunProcess(args, env);
  };
  // The client's key with the server's certificate.
  ProcessResult r = start({"--tls-cert", pki_.Path("server.pem"), "--tls-key", pki_.Path("client.key")});
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("the --tls-key file '" + pki_.Path("client.key") + "' does not match the certificate in the "
                       "--tls-cert file '" + pki_.Path("server.pem") + "'"),
            std::string::npos)
      << r.err;
  // A key where the certificate should be.
  r = start({"--tls-cert", pki_.Path("server.key"), "--tls-key", pki_.Path("server.key")});
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("holds no readable PEM certificate"), std::string::npos) << r.err;
  // Half a configuration.
  r = start({"--tls-cert", pki_.Path("server.pem")});
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("TLS needs both --tls-cert and --tls-key"), std::string::npos) << r.err;
  // A deployment that sets the variable but leaves it empty (a missing secret) meant TLS.
  r = start({}, {"GSH_TLS_CERT="});
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("GSH_TLS_CERT is set but empty"), std::string::npos) << r.err;
  // --require-tls (or GSH_REQUIRE_TLS) without certificates.
  r = start({"--require-tls"});
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_NE(r.err.find("--require-tls"), std::string::npos) << r.err;
  r = start({}, {"GSH_REQUIRE_TLS=1"});
  EXPECT_EQ(r.exit_code, 2) << r.err;
}

TEST_F(TlsE2eTest, RequireTlsServesWithCertificates) {
  ServerProcess server(kServerBinary, kDefaultModel,
                       {"--workers", "1", "--require-tls", "--tls-cert", pki_.Path("server.pem"), "--tls-key",
                        pki_.Path("server.key")},
                       Probe(pki_, false));
  const ProcessResult r = RunClient(server.address(), {"--tls-ca", pki_.Path("ca.pem"), "health"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(server.Terminate(), 0) << server.Log();
}

}  // namespace
}  // namespace gsh::e2e
