// What the project's two TOML readers share (framescope.toml in config/,
// scenario files in evaluation/): naming a value's type and showing a value
// in an error message, the same way in both.
// Thread-safety: pure functions.
#pragma once

#include <toml++/toml.h>

#include <optional>
#include <string>

namespace framescope::config {

// "a string", "an integer", "a float", "an array", ...: for "expected X, got Y".
const char* TomlTypeName(const toml::node& n);

// The value as the file would spell it (strings quoted, floats with a
// decimal point, arrays element by element), cut to 60 characters: the
// "key = VALUE" of an error message.
std::string RenderToml(const toml::node& n);

// An integer or a float as a double; nullopt for any other type.
std::optional<double> TomlNumber(const toml::node& n);

}  // namespace framescope::config
