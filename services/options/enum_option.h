#pragma once

/// @file
/// A command-line option whose value is an enum, with the choices, the default shown in
/// --help and the parsing all taken from the enum's name table (common/base/enum_names.h).

#include <string>

#include <CLI/CLI.hpp>

#include "common/base/enum_names.h"

namespace octcal::cli {

/// Adds `flag` to `app`, setting *value to the named choice; *value's current value is the
/// default shown. `table` must outlive the app (the name tables are constants).
template <typename Enum, std::size_t N>
CLI::Option* AddEnumOption(CLI::App* app, const std::string& flag, Enum* value, const EnumNames<Enum, N>& table,
                           const std::string& help) {
  return app
      ->add_option_function<std::string>(
          flag, [value, &table](const std::string& name) { *value = *Parse(table, name); }, help)
      ->check(CLI::IsMember(Names(table)))
      ->default_str(NameOf(table, *value));
}

}  // namespace octcal::cli
