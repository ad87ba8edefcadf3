#pragma once
// Subcommand registration; each lives in its own file.
#include <functional>

#include <CLI/CLI.hpp>

namespace fa {

// Adds the subcommand to `app`; the returned function runs it after parsing (returns exit status).
std::function<int()> AddGenerateCommand(CLI::App& app);
std::function<int()> AddBenchCommand(CLI::App& app);
std::function<int()> AddEvalCommand(CLI::App& app);
std::function<int()> AddVizCommand(CLI::App& app);
std::function<int()> AddInspectCommand(CLI::App& app);
std::function<int()> AddMergeCommand(CLI::App& app);
std::function<int()> AddFlowCommand(CLI::App& app);
std::function<int()> AddRealismCommand(CLI::App& app);
std::function<int()> AddInpaintCommand(CLI::App& app);
std::function<int()> AddTrainCommand(CLI::App& app);
std::function<int()> AddPlotCommand(CLI::App& app);

}  // namespace fa
