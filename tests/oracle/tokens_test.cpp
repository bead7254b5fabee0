// The oracle's tokens file (oracle/tokens.h): who a token belongs to, and
// errors that name the line and never quote a token.
#include "framescope/oracle/tokens.h"

#include <gtest/gtest.h>

#include "framescope/base/identity.h"

namespace {

using framescope::oracle::TokenTable;

std::string ErrorOf(const std::string& text) {
  auto t = TokenTable::Parse(text, "tokens.txt");
  return t.ok() ? "" : t.status().message();
}

TEST(TokenTable, EachTokenNamesItsClient) {
  auto t = TokenTable::Parse("# the fleet\n\ncar-1  s3cret-one\r\n\tcar-2\ts3cret-two  \n", "t");
  ASSERT_TRUE(t.ok()) << t.status().message();
  EXPECT_EQ(t->size(), 2u);
  EXPECT_FALSE(t->shared());
  EXPECT_EQ(t->Find("s3cret-one"), "car-1");
  EXPECT_EQ(t->Find("s3cret-two"), "car-2");
  EXPECT_EQ(t->Find("s3cret-on"), std::nullopt) << "a prefix is not the token";
  EXPECT_EQ(t->Find("s3cret-one2"), std::nullopt);
  EXPECT_EQ(t->Find(""), std::nullopt);
  const TokenTable shared = TokenTable::Shared("everyone");
  EXPECT_TRUE(shared.shared());
  EXPECT_EQ(shared.Find("everyone"), "");
}

TEST(TokenTable, ErrorsNameTheLineAndNeverTheToken) {
  EXPECT_EQ(ErrorOf("car-1\n"), "tokens.txt:1: expected NAME TOKEN, found one word");
  EXPECT_EQ(ErrorOf("car-1 a b\n"),
            "tokens.txt:1: expected NAME TOKEN, found more words (a token has no spaces)");
  EXPECT_EQ(ErrorOf("\n-car s3cret\n"),
            "tokens.txt:2: the name '-car' must be 1-64 characters of A-Z a-z 0-9 . _ -, "
            "starting with a letter or digit");
  EXPECT_EQ(ErrorOf("car/1 s3cret\n").find("tokens.txt:1: the name 'car/1' must be"), 0u);
  EXPECT_EQ(ErrorOf("car-1 s3cret\ncar-1 other\n"),
            "tokens.txt:2: 'car-1' is listed twice (also at tokens.txt:1)");
  EXPECT_EQ(ErrorOf("car-1 s3cret\ncar-2 s3cret\n"),
            "tokens.txt:2: the token of 'car-2' is also 'car-1''s (tokens.txt:1): every client "
            "needs its own");
  EXPECT_EQ(ErrorOf("car-1 s3\x01"
                    "cret\n"),
            "tokens.txt:1: the token of 'car-1' must be printable ASCII");
  EXPECT_EQ(ErrorOf("# nobody\n"), "tokens.txt: no tokens in it");
  for (const std::string& e : {ErrorOf("car-1 s3cret\ncar-2 s3cret\n"), ErrorOf("car-1 a b\n")})
    EXPECT_EQ(e.find("s3cret"), std::string::npos) << e;
  auto missing = TokenTable::Load("/nonexistent/tokens.txt");
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().message(),
            "cannot read tokens file '/nonexistent/tokens.txt': No such file or directory");
}

TEST(Identity, APlainShortAlphabet) {
  EXPECT_EQ(framescope::IdentityError("car-0042"), "");
  EXPECT_EQ(framescope::IdentityError("A.b_c-9"), "");
  for (const char* bad : {"", "-x", "_x", "a b", "ä", "x/y"})
    EXPECT_NE(framescope::IdentityError(bad), "") << bad;
  EXPECT_NE(framescope::IdentityError(std::string(65, 'a')), "");
  EXPECT_EQ(framescope::ToIdentity("/dev/video0"), "dev-video0");
  EXPECT_EQ(framescope::ToIdentity("--my cam"), "my-cam");
  EXPECT_EQ(framescope::ToIdentity("..."), "");
  EXPECT_EQ(framescope::ToIdentity(std::string(100, 'x')).size(), 64u);
}

}  // namespace
