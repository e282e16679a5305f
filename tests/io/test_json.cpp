// JSON reader: values, escapes, streaming, error positions, and a large-table timing.
#include <chrono>
#include <cmath>

#include "core/error.h"
#include "io/json.h"
#include "test_util.h"

using namespace sw;

TEST(Json, ParsesAllValueKinds) {
  auto d = json::Document::from_string(
      R"({"a": 1.5, "b": [1, -2e3, 0.25], "c": "x\"y\u00e9\n", "d": true, "e": null, "f": {"g": []}, "h": -0})");
  const auto& r = d.root();
  ASSERT_EQ(r.type, json::Type::Object);
  ASSERT_EQ(r.members.size(), 7u);
  EXPECT_DOUBLE_EQ(r.find("a")->number, 1.5);
  ASSERT_EQ(r.find("b")->items.size(), 3u);
  EXPECT_DOUBLE_EQ(r.find("b")->items[1].number, -2000.0);
  EXPECT_EQ(r.find("c")->str, "x\"y\xc3\xa9\n");
  EXPECT_TRUE(r.find("d")->boolean);
  EXPECT_TRUE(r.find("e")->is_null());
  EXPECT_EQ(r.find("f")->find("g")->type, json::Type::Array);
  EXPECT_EQ(r.find("zz"), nullptr);
}

TEST(Json, ExactLargeIntegersAndPythonNaN) {
  auto d = json::Document::from_string("[1535639716699138, NaN, -Infinity, 1e400]");
  const auto& a = d.root().items;
  EXPECT_EQ(static_cast<int64_t>(a[0].number), 1535639716699138LL);
  EXPECT_TRUE(std::isnan(a[1].number));
  EXPECT_TRUE(std::isinf(a[2].number) && a[2].number < 0);
  EXPECT_TRUE(std::isinf(a[3].number));
}

TEST(Json, StreamsTopLevelArray) {
  std::string text = "[ {\"token\": \"a\", \"v\": [1,2]},\n {\"token\": \"b\\u0041\"} ]\n";
  std::vector<std::string> tokens;
  size_t n = json::for_each_element_in(text, "t.json", [&](const json::Value& v, size_t i) {
    tokens.emplace_back(v.find("token")->str);
    EXPECT_EQ(i, tokens.size() - 1);
  });
  EXPECT_EQ(n, 2u);
  EXPECT_EQ(tokens, (std::vector<std::string>{"a", "bA"}));
  std::string empty = " [ ] ";
  EXPECT_EQ(json::for_each_element_in(empty, "e.json", [](const json::Value&, size_t) {}), 0u);
}

static std::string error_of(std::string text) {
  try {
    json::for_each_element_in(text, "bad.json", [](const json::Value&, size_t) {});
  } catch (const DataError& e) {
    return e.what();
  }
  return "";
}

TEST(Json, ErrorsNameFileLineAndByte) {
  EXPECT_EQ(error_of("[\n  {\"a\": 1,}\n]"),
            "bad.json: line 2, column 11 (byte 12): expected a string key in object, found '}'");
  EXPECT_NE(error_of("[1, 2").find("unexpected end of file"), std::string::npos);
  EXPECT_NE(error_of("[\"abc").find("unterminated string"), std::string::npos);
  EXPECT_NE(error_of("[01]").find("expected ',' or ']'"), std::string::npos);
  EXPECT_NE(error_of("[1.]").find("a digit must follow '.'"), std::string::npos);
  EXPECT_NE(error_of("{}").find("expected a top-level JSON array"), std::string::npos);
  EXPECT_NE(error_of("[tru]").find("invalid literal"), std::string::npos);
  EXPECT_NE(error_of("[1] x").find("trailing characters"), std::string::npos);
  EXPECT_NE(error_of("[\"a\\q\"]").find("invalid escape"), std::string::npos);
  EXPECT_NE(error_of("").find("empty file"), std::string::npos);
  EXPECT_THROW(json::for_each_element("/nonexistent/x.json", [](const json::Value&, size_t) {}), DataError);
}

// A trainval-sized ego_pose-like table must stream well inside the 60 s budget (here: 1/10 of
// trainval's ~2.63 M records, so expect well under 6 s even on a slow shared core).
TEST(Json, StreamsLargeTableFast) {
  std::string text = "[\n";
  const int n = 263000;
  char buf[512];
  for (int i = 0; i < n; ++i) {
    std::snprintf(buf, sizeof(buf),
                  "{\n\"token\": \"%032x\",\n\"timestamp\": %lld,\n\"rotation\": [-0.9577533448993807, "
                  "-0.00019688684166680218, 0.00167808978053876, 0.28758594469185705],\n\"translation\": "
                  "[1737.9475001330547, 1235.3873296523057, 0.0]\n}%s\n",
                  i, 1535639716773683LL + i, i + 1 < n ? "," : "");
    text += buf;
  }
  text += "]\n";
  auto t0 = std::chrono::steady_clock::now();
  double sum = 0;
  size_t count = json::for_each_element_in(text, "big.json", [&](const json::Value& v, size_t) {
    sum += v.find("translation")->items[0].number;
  });
  double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_EQ(count, static_cast<size_t>(n));
  EXPECT_NEAR(sum, 1737.9475001330547 * n, 1e-3 * n);
  EXPECT_LT(secs, 6.0) << "streaming " << text.size() / 1e6 << " MB took " << secs << " s";
  std::printf("[ perf ] %d records, %.1f MB in %.3f s (%.0f MB/s)\n", n, text.size() / 1e6, secs,
              text.size() / 1e6 / secs);
}

TEST(Json, QuoteEscapesWhatRfc8259RequiresAndReadsBack) {
  EXPECT_EQ(json::quote("plain words 1.5"), "\"plain words 1.5\"");
  EXPECT_EQ(json::quote("a\"b\\c"), "\"a\\\"b\\\\c\"");
  EXPECT_EQ(json::quote(std::string("t\tn\nr\rb\bf\f") + char(1) + char(0x1f)), "\"t\\tn\\nr\\rb\\bf\\f\\u0001\\u001f\"");
  EXPECT_EQ(json::quote("caf\xc3\xa9"), "\"caf\xc3\xa9\"");  // UTF-8 passes through
  // what quote writes, the reader gives back
  const std::string nasty = std::string("quote \" backslash \\ newline \n tab \t bell ") + char(7);
  const std::string doc = "{\"k\": " + json::quote(nasty) + "}";
  auto d = json::Document::from_string(doc);
  ASSERT_NE(d.root().find("k"), nullptr);
  EXPECT_EQ(std::string(d.root().find("k")->str), nasty);
}
