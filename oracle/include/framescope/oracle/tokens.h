// Who may call the oracle: bearer tokens, each belonging to a named client
// (a vehicle, or another caller such as a Prometheus scraper), read from a
// tokens file (framescope-oracle --token-file; docs/oracle-protocol.md,
// "Who is calling"):
//
//   # one client per line: NAME TOKEN
//   car-0042  9f1c...e2
//   prometheus 77ab...01
//
// NAME is an identity (base/identity.h); TOKEN is printable ASCII without
// spaces. Blank lines and lines starting with '#' are ignored. A name or a
// token listed twice is an error naming both lines; errors never quote a
// token. A fleet without per-vehicle tokens uses Shared: one token, whose
// callers name themselves in their requests.
// Thread-safety: a TokenTable is immutable once built; share it by const
// reference or shared_ptr<const TokenTable>.
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "framescope/base/status.h"

namespace framescope::oracle {

class TokenTable {
 public:
  // `source` names the text in errors ("tokens.txt:3: ...").
  static Result<TokenTable> Parse(std::string_view text, std::string_view source);
  static Result<TokenTable> Load(const std::string& path);
  // One token for every caller: Find gives "" for it.
  static TokenTable Shared(std::string token);

  // The name `token` belongs to ("" for a shared token), or nullopt when it
  // is none of them. Compares with every entry, each in constant time, so
  // the answer's timing says nothing about how much of a token matched.
  std::optional<std::string> Find(std::string_view token) const;
  std::size_t size() const { return entries_.size(); }
  bool shared() const { return entries_.size() == 1 && entries_[0].name.empty(); }

 private:
  struct Entry {
    std::string name;
    std::string token;
  };
  std::vector<Entry> entries_;
};

// The file --token-file names (or, when that is empty, the systemd
// credential oracle-token) if it holds NAME TOKEN lines, else "": a file of
// one word is one shared token, for LoadToken (client.h).
std::string TokensFileIfTable(const std::string& token_file);

}  // namespace framescope::oracle
