// The flowanything executable: everything lives in the library; see src/flowanything/cli.
#include "flowanything/cli/cli.h"

int main(int argc, char** argv) { return fa::RunCli(argc, argv); }
