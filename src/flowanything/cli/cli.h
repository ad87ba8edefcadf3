#pragma once
// The flowanything command line: subcommands over the library. RunCli never throws; it prints one
// error line and returns a non-zero status.
namespace fa {

int RunCli(int argc, char** argv);

}  // namespace fa
