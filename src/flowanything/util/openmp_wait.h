#pragma once
// How idle OpenMP threads wait. LibTorch and OpenBLAS run on libgomp, whose idle threads spin on
// their core for a while before they sleep. Alone on the machine that is the fastest wait; beside
// another busy process (a second `train`, `generate` beside `train`) spinning threads take the
// cores the other process's threads need, and both slow down many times over (docs/performance.md,
// "Several processes on one machine").
//
// `train` waits passively (sleeps at once): its thread count must stay as asked, because LibTorch's
// sums depend on it and a run must give the same weights and resume bit for bit. That costs it
// 9-30 % alone. `flow`, `eval` and `bench` keep libgomp's spinning and instead give the networks the
// cores other processes leave, re-read before each pair (nets/thread_share.h); their outputs may
// then differ in the last bits between a loaded and an idle machine, as they do between --threads.
//
// libgomp reads its environment once, when it is loaded, before main() runs; the executable links
// it through OpenCV's BLAS, so the only way to choose the policy for ourselves is to set the
// variable and start the program again (exec, same pid, same arguments).

namespace fa {

// The name of the variable libgomp reads, and the value we choose.
inline constexpr const char* kOpenMpWaitVariable = "OMP_WAIT_POLICY";
inline constexpr const char* kOpenMpDefaultWait = "PASSIVE";

// True when the user has chosen a wait behaviour themselves (OMP_WAIT_POLICY or GOMP_SPINCOUNT set,
// to any value): then we leave it alone.
bool OpenMpWaitChosenByUser();

// True for the subcommand that waits passively (train): only it pays the ~30 ms of a second start.
bool SubcommandWaitsPassively(int argc, char** argv);

// Call first thing in main(): for that subcommand, unless the user chose, sets
// OMP_WAIT_POLICY=PASSIVE and re-executes /proc/self/exe with the same arguments. Returns (doing
// nothing) otherwise: FLOWANYTHING_NO_REEXEC set, run under a loader or tool (/proc/self/exe is
// not the program), or the exec failed (the variable is then unset again). On success it does
// not return.
void ExecWithPassiveOpenMpWait(int argc, char** argv);

}  // namespace fa
