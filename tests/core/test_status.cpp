#include <gtest/gtest.h>

#include "modelcap/core/status.hpp"
#include "modelcap/core/strings.hpp"

namespace modelcap {

TEST(Status, OkAndError) {
  EXPECT_TRUE(Status::ok().isOk());
  Status s = notFound("no such topic '/x'");
  EXPECT_FALSE(s.isOk());
  EXPECT_EQ(s.code(), StatusCode::kNotFound);
  EXPECT_EQ(s.toString(), "not found: no such topic '/x'");
}

TEST(Result, ValueOrStatus) {
  Result<int> a = 3;
  ASSERT_TRUE(a.isOk());
  EXPECT_EQ(*a, 3);
  Result<int> b = invalidArgument("bad");
  EXPECT_FALSE(b.isOk());
  EXPECT_EQ(b.status().message(), "bad");
}

TEST(Strings, StrictParses) {
  EXPECT_EQ(parseInt("42"), 42);
  EXPECT_FALSE(parseInt("42x"));
  EXPECT_FALSE(parseInt(""));
  EXPECT_DOUBLE_EQ(*parseDouble("2.5"), 2.5);
  EXPECT_FALSE(parseDouble("2.5.1"));
  EXPECT_FALSE(parseDouble("nan"));
  EXPECT_FALSE(parseDouble("1e999"));
  EXPECT_TRUE(parseDouble("1e-320"));  // subnormal: still a number
  EXPECT_EQ(parseBool("true"), true);
  EXPECT_FALSE(parseBool("maybe"));
  EXPECT_EQ(split("a,b,,c", ','), (std::vector<std::string>{"a", "b", "", "c"}));
  EXPECT_EQ(trim("  x y \n"), "x y");
}

TEST(Strings, Fnv1aIsStable) {
  EXPECT_EQ(fnv1a64(""), 0xcbf29ce484222325ULL);
  EXPECT_EQ(fnv1a64("a"), 0xaf63dc4c8601ec8cULL);
}

}  // namespace modelcap
