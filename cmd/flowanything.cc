// The flowanything executable: everything lives in the library; see src/flowanything/cli.
#include "flowanything/cli/cli.h"
#include "flowanything/util/parallel.h"

int main(int argc, char** argv) {
  fa::ConfigureAllocatorForThroughput();
  return fa::RunCli(argc, argv);
}
