// Mode enums and their YAML spellings (core/choice.h), and how the schema decodes, encodes and documents them.
#include <gtest/gtest.h>

#include <functional>
#include <string>
#include <vector>

#include "core/choice.h"
#include "core/config_schema.h"

namespace sw {

enum class Fruit { kApple, kPear, kQuince };
template <>
struct ChoiceNames<Fruit> {
  static constexpr Named<Fruit> list[] = {{Fruit::kApple, "apple"}, {Fruit::kPear, "pear"}, {Fruit::kQuince, "quince"}};
};

namespace {

struct Basket {
  Fruit fruit = Fruit::kPear;
  template <class V> void visit(V& v) { v.choice("fruit", fruit, "what is in the basket"); }
};

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

Basket decode(const std::string& yaml) {
  Basket b;
  const cfg::Origins origins;
  cfg::Decoder d(YAML::Load(yaml), "basket", origins);
  b.visit(d);
  d.finish();
  d.throw_if_issues();
  return b;
}

}  // namespace

TEST(Choice, NamesValuesAndParsing) {
  EXPECT_STREQ(choice_name(Fruit::kQuince), "quince");
  EXPECT_STREQ(choice_name(static_cast<Fruit>(7)), "?");
  EXPECT_EQ(choice_value<Fruit>("pear"), Fruit::kPear);
  EXPECT_FALSE(choice_value<Fruit>("Pear").has_value());  // spellings are exact
  EXPECT_EQ(choice_names<Fruit>(), (std::vector<std::string>{"apple", "pear", "quince"}));
  EXPECT_EQ(parse_choice<Fruit>("apple", "--fruit"), Fruit::kApple);
  const std::string e = error_of([] { parse_choice<Fruit>("quinse", "--fruit"); });
  EXPECT_NE(e.find("--fruit: 'quinse' is not one of {apple, pear, quince}; did you mean 'quince'?"), std::string::npos)
      << e;
}

TEST(Choice, SchemaDecodesEncodesAndDocumentsTheEnum) {
  EXPECT_EQ(decode("{}").fruit, Fruit::kPear);  // absent: the default stays
  EXPECT_EQ(decode("fruit: quince").fruit, Fruit::kQuince);
  const std::string e = error_of([] { decode("fruit: aple"); });
  EXPECT_NE(e.find("'basket.fruit': 'aple' is not one of {apple, pear, quince}; did you mean 'apple'?"),
            std::string::npos)
      << e;
  EXPECT_NE(error_of([] { decode("fruit: [apple]"); }).find("basket.fruit"), std::string::npos);

  Basket b;
  b.fruit = Fruit::kApple;
  YAML::Node node(YAML::NodeType::Map);
  cfg::Encoder enc(node);
  b.visit(enc);
  EXPECT_EQ(node["fruit"].as<std::string>(), "apple");

  std::vector<cfg::KeyDoc> docs;
  cfg::Documenter doc(docs);
  b.visit(doc);
  ASSERT_EQ(docs.size(), 1u);
  EXPECT_EQ(docs[0].type, "choice");
  EXPECT_EQ(docs[0].default_value, "apple");
  EXPECT_EQ(docs[0].constraint, "{apple, pear, quince}");
}

}  // namespace sw
