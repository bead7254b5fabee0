// One command-line style for every program, on CLI11 (Debian's libcli11-dev):
// `--help` prints the options to stdout and exits 0; `--version` prints
// "PROGRAM VERSION" and exits 0; a usage error names the option and what is
// wrong with it on stderr, points at --help and exits `usage_exit` (2, the
// shell's "misuse", except where a program's contract says otherwise:
// framescope-train's is 64, EX_USAGE, docs/learning.md).
//
// Usage:
//   CLI::App app{"what it does", "framescope-train"};
//   app.add_option("--steps", steps, "...")->check(CLI::Range(1, 1000000));
//   if (auto exit = framescope::ParseCommandLine(app, argc, argv)) return *exit;
#pragma once

// GCC 12 at -O2 (the Debian package's flags) sees a "potential null pointer
// dereference" in libstdc++ code inlined into CLI11's string splitting;
// the warning is about the library's code, not ours, so it is silenced
// for CLI11's headers only.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wnull-dereference"
#include <CLI/CLI.hpp>
#pragma GCC diagnostic pop
#include <optional>

#include "framescope/base/version.h"

namespace framescope {

// Adds --version to `app`, then parses. Returns the exit code when the
// program should stop now (help, version, usage error; the message is
// printed), nothing when it should go on.
std::optional<int> ParseCommandLine(CLI::App& app, int argc, const char* const* argv,
                                    int usage_exit = 2);

// An integer >= 1 (CLI::PositiveNumber accepts 0.5 and prints its range as
// a 300-digit number).
CLI::Validator PositiveInteger();

}  // namespace framescope
