// The bundle loader on arbitrary bytes. The first byte picks what the rest is:
//   even: the whole file as read from disk (header, checksum and length checks);
//   odd:  a payload, framed by FrameBundlePayload (a valid header and CRC), so that mutations
//         reach the protobuf decoding and the consistency checks instead of dying on the checksum.
// A decoded bundle must validate and survive an encode / decode round trip byte for byte.
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "fuzz_support.h"
#include "gsh/bundle.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::string_view rest(reinterpret_cast<const char*>(data) + 1, size - 1);
  const std::string bytes = (data[0] & 1u) ? gsh::FrameBundlePayload(rest) : std::string(rest);
  auto bundle = gsh::DecodeBundle(bytes, "fuzz input");
  gsh::fuzz::Report("DecodeBundle", bundle.has_value(), bundle ? bundle->model_id : bundle.error().message);
  if (!bundle) {
    if (bundle.error().message.empty()) gsh::fuzz::Fail("DecodeBundle: an error without a message");
    return 0;
  }
  if (!gsh::ValidateBundle(*bundle)) gsh::fuzz::Fail("DecodeBundle returned a bundle that does not validate");
  const std::string encoded = gsh::EncodeBundle(*bundle);
  auto again = gsh::DecodeBundle(encoded, "re-encoded fuzz input");
  if (!again) gsh::fuzz::Fail("a decoded bundle, re-encoded, does not decode: " + again.error().message);
  if (gsh::EncodeBundle(*again) != encoded) gsh::fuzz::Fail("the bundle encoding does not round-trip");
  return 0;
}
