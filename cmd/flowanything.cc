// The flowanything executable: everything lives in the library; see src/flowanything/cli.
#include "flowanything/cli/cli.h"
#include "flowanything/util/openmp_wait.h"
#include "flowanything/util/parallel.h"

int main(int argc, char** argv) {
  fa::ExecWithPassiveOpenMpWait(argc, argv);  // before anything starts a thread (util/openmp_wait.h)
  fa::ConfigureAllocatorForThroughput();
  return fa::RunCli(argc, argv);
}
