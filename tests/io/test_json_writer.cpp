// JSON writer (io/json_writer.h): the four layouts byte for byte, numbers, quoting, misuse, and texts that the
// reader (io/json.h) reads back to the values written.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "core/error.h"
#include "io/json.h"
#include "io/json_writer.h"

namespace sw::json {
namespace {

using Layout = Writer::Layout;

TEST(JsonWriter, LayoutsByteForByte) {
  Writer b;
  b.begin_object().member("name", "a\"b").member("n", 3).key("list").begin_array().value(1).value(2).end_array();
  b.key("inner").begin_object().member("ok", true).key("none").null().end_object();
  b.key("one_line").begin_object(Layout::kInline).key("x").begin_array(Layout::kBlock).value(1).end_array().end_object();
  b.key("rows").begin_array(Layout::kBlock).begin_object(Layout::kInline).member("k", 1).end_object().value("s").end_array();
  b.key("empty").begin_object().end_object().end_object();
  EXPECT_EQ(b.str(),
            "{\n"
            "  \"name\": \"a\\\"b\",\n"
            "  \"n\": 3,\n"
            "  \"list\": [1, 2],\n"
            "  \"inner\": {\n"
            "    \"ok\": true,\n"
            "    \"none\": null\n"
            "  },\n"
            "  \"one_line\": {\"x\": [1]},\n"  // inside an inline container everything is inline
            "  \"rows\": [\n"
            "    {\"k\": 1},\n"
            "    \"s\"\n"
            "  ],\n"
            "  \"empty\": {}\n"
            "}\n");

  Writer c;
  c.begin_object(Layout::kCompact).member("kind", "train").key("units").begin_object().member("lr", "1").end_object();
  c.key("v").begin_array().value(-4).end_array().end_object();
  EXPECT_EQ(c.str(), R"({"kind":"train","units":{"lr":"1"},"v":[-4]})");  // no newline: not a block

  Writer l;
  l.begin_array(Layout::kLines);
  l.begin_object(Layout::kInline).member("token", "t1").key("xyz").raw("[1, 2, 3]").end_object();
  l.begin_object(Layout::kInline).member("token", "t2").end_object().end_array();
  EXPECT_EQ(l.str(), "[\n{\"token\": \"t1\", \"xyz\": [1, 2, 3]},\n{\"token\": \"t2\"}\n]\n");
  Writer e;
  EXPECT_EQ(e.begin_array(Layout::kLines).end_array().str(), "[]\n");
}

TEST(JsonWriter, NumbersAndQuoting) {
  Writer w;
  w.begin_array().number(0.1).number(0.1, 3).number(1.0 / 3.0, 10).number(2.5e-05);
  w.number(std::numeric_limits<double>::infinity());
  w.number(std::nan("")).number(-0.0).value(int64_t(1) << 40).value(size_t(7)).value("tab\there\n").end_array();
  EXPECT_EQ(w.str(), "[0.1, 0.1, 0.3333333333, 2.5e-05, null, null, -0.0, 1099511627776, 7, \"tab\\there\\n\"]");
  // what the reader reads back
  const Document d = Document::from_string(w.str());
  const auto& a = d.root().items;
  ASSERT_EQ(a.size(), 10u);
  EXPECT_EQ(a[0].number, 0.1);  // the shortest text reads back exactly
  EXPECT_DOUBLE_EQ(a[2].number, 0.3333333333);
  EXPECT_TRUE(a[4].is_null() && a[5].is_null());
  EXPECT_EQ(a[7].number, 1099511627776.0);
  EXPECT_EQ(a[9].str, "tab\there\n");
}

TEST(JsonWriter, MisuseIsAnError) {
  {
    Writer w;
    w.begin_object();
    EXPECT_THROW(w.value(1), Error);  // a value without a key
    EXPECT_THROW(w.str(), Error);     // still open
  }
  {
    Writer w;
    w.begin_array();
    EXPECT_THROW(w.key("k"), Error);  // a key in an array
    EXPECT_THROW(w.end_object(), Error);
  }
  {
    Writer w;
    w.begin_object().key("a");
    EXPECT_THROW(w.key("b"), Error);  // two keys in a row
    EXPECT_THROW(w.end_object(), Error);
  }
  {
    Writer w;
    w.value(1);
    EXPECT_THROW(w.value(2), Error);  // a second top-level value
  }
}

}  // namespace
}  // namespace sw::json
