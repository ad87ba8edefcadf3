#pragma once
// A closed set of names for an enum, from one table: the parser, the printer and the list of
// choices in the error message all read it, so they cannot drift apart (COLMAP's MAKE_ENUM_CLASS,
// without the macro). A table is a plain array beside the enum, in its header, so that the CLI
// binds the flag through it too (cli/option_parsing.h AddEnumOption):
//
//   inline constexpr EnumName<Layout> kLayoutNames[] = {{Layout::kSamples, "samples"}, {Layout::kFlat, "flat"}};
//   Layout ParseLayout(const std::string& s) { return EnumFromName(kLayoutNames, s, "layout", "layout"); }
#include <cstddef>
#include <string>
#include <string_view>

#include "flowanything/util/error.h"

namespace fa {

template <typename T>
struct EnumName {
  T value;
  const char* name;
};

// "a, b, c": the table's names in its order, for messages and help text.
template <typename T, size_t N>
std::string EnumNameList(const EnumName<T> (&table)[N]) {
  std::string list;
  for (const EnumName<T>& e : table) list += (list.empty() ? "" : ", ") + std::string(e.name);
  return list;
}

// The value called `name` (exact, case-sensitive). Otherwise OptionError(field, ": unknown NOUN
// 'NAME' (a, b, c)"): the field is the option's library name ("depth_kind"), which the CLI turns
// into its flag; `noun` is the message's word for the thing named ("layout", "kind").
template <typename T, size_t N>
T EnumFromName(const EnumName<T> (&table)[N], std::string_view name, const char* field, const char* noun = "value") {
  for (const EnumName<T>& e : table)
    if (name == e.name) return e.value;
  throw OptionError(field, std::string(": unknown ") + noun + " '" + std::string(name) + "' (" + EnumNameList(table) + ")");
}

// The name of `value`; "?" for a value not in the table (one cast from an out-of-range int).
template <typename T, size_t N>
const char* EnumToName(const EnumName<T> (&table)[N], T value) {
  for (const EnumName<T>& e : table)
    if (e.value == value) return e.name;
  return "?";
}

// True when `value` is in the table (an enum field set from an out-of-range int is not).
template <typename T, size_t N>
bool IsKnownEnum(const EnumName<T> (&table)[N], T value) {
  for (const EnumName<T>& e : table)
    if (e.value == value) return true;
  return false;
}

}  // namespace fa
