#pragma once
// Errors are values: every fallible core function returns Result<T>.

#include <expected>
#include <functional>
#include <string>
#include <string_view>

namespace gsh {

enum class ErrorCode {
  kInvalidArgument,     // the caller's input is unusable (bad cloud, bad parameter)
  kNotFound,            // a named file does not exist
  kDataLoss,            // a file exists but its content is truncated or corrupt
  kUnimplemented,       // a format or option this build does not support
  kFailedPrecondition,  // the input is valid but a stage cannot work on it (degenerate geometry)
  kResourceExhausted,   // a limit was hit
  kCancelled,           // the caller asked to stop
  kDeadlineExceeded,    // the caller's time ran out
  kInternal,            // a library returned something it should not have
};

struct Error {
  ErrorCode code = ErrorCode::kInternal;
  std::string message;
};

template <typename T>
using Result = std::expected<T, Error>;

using Status = std::expected<void, Error>;

inline std::unexpected<Error> MakeError(ErrorCode code, std::string message) {
  return std::unexpected<Error>(Error{code, std::move(message)});
}

std::string_view ErrorCodeName(ErrorCode code);

// Asked between pipeline stages and inside the long ones; a non-OK status stops the work and is
// returned as is (the server's deadlines and cancellation). Empty: never stop.
using StopCheck = std::function<Status()>;

}  // namespace gsh
