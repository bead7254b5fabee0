#include "framescope/evaluation/text_file.h"

#include <fstream>
#include <sstream>

namespace framescope::evaluation {

std::string ReadText(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace framescope::evaluation
