#pragma once
// Private to gsh_io: one reader per format, all returning gsh types.

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "gsh/cloud.h"
#include "gsh/error.h"

namespace gsh::io_detail {

std::string Describe(const std::filesystem::path& path);
Status CheckReadable(const std::filesystem::path& path);
// The whole file (readers that parse from memory); kNotFound or kDataLoss with the file named.
Result<std::string> ReadFileBytes(const std::filesystem::path& path);
// A kDataLoss error naming the file and the 1-based line.
Error LineError(const std::filesystem::path& path, std::size_t line, const std::string& what);

// What a mesh-capable format holds: vertices (with normals when the file has them) and triangles,
// possibly none (a file of bare points).
struct Geometry {
  Cloud vertices;
  std::vector<std::array<int, 3>> triangles;
};

// Walks a text one line at a time (split at '\n'; a '\r' before it is left to the caller),
// numbering lines from 1 for messages.
class TextLines {
 public:
  explicit TextLines(std::string_view text) : text_(text) {}
  // The next line into `line`; false at the end of the text.
  bool Next(std::string_view& line) {
    if (start_ >= text_.size()) return false;
    std::size_t end = text_.find('\n', start_);
    if (end == std::string_view::npos) end = text_.size();
    line = text_.substr(start_, end - start_);
    start_ = end + 1;
    ++number_;
    return true;
  }
  // The number of the line last returned.
  std::size_t number() const { return number_; }
  // Where the text after the line last returned begins (may be past the end).
  std::size_t offset() const { return start_; }

 private:
  std::string_view text_;
  std::size_t start_ = 0;
  std::size_t number_ = 0;
};

inline bool IsBlank(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v'; }

// The next blank-separated word of `text` from `pos` (empty at the end).
inline std::string_view NextWord(std::string_view text, std::size_t& pos) {
  while (pos < text.size() && IsBlank(text[pos])) ++pos;
  const std::size_t start = pos;
  while (pos < text.size() && !IsBlank(text[pos])) ++pos;
  return text.substr(start, pos - start);
}

// A word from a file for a message: quoted, at most 40 characters.
inline std::string Quote(std::string_view word) {
  std::string out(1, '\'');
  out.append(word.substr(0, 40)).push_back('\'');
  return out;
}

// A finite number with no fractional part (a count or an index as a file wrote it).
bool IsWholeNumber(double v);
// A number read from a file, for a message: "12", "-2", "1.5".
std::string FormatNumber(double v);

// Splits a line into numbers (separated by blanks, commas or semicolons); returns the index of
// the first token that is not a number, or -1.
int ParseNumbers(std::string_view line, std::vector<double>& out);
// One number token, as ParseNumbers reads each (a leading '+' allowed); false if it is not one.
bool ParseNumber(std::string_view token, double& out);

Result<Cloud> ReadXyz(const std::filesystem::path& path, bool with_normals);
Result<Cloud> ReadPcd(const std::filesystem::path& path);                // own reader, PCL blob
Result<Geometry> ReadOff(const std::filesystem::path& path);             // own reader (off_reader.cpp)
Result<Geometry> ReadPly(const std::filesystem::path& path);             // own reader (ply_reader.cpp)
Result<Geometry> ReadObj(const std::filesystem::path& path);             // own reader (obj_stl_readers.cpp)
Result<Geometry> ReadStl(const std::filesystem::path& path);             // own reader, ascii or binary

}  // namespace gsh::io_detail
