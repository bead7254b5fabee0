// framescope-eval's commands. Each Add*Command registers its subcommand and
// its options on `app` (base/command_line.h); when the command line names
// it, `run` is set to the command, which returns the process exit code.
#pragma once

#include <functional>

#include "framescope/base/command_line.h"

namespace framescope::evaluation {

using CommandRun = std::function<int()>;

// framescope-eval score ...
void AddScoreCommand(CLI::App& app, CommandRun& run);
// framescope-eval profile build ...
void AddProfileCommand(CLI::App& app, CommandRun& run);
// framescope-eval bootstrap ...
void AddBootstrapCommand(CLI::App& app, CommandRun& run);
// framescope-eval run --scenario FILE --out DIR ...
void AddRunCommand(CLI::App& app, CommandRun& run);
// framescope-eval merge --out DIR RUN_DIR...
void AddMergeCommand(CLI::App& app, CommandRun& run);
// framescope-eval report DIR
void AddReportCommand(CLI::App& app, CommandRun& run);
// framescope-eval pool --out DIR RUN_DIR...
void AddPoolCommand(CLI::App& app, CommandRun& run);

}  // namespace framescope::evaluation
