#include "framescope/base/identity.h"

#include <cctype>

namespace framescope {
namespace {

bool Allowed(char c) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '.' ||
         c == '_' || c == '-';
}

}  // namespace

std::string IdentityError(std::string_view name) {
  bool ok = !name.empty() && name.size() <= kMaxIdentityLength &&
            std::isalnum(static_cast<unsigned char>(name[0])) != 0;
  for (char c : name) ok = ok && Allowed(c);
  return ok ? "" : "must be 1-64 characters of A-Z a-z 0-9 . _ -, starting with a letter or digit";
}

std::string ToIdentity(std::string_view text) {
  std::string out;
  for (char c : text) {
    if (out.size() == kMaxIdentityLength) break;
    if (out.empty() && std::isalnum(static_cast<unsigned char>(c)) == 0) continue;
    out += Allowed(c) ? c : '-';
  }
  return out;
}

}  // namespace framescope
