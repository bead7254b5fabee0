// framescope-eval: offline tools around the valuation library.
#include <cstdio>
#include <cstring>

#include "commands.h"

namespace {

void Usage(std::FILE* to) {
  std::fputs(
      "usage: framescope-eval score --features FEATURES.csv [--reference REF.csv] [--config FILE]\n"
      "       framescope-eval score --video PATH [--reference REF.csv] [--config FILE] "
      "[--models-dir DIR]\n"
      "       framescope-eval profile build --video PATH|--images DIR --out PROFILE [--config "
      "FILE]\n"
      "       framescope-eval bootstrap --video PATH|--images DIR --out MODEL [--every N] "
      "[--max-frames N]\n"
      "                 [--steps N] [--validation-share S] [--trainer PATH] [--config FILE]\n"
      "       framescope-eval run --scenario FILE --out DIR [--cache DIR] [--only "
      "METHOD:RATE:SEED]...\n"
      "                 [--jobs N] [--models-dir DIR] [--no-report]\n"
      "       framescope-eval merge --out DIR [--no-report] RUN_DIR...\n"
      "       framescope-eval report DIR\n"
      "\n"
      "score   prints one CSV line per frame: seq,tntk,dynamics,w_s,mmd,value,final_at,selected\n"
      "        --features  one feature vector per line (comma-separated floats, frame order)\n"
      "        --video     runs the configured backbone on every frame of a video\n"
      "        --reference FL-MMD reference features (default: valuation.mmd.profile, else the\n"
      "                    first valuation.mmd.reservoir frames)\n"
      "        --config    a framescope.toml (default: built-in defaults)\n"
      "        --models-dir where relative model paths are found (default: "
      "$FRAMESCOPE_MODELS_DIR,\n"
      "                    else the installed models)\n"
      "\n"
      "profile build  a FL-MMD reference from target-domain footage: a uniform sample of\n"
      "        valuation.mmd.reservoir unit backbone features, as a feature CSV for\n"
      "        valuation.mmd.profile or --reference\n"
      "\n"
      "bootstrap  the first on-vehicle head, for learning.head: every N-th frame (at most\n"
      "        --max-frames, default 400) labelled by the oracle's detector in-process,\n"
      "        trained with framescope-train (--steps, default 300), validated on an evenly\n"
      "        spaced --validation-share (default 0.2); MODEL/head.json, MODEL/bootstrap.json,\n"
      "        the frames and manifest in MODEL/data/\n"
      "\n"
      "run     an evaluation scenario (docs/evaluation.md): every method, rate and seed it\n"
      "        names, through the daemon's valuation, selection, replay, trainer and\n"
      "        validation; DIR/results.csv, DIR/report.md, DIR/plots/*.png. Frames, features\n"
      "        and oracle labels are cached in --cache (default DIR/cache); --only runs one\n"
      "        arm (repeatable), --jobs arms at once (default: the CPUs)\n"
      "\n"
      "merge   joins runs of one scenario (say, one --only arm each) into DIR and reports\n"
      "report  writes DIR/report.md and DIR/plots/ again from DIR's results\n",
      to);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || std::strcmp(argv[1], "--help") == 0 || std::strcmp(argv[1], "-h") == 0) {
    Usage(argc < 2 ? stderr : stdout);
    return argc < 2 ? 2 : 0;
  }
  if (std::strcmp(argv[1], "score") == 0)
    return framescope::tools::ScoreCommand(argc - 2, argv + 2);
  if (std::strcmp(argv[1], "profile") == 0)
    return framescope::tools::ProfileCommand(argc - 2, argv + 2);
  if (std::strcmp(argv[1], "bootstrap") == 0)
    return framescope::tools::BootstrapCommand(argc - 2, argv + 2);
  if (std::strcmp(argv[1], "run") == 0) return framescope::tools::RunCommand(argc - 2, argv + 2);
  if (std::strcmp(argv[1], "merge") == 0)
    return framescope::tools::MergeCommand(argc - 2, argv + 2);
  if (std::strcmp(argv[1], "report") == 0)
    return framescope::tools::ReportCommand(argc - 2, argv + 2);
  std::fprintf(stderr, "framescope-eval: unknown command '%s'\n", argv[1]);
  Usage(stderr);
  return 2;
}
