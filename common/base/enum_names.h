#pragma once

/// @file
/// Names of enum values, from one table per enum: what files, JSON, messages and command-line
/// choices print and parse. A table lists every value once; `NameOf` a value outside its table
/// is a programming error (std::logic_error), `Parse` an unknown name is std::nullopt for the
/// caller to report with its context.
///
///   inline constexpr EnumNames<TipMethod, 3> kTipMethodNames{{
///       {TipMethod::kPaper, "paper"}, {TipMethod::kAxis, "axis"}, {TipMethod::kEnd, "end"}}};

#include <array>
#include <cstddef>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace octcal {

template <typename Enum>
struct EnumName {
  Enum value;
  std::string_view name;
};

template <typename Enum, std::size_t N>
using EnumNames = std::array<EnumName<Enum>, N>;

/// The name of `value`. Throws std::logic_error for a value the table does not list.
template <typename Enum, std::size_t N>
std::string NameOf(const EnumNames<Enum, N>& table, Enum value) {
  for (const EnumName<Enum>& entry : table) {
    if (entry.value == value) return std::string(entry.name);
  }
  throw std::logic_error("enum value " + std::to_string(static_cast<long long>(value)) + " has no name");
}

/// The value named `name` (exact match), or std::nullopt.
template <typename Enum, std::size_t N>
std::optional<Enum> Parse(const EnumNames<Enum, N>& table, std::string_view name) {
  for (const EnumName<Enum>& entry : table) {
    if (entry.name == name) return entry.value;
  }
  return std::nullopt;
}

/// "a, b or c": the names, for messages that say what is accepted.
template <typename Enum, std::size_t N>
std::string NameList(const EnumNames<Enum, N>& table) {
  std::string out;
  for (std::size_t n = 0; n < N; ++n) {
    if (n > 0) out += n + 1 == N ? " or " : ", ";
    out += table[n].name;
  }
  return out;
}

/// The names in the table's order (the command line's choices).
template <typename Enum, std::size_t N>
std::vector<std::string> Names(const EnumNames<Enum, N>& table) {
  std::vector<std::string> out;
  for (const EnumName<Enum>& entry : table) out.emplace_back(entry.name);
  return out;
}

}  // namespace octcal
