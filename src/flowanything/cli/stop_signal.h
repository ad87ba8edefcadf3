#pragma once
// Ctrl-C and SIGTERM ask a long command to stop after the work in hand (the library polls
// StopRequested through its hooks; only the CLI installs handlers).
namespace fa {

void InstallStopHandlers();
bool StopRequested();

}  // namespace fa
