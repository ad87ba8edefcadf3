// Layering test control: the same shape of call as io_violation.cc, into io itself, must link.
#include "flowanything/io/file.h"

int LayeringControl() { return static_cast<int>(fa::ReadFileBytes("/dev/null").size()); }
