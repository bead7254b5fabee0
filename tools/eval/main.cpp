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
  framescope::evaluation::CommandRun run;
  framescope::evaluation::AddScoreCommand(app, run);
  framescope::evaluation::AddProfileCommand(app, run);
  framescope::evaluation::AddBootstrapCommand(app, run);
  framescope::evaluation::AddRunCommand(app, run);
  framescope::evaluation::AddMergeCommand(app, run);
  framescope::evaluation::AddReportCommand(app, run);
  framescope::evaluation::AddPoolCommand(app, run);
  if (auto exit = framescope::ParseCommandLine(app, argc, argv)) return *exit;
  return run();
}
