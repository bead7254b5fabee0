// Names of vehicles and cameras as they travel to the oracle
// (docs/oracle-protocol.md, "Who is calling"): in a User-Agent, a log line
// and a metric label, so a short, plain alphabet.
// Thread-safety: reentrant free functions.
#pragma once

#include <cstddef>
#include <string>
#include <string_view>

namespace framescope {

inline constexpr std::size_t kMaxIdentityLength = 64;

// "" when `name` is 1-64 characters of A-Z a-z 0-9 . _ -, the first a
// letter or digit; else what is wrong with it.
std::string IdentityError(std::string_view name);

// `text` made an identity: leading characters other than letters and
// digits dropped, other disallowed ones turned into '-', cut at 64
// characters; "" when nothing is left.
std::string ToIdentity(std::string_view text);

}  // namespace framescope
