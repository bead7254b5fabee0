// The TOML helpers config/ and the scenario parser share: a value as an
// error message shows it, and a type's name.
#include "framescope/config/toml_node.h"

#include <gtest/gtest.h>

#include <string>

namespace framescope::config {
namespace {

// The value of `v` in the document "v = TEXT".
std::string Rendered(const std::string& text) {
  const toml::table t = toml::parse("v = " + text);
  return RenderToml(*t.get("v"));
}

TEST(TomlNode, ValuesAreShownAsTheFileWouldSpellThem) {
  EXPECT_EQ(Rendered("\"fast\""), "\"fast\"");
  EXPECT_EQ(Rendered("3"), "3");
  EXPECT_EQ(Rendered("2.0"), "2.0") << "a float stays a float";
  EXPECT_EQ(Rendered("0.0003"), "0.0003");
  EXPECT_EQ(Rendered("1e308"), "1e+308");
  EXPECT_EQ(Rendered("inf"), "inf") << "not inf.0";
  EXPECT_EQ(Rendered("-inf"), "-inf");
  EXPECT_EQ(Rendered("nan"), "nan");
  EXPECT_EQ(Rendered("true"), "true");
  EXPECT_EQ(Rendered("[1, 2.5, \"a\"]"), "[1, 2.5, \"a\"]");
  const std::string long_string = "\"" + std::string(100, 'x') + "\"";
  const std::string shown = Rendered(long_string);
  EXPECT_EQ(shown.size(), 60u);
  EXPECT_TRUE(shown.ends_with("...")) << shown;
}

TEST(TomlNode, TypesAndNumbers) {
  const toml::table t = toml::parse("i = 3\nf = 0.5\ns = \"x\"\na = [1]\n[t]\n");
  EXPECT_STREQ(TomlTypeName(*t.get("i")), "an integer");
  EXPECT_STREQ(TomlTypeName(*t.get("f")), "a float");
  EXPECT_STREQ(TomlTypeName(*t.get("s")), "a string");
  EXPECT_STREQ(TomlTypeName(*t.get("a")), "an array");
  EXPECT_STREQ(TomlTypeName(*t.get("t")), "a table");
  EXPECT_EQ(TomlNumber(*t.get("i")), 3.0);
  EXPECT_EQ(TomlNumber(*t.get("f")), 0.5);
  EXPECT_FALSE(TomlNumber(*t.get("s")).has_value());
}

}  // namespace
}  // namespace framescope::config
