#pragma once
// A minimal HTTP/1.0 GET on 127.0.0.1 for the tests that read the server's /metrics page.
// Returns the whole response (headers and body), or "" when nothing answered.

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstdint>
#include <string>

namespace gsh::test {

inline std::string HttpGet(int port, const std::string& path) {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) return "";
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(static_cast<std::uint16_t>(port));
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  std::string out;
  timeval timeout{10, 0};  // hang guard
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &timeout, sizeof timeout);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&address), sizeof address) == 0) {
    const std::string request = "GET " + path + " HTTP/1.0\r\nHost: localhost\r\n\r\n";
    if (::send(fd, request.data(), request.size(), 0) == static_cast<ssize_t>(request.size())) {
      char buffer[4096];
      for (ssize_t n; (n = ::recv(fd, buffer, sizeof buffer, 0)) > 0;) out.append(buffer, static_cast<std::size_t>(n));
    }
  }
  ::close(fd);
  return out;
}

// The value of one sample line ("name{labels} value") on a Prometheus text page; -1 when absent.
inline double MetricValue(const std::string& page, const std::string& sample) {
  for (std::size_t at = page.find(sample); at != std::string::npos; at = page.find(sample, at + 1)) {
    const bool line_start = at == 0 || page[at - 1] == '\n';
    const std::size_t after = at + sample.size();
    if (line_start && after < page.size() && page[after] == ' ') return std::stod(page.substr(after + 1));
  }
  return -1.0;
}

}  // namespace gsh::test
