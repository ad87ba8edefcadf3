#pragma once
// The generate command's model flags (--depth-model, --seg-model, --inpaint-model, --mpi-model and
// their kinds).
#include <memory>
#include <string>

#include <CLI/CLI.hpp>

#include "flowanything/models/model_set.h"

namespace fa {

// The flags of a models/model_set.h ModelSpec (loaded there by LoadModels).
void AddModelFlags(CLI::App* generate, ModelSpec* spec);

}  // namespace fa
