#pragma once
// The flowanything command line: subcommands over the library. RunCli never throws; it prints one
// error line and returns a non-zero status.
#include <string>

namespace fa {

int RunCli(int argc, char** argv);

// The flag of a library option field (fa::OptionError::field): "depth_kind" -> "--depth-kind".
// Every option field is named after its flag, so the rule is the whole mapping.
std::string FlagForField(const std::string& field);

}  // namespace fa
