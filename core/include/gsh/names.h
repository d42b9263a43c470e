#pragma once
// Enum <-> name tables: one table per enum serves both directions (reports and flags), and a
// failed parse lists the names it knows.

#include <array>
#include <cstddef>
#include <string>
#include <string_view>
#include <utility>

#include "gsh/error.h"

namespace gsh {

template <typename E, std::size_t N>
using NameTable = std::array<std::pair<E, std::string_view>, N>;

// The table's name for `value`, or "unknown".
template <typename E, std::size_t N>
constexpr std::string_view NameIn(const NameTable<E, N>& table, E value) {
  for (const auto& [v, name] : table) {
    if (v == value) return name;
  }
  return "unknown";
}

// The value named `name`; otherwise kInvalidArgument "unknown <what> '<name>' (a, b or c)".
template <typename E, std::size_t N>
Result<E> ParseIn(const NameTable<E, N>& table, std::string_view name, std::string_view what) {
  std::string known;
  for (std::size_t i = 0; i < N; ++i) {
    if (table[i].second == name) return table[i].first;
    known += i == 0 ? "" : i + 1 == N ? " or " : ", ";
    known += table[i].second;
  }
  return MakeError(ErrorCode::kInvalidArgument,
                   "unknown " + std::string(what) + " '" + std::string(name) + "' (" + known + ")");
}

}  // namespace gsh
