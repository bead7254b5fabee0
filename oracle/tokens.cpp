#include "framescope/oracle/tokens.h"

#include <cerrno>
#include <cstdlib>
#include <fstream>

#include "framescope/base/identity.h"
#include "framescope/base/read_file.h"

namespace framescope::oracle {
namespace {

bool ConstantTimeEqual(std::string_view a, std::string_view b) {
  unsigned char diff = a.size() == b.size() ? 0 : 1;
  for (std::size_t i = 0; i < a.size(); ++i)
    diff |= static_cast<unsigned char>(a[i] ^ (i < b.size() ? b[i] : 0));
  return diff == 0;
}

bool IsTokenChar(char c) {
  return static_cast<unsigned char>(c) >= 0x21 && static_cast<unsigned char>(c) <= 0x7e;
}

std::string_view Trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r'))
    s.remove_suffix(1);
  return s;
}

}  // namespace

Result<TokenTable> TokenTable::Parse(std::string_view text, std::string_view source) {
  TokenTable table;
  std::vector<std::size_t> lines;  // of each entry
  std::size_t line_no = 0;
  while (!text.empty()) {
    const std::size_t nl = text.find('\n');
    std::string_view line = Trim(text.substr(0, nl));
    text = nl == std::string_view::npos ? std::string_view() : text.substr(nl + 1);
    ++line_no;
    if (line.empty() || line.front() == '#') continue;
    const std::string at = std::string(source) + ":" + std::to_string(line_no) + ": ";
    const std::size_t gap = line.find_first_of(" \t");
    if (gap == std::string_view::npos)
      return InvalidArgument(at + "expected NAME TOKEN, found one word");
    const std::string_view name = line.substr(0, gap);
    const std::string_view token = Trim(line.substr(gap));
    if (const std::string why = IdentityError(name); !why.empty())
      return InvalidArgument(at + "the name '" + std::string(name).substr(0, 80) + "' " + why);
    if (token.find_first_of(" \t") != std::string_view::npos)
      return InvalidArgument(at + "expected NAME TOKEN, found more words (a token has no spaces)");
    for (char c : token)
      if (!IsTokenChar(c))
        return InvalidArgument(at + "the token of '" + std::string(name) +
                               "' must be printable ASCII");
    for (std::size_t i = 0; i < table.entries_.size(); ++i) {
      const std::string first = std::string(source) + ":" + std::to_string(lines[i]);
      if (table.entries_[i].name == name)
        return InvalidArgument(at + "'" + std::string(name) + "' is listed twice (also at " +
                               first + ")");
      if (table.entries_[i].token == token)
        return InvalidArgument(at + "the token of '" + std::string(name) + "' is also '" +
                               table.entries_[i].name + "''s (" + first +
                               "): every client needs its own");
    }
    table.entries_.push_back({std::string(name), std::string(token)});
    lines.push_back(line_no);
  }
  if (table.entries_.empty()) return InvalidArgument(std::string(source) + ": no tokens in it");
  return table;
}

Result<TokenTable> TokenTable::Load(const std::string& path) {
  FS_ASSIGN_OR_RETURN(auto text, ReadFile(path, "tokens file"));
  return Parse(text, path);
}

TokenTable TokenTable::Shared(std::string token) {
  TokenTable table;
  table.entries_.push_back({"", std::move(token)});
  return table;
}

std::optional<std::string> TokenTable::Find(std::string_view token) const {
  const Entry* found = nullptr;
  for (const Entry& e : entries_)
    if (ConstantTimeEqual(token, e.token) && !found) found = &e;
  if (!found) return std::nullopt;
  return found->name;
}

std::string TokensFileIfTable(const std::string& token_file) {
  std::string path = token_file;
  if (path.empty()) {
    const char* creds = std::getenv("CREDENTIALS_DIRECTORY");
    if (!creds || !*creds) return "";
    path = std::string(creds) + "/oracle-token";
  }
  std::ifstream in(path, std::ios::binary);
  std::string line;
  while (std::getline(in, line)) {
    const std::string_view l = Trim(line);
    if (l.empty() || l.front() == '#') continue;
    return l.find_first_of(" \t") != std::string_view::npos ? path : "";
  }
  return "";
}

}  // namespace framescope::oracle
