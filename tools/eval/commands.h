#pragma once

namespace framescope::tools {

// framescope-eval score ...; returns the process exit code.
int ScoreCommand(int argc, char** argv);
// framescope-eval profile build ...
int ProfileCommand(int argc, char** argv);
// framescope-eval bootstrap ...
int BootstrapCommand(int argc, char** argv);
// framescope-eval run --scenario FILE --out DIR ...
int RunCommand(int argc, char** argv);
// framescope-eval merge --out DIR RUN_DIR...
int MergeCommand(int argc, char** argv);
// framescope-eval report DIR
int ReportCommand(int argc, char** argv);

}  // namespace framescope::tools
