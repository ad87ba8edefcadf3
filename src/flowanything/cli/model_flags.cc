#include "flowanything/cli/model_flags.h"

namespace fa {

void AddModelFlags(CLI::App*, ModelFlags*) {}

Models LoadModels(const ModelFlags&, int) { return {}; }

}  // namespace fa
