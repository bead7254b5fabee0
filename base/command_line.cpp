#include "framescope/base/command_line.h"

#include <cerrno>
#include <cstdlib>
#include <string>
#include <vector>

namespace framescope {

std::optional<int> ParseCommandLine(CLI::App& app, int argc, const char* const* argv,
                                    int usage_exit) {
  // Every message starts with the program's name, as the rest of its errors do.
  app.failure_message([](const CLI::App* failed, const CLI::Error& e) {
    const CLI::App* root = failed;
    while (root->get_parent() != nullptr) root = root->get_parent();
    std::string what = e.what();
    // CLI11 2.x lists unexpected arguments last-first ("1 --frobnicate" for
    // "--frobnicate 1"); name them in the order the user typed them.
    // (Recursively: with fallthrough, a subcommand's extras are its
    // parent's to report.)
    if (const std::vector<std::string> extras = failed->remaining(true);
        dynamic_cast<const CLI::ExtrasError*>(&e) != nullptr && !extras.empty()) {
      what = extras.size() == 1 ? "The following argument was not expected:"
                                : "The following arguments were not expected:";
      for (const std::string& arg : extras) what += " " + arg;
    }
    return root->get_name() + ": " + what + "\nRun with --help for more information.\n";
  });
  app.set_version_flag("--version", app.get_name() + " " + Version(), "print the version and exit");
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);  // prints "NAME: the problem" and "Run with --help for more information."
    return usage_exit;
  }
  return std::nullopt;
}

CLI::Validator PositiveInteger() {
  return CLI::Validator(
      [](std::string& v) -> std::string {
        char* end = nullptr;
        errno = 0;
        const long long n = std::strtoll(v.c_str(), &end, 10);
        return !v.empty() && *end == '\0' && errno == 0 && n >= 1
                   ? ""
                   : "'" + v + "' must be an integer >= 1";
      },
      "INT>=1");
}

}  // namespace framescope
