// framescope-eval: offline tools around the valuation library
// (framescope-eval(1); `framescope-eval COMMAND --help` for each command).
#include "commands.h"
#include "framescope/base/command_line.h"

int main(int argc, char** argv) {
  CLI::App app{
      "framescope-eval: offline tools around the valuation library: score frames, "
      "build FL-MMD profiles, bootstrap the first head, and run evaluation scenarios "
      "(docs/evaluation.md)",
      "framescope-eval"};
  app.require_subcommand(1);
  framescope::tools::CommandRun run;
  framescope::tools::AddScoreCommand(app, run);
  framescope::tools::AddProfileCommand(app, run);
  framescope::tools::AddBootstrapCommand(app, run);
  framescope::tools::AddRunCommand(app, run);
  framescope::tools::AddMergeCommand(app, run);
  framescope::tools::AddReportCommand(app, run);
  if (auto exit = framescope::ParseCommandLine(app, argc, argv)) return *exit;
  return run();
}
