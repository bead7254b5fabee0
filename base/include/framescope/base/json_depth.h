// A bound on JSON nesting, checked on the raw text before a recursive
// parser sees it, so hostile input ("[[[[...") cannot exhaust the stack.
// Used by every parser of untrusted JSON (the oracle's wire, the control socket).
#pragma once

#include <string_view>

namespace framescope {

// True when no array or object in `text` nests deeper than `max_depth`
// (brackets inside strings do not count). Linear, allocation-free.
bool JsonNestingWithin(std::string_view text, int max_depth);

}  // namespace framescope
