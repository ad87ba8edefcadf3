#include "flowanything/util/openmp_wait.h"

#include <sys/auxv.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdlib>
#include <string_view>

namespace fa {

bool OpenMpWaitChosenByUser() {
  return std::getenv(kOpenMpWaitVariable) != nullptr || std::getenv("GOMP_SPINCOUNT") != nullptr;
}

bool SubcommandWaitsPassively(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    const std::string_view a = argv[i];
    if (a.empty() || a[0] == '-') continue;  // --version, --help before the subcommand
    return a == "train";
  }
  return false;
}

namespace {

// True when /proc/self/exe is the program the kernel was asked to run (AT_EXECFN): not so under a
// loader or tool (ld.so ./flowanything, valgrind, qemu-user), where re-running /proc/self/exe with
// our arguments would run the tool wrongly.
bool SelfIsTheProgram() {
  const char* execfn = reinterpret_cast<const char*>(::getauxval(AT_EXECFN));
  struct stat self {}, asked {};
  return execfn && ::stat("/proc/self/exe", &self) == 0 && ::stat(execfn, &asked) == 0 && self.st_dev == asked.st_dev &&
         self.st_ino == asked.st_ino;
}

}  // namespace

void ExecWithPassiveOpenMpWait(int argc, char** argv) {
  if (OpenMpWaitChosenByUser() || !SubcommandWaitsPassively(argc, argv)) return;
  if (std::getenv("FLOWANYTHING_NO_REEXEC") != nullptr || !SelfIsTheProgram()) return;
  if (::setenv(kOpenMpWaitVariable, kOpenMpDefaultWait, 1) != 0) return;
  ::execv("/proc/self/exe", argv);
  // exec failed: run on with libgomp's own default, as before, and say so truthfully.
  ::unsetenv(kOpenMpWaitVariable);
}

}  // namespace fa
