#pragma once
// Structured log lines: one event name and key=value fields, written as text
// (`request request_id=ab12 method=ClassifyCloud code=OK ...`) or as one JSON object per line.

#include <initializer_list>
#include <memory>
#include <string>
#include <string_view>
#include <type_traits>

#include "gsh/error.h"

namespace spdlog {
class logger;
namespace sinks {
class sink;
}
}  // namespace spdlog

namespace gsh::server {

enum class LogFormat { kText, kJson };
enum class LogLevel { kDebug, kInfo, kWarn, kError, kOff };

Result<LogFormat> ParseLogFormat(std::string_view name);  // "text" | "json"
Result<LogLevel> ParseLogLevel(std::string_view name);    // "debug" | "info" | "warn" | "error" | "off"

struct LogField {
  LogField(std::string_view k, std::string_view v) : key(k), value(v) {}
  LogField(std::string_view k, const std::string& v) : key(k), value(v) {}
  LogField(std::string_view k, const char* v) : key(k), value(v) {}
  template <typename Number>
    requires std::is_arithmetic_v<Number>
  LogField(std::string_view k, Number v) : key(k), value(FormatNumber(v)), quoted(false) {}

  std::string_view key;
  std::string value;
  bool quoted = true;  // JSON: a string, not a number

 private:
  static std::string FormatNumber(double v);
  static std::string FormatNumber(long long v) { return std::to_string(v); }
  static std::string FormatNumber(unsigned long long v) { return std::to_string(v); }
  template <typename Number>
  static std::string FormatNumber(Number v) {
    if constexpr (std::is_floating_point_v<Number>) {
      return FormatNumber(static_cast<double>(v));
    } else if constexpr (std::is_signed_v<Number>) {
      return std::to_string(static_cast<long long>(v));
    } else {
      return std::to_string(static_cast<unsigned long long>(v));
    }
  }
};

class EventLog {
 public:
  // sink = nullptr writes to stderr.
  EventLog(LogFormat format, LogLevel level, std::shared_ptr<spdlog::sinks::sink> sink = nullptr);
  ~EventLog();

  void Write(LogLevel level, std::string_view event, std::initializer_list<LogField> fields) const;
  void Info(std::string_view event, std::initializer_list<LogField> fields) const {
    Write(LogLevel::kInfo, event, fields);
  }
  void Warn(std::string_view event, std::initializer_list<LogField> fields) const {
    Write(LogLevel::kWarn, event, fields);
  }
  void Flush() const;

 private:
  LogFormat format_;
  std::shared_ptr<spdlog::logger> logger_;
};

// The text of one event line, without timestamp and level (exposed for tests).
std::string FormatEvent(LogFormat format, std::string_view event, std::initializer_list<LogField> fields);

// A fresh 16-hex-digit id for requests that bring no usable x-request-id.
std::string NewRequestId();
// The client's x-request-id if it is 1..128 printable ASCII characters without spaces, else a new id.
std::string RequestIdOrNew(std::string_view from_client);

}  // namespace gsh::server
