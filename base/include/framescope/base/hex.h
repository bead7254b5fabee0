// Bytes as lower-case hex: digests that name cached files and models, and
// random tokens.
#pragma once

#include <cstdint>
#include <span>
#include <string>

namespace framescope {

// Two characters a byte, "" for no bytes.
std::string LowerHex(std::span<const std::uint8_t> bytes);

}  // namespace framescope
