// A small text file read whole: a log, a port file, a run's validation.json.
#pragma once

#include <string>

namespace framescope::evaluation {

// The file's contents, "" when it cannot be read (callers treat a missing
// port file or log as "not yet"; a run's files are checked by their parser).
std::string ReadText(const std::string& path);

}  // namespace framescope::evaluation
