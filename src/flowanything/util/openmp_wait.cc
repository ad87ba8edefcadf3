#include "flowanything/util/openmp_wait.h"

#include <unistd.h>

#include <cstdlib>
#include <string_view>

namespace fa {

bool OpenMpWaitChosenByUser() {
  return std::getenv(kOpenMpWaitVariable) != nullptr || std::getenv("GOMP_SPINCOUNT") != nullptr;
}

bool SubcommandUsesOpenMp(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    const std::string_view a = argv[i];
    if (a.empty() || a[0] == '-') continue;  // --version, --help before the subcommand
    return a == "train" || a == "flow" || a == "eval" || a == "bench";
  }
  return false;
}

void ExecWithPassiveOpenMpWait(int argc, char** argv) {
  if (OpenMpWaitChosenByUser() || !SubcommandUsesOpenMp(argc, argv)) return;
  if (::setenv(kOpenMpWaitVariable, kOpenMpDefaultWait, 1) != 0) return;
  ::execv("/proc/self/exe", argv);
  // exec failed (no /proc): run on with libgomp's own default, as before; the variable now set
  // still reaches the processes we start.
}

}  // namespace fa
