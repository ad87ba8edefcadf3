#pragma once
// Option plumbing shared by subcommands: flag wrappers over the library's option-text parsers
// (their errors name the flag), enum flags bound through the enums' EnumName tables, and the
// generator's options as `generate` and `bench` bind them.
#include <string>
#include <utility>
#include <vector>

#include <CLI/CLI.hpp>

#include "flowanything/generator/pair_generator.h"
#include "flowanything/geometry/intrinsics.h"
#include "flowanything/geometry/rigid3.h"
#include "flowanything/util/enum_names.h"

namespace fa {

// "1,2.5,-3" -> {1, 2.5, -3}; every item a number (callers check finiteness and ranges).
std::vector<double> ParseNumberList(const std::string& text, const std::string& flag);
// ParseRigid3 (geometry/rigid3.h) with errors naming `flag`.
Rigid3 ParseRigidMotion(const std::string& text, const std::string& flag);
// "H,W" -> {H, W}: two whole numbers (callers check ranges).
std::pair<int, int> ParseSizePair(const std::string& text, const std::string& flag);
// ParseIntrinsics (geometry/intrinsics.h) with errors naming `flag`.
Intrinsics ParseIntrinsicsText(const std::string& text, const std::string& flag);

// The option field a flag sets: "--depth-kind" -> "depth_kind" (FlagForField's inverse).
std::string FieldForFlag(const std::string& flag);

// Binds an enum field to `flag` through its EnumName table: the names are its only values (shown
// as TEXT, the field's value as the default). A bad value is refused while parsing with the
// library's OptionError (EnumFromName), which RunCli prints with the field spelled as the flag:
// "--layout: unknown layout 'x' (samples, flat, webdataset)", exit status 1.
template <typename T, size_t N>
CLI::Option* AddEnumOption(CLI::App* app, const std::string& flag, T* field, const EnumName<T> (&table)[N],
                           const std::string& help, const char* noun = "value") {
  const CLI::Validator to_value(
      [&table, noun, name = FieldForFlag(flag)](std::string& text) {
        text = std::to_string(static_cast<int>(EnumFromName(table, text, name.c_str(), noun)));
        return std::string();
      },
      "");
  return app->add_option(flag, *field, help)->transform(to_value)->type_name("TEXT")->default_str(EnumToName(table, *field));
}

// GeneratorOptions as the CLI fills it: its own fields bound to flags directly, and the options
// with a syntax of their own as text until Resolve.
struct GeneratorFlags {
  GeneratorOptions options;
  MotionPreset preset = MotionPreset::kDriving;
  std::vector<std::string> ranges;          // "NAME:LO,HI" overrides of the preset (MotionRanges::Override)
  std::string motion;                       // an explicit camera motion (ParseRigid3)
  std::vector<std::string> object_motions;  // "K:MOTION" (ObjectOptions::AddExplicitOwn)
  std::string inpaint = kDefaultInpainter;  // MakeInpainter's name
  // The options with the texts applied, checked; throws fa::OptionError naming the field.
  GeneratorOptions Resolve() const;
};

}  // namespace fa
