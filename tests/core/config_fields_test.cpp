// The generic field-list reader, validator and printers (core/config_fields.hpp).
#include "cinepilot/core/config_fields.hpp"

#include <array>
#include <cmath>
#include <cstdint>
#include <string>

#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

namespace cinepilot::config {
namespace {

enum class Mode { kA, kB };

struct Inner {
  std::uint8_t byte = 7;
  std::array<double, 3> xyz{1, 2, 3};
};

struct Sample {
  double rate_hz = 5;
  int count = 8;
  bool on = true;
  std::string name = "x";
  Mode mode = Mode::kA;
  double angle_rad = M_PI / 2;
  Inner inner;
};

Fields<Sample> sampleFields() {
  Fields<Sample> f;
  f.number(
       "rate_hz", [](Sample& s) -> double& { return s.rate_hz; }, "Hz", leftOpen(0, 100), "rate")
      .number(
          "count", [](Sample& s) -> int& { return s.count; }, "", closed(2, 4096), "slots")
      .flag(
          "on", [](Sample& s) -> bool& { return s.on; }, "switch")
      .text(
          "name", [](Sample& s) -> std::string& { return s.name; }, "label", true)
      .choice(
          "mode", [](Sample& s) -> Mode& { return s.mode; },
          std::vector<std::pair<std::string, Mode>>{{"a", Mode::kA}, {"b", Mode::kB}}, "mode")
      .number(
          "angle_deg", [](Sample& s) -> double& { return s.angle_rad; }, "deg", closed(-90, 90),
          "tilt", M_PI / 180)
      .section("inner", "nested")
      .number(
          "inner.byte", [](Sample& s) -> std::uint8_t& { return s.inner.byte; }, "",
          closed(0, 1000), "a byte (range clipped to 255 by the member type)")
      .vector(
          "inner.xyz", [](Sample& s) -> std::array<double, 3>& { return s.inner.xyz; }, 3, "m",
          anyFinite(), "offset");
  return f;
}

std::string errorOf(const std::string& yaml) {
  Sample s;
  try {
    sampleFields().read(YAML::Load(yaml), "sec", s);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

TEST(ConfigFields, ReadsEveryKindAndConvertsUnits) {
  Sample s;
  sampleFields().read(YAML::Load("{rate_hz: 10, count: 1e2, on: false, name: y, mode: b, "
                                 "angle_deg: 45, inner: {byte: 255, xyz: [4, 5, 6]}}"),
                      "sec", s);
  EXPECT_EQ(s.rate_hz, 10);
  EXPECT_EQ(s.count, 100);
  EXPECT_FALSE(s.on);
  EXPECT_EQ(s.name, "y");
  EXPECT_EQ(s.mode, Mode::kB);
  EXPECT_NEAR(s.angle_rad, M_PI / 4, 1e-12);
  EXPECT_EQ(s.inner.byte, 255);
  EXPECT_EQ(s.inner.xyz[2], 6);
}

TEST(ConfigFields, MissingKeysAndNullSectionsKeepDefaults) {
  Sample s;
  sampleFields().read(YAML::Load("{inner: }"), "sec", s);
  sampleFields().read(YAML::Node(), "sec", s);
  EXPECT_EQ(s.count, 8);
  EXPECT_EQ(s.inner.byte, 7);
}

TEST(ConfigFields, BadValuesNameTheFullKeyAndTheRule) {
  EXPECT_EQ(errorOf("{rate_hz: .inf}"), "sec.rate_hz = .inf: must be a finite number in (0, 100]");
  EXPECT_EQ(errorOf("{rate_hz: .nan}"), "sec.rate_hz = .nan: must be a finite number in (0, 100]");
  EXPECT_EQ(errorOf("{rate_hz: 0}"), "sec.rate_hz = 0: must be a finite number in (0, 100]");
  EXPECT_EQ(errorOf("{rate_hz: fast}"), "sec.rate_hz = fast: must be a finite number in (0, 100]");
  EXPECT_EQ(errorOf("{rate_hz: [1]}"), "sec.rate_hz = [1]: must be a finite number in (0, 100]");
  EXPECT_EQ(errorOf("{count: 2.9}"), "sec.count = 2.9: must be an integer in [2, 4096]");
  EXPECT_EQ(errorOf("{count: 1e10}"), "sec.count = 1e10: must be an integer in [2, 4096]");
  EXPECT_EQ(errorOf("{inner: {byte: 256}}"),
            "sec.inner.byte = 256: must be an integer in [0, 255]");
  EXPECT_EQ(errorOf("{on: maybe}"), "sec.on = maybe: must be true or false");
  EXPECT_EQ(errorOf("{name: ''}"), "sec.name = : must be a non-empty string");
  EXPECT_EQ(errorOf("{mode: c}"), "sec.mode = c: must be one of a, b");
  EXPECT_EQ(errorOf("{angle_deg: 1e300}"),
            "sec.angle_deg = 1e300: must be a finite number in [-90, 90]");
  EXPECT_EQ(errorOf("{inner: {xyz: [1, 2]}}"),
            "sec.inner.xyz = [1, 2]: must be a list of 3 finite numbers");
  EXPECT_EQ(errorOf("{inner: {xyz: [1, .nan, 2]}}"),
            "sec.inner.xyz[1] = .nan: must be a finite number");
  EXPECT_EQ(errorOf("{inner: 3}"), "sec.inner = 3: must be a map (of byte, xyz)");
}

TEST(ConfigFields, UnknownKeysListTheKnownOnes) {
  EXPECT_EQ(errorOf("{rate: 1}"),
            "sec.rate: unknown key (known: rate_hz, count, on, name, mode, angle_deg, inner)");
  EXPECT_EQ(errorOf("{inner: {bite: 1}}"), "sec.inner.bite: unknown key (known: byte, xyz)");
}

TEST(ConfigFields, ValidateChecksStructsBuiltInCode) {
  const auto fields = sampleFields();
  Sample s;
  EXPECT_FALSE(fields.check(s, "sec"));
  s.rate_hz = std::numeric_limits<double>::infinity();
  EXPECT_EQ(*fields.check(s, "sec"), "sec.rate_hz = inf: must be a finite number in (0, 100]");
  s = Sample{};
  s.inner.xyz[2] = NAN;
  EXPECT_EQ(fields.check(s, "sec")->rfind("sec.inner.xyz[2] = ", 0), 0u) << *fields.check(s, "sec");
  s = Sample{};
  s.mode = static_cast<Mode>(7);
  EXPECT_NE(fields.check(s, "sec")->find("sec.mode"), std::string::npos);
}

TEST(ConfigFields, PrintedYamlReadsBackToTheSameValues) {
  Sample s;
  s.rate_hz = 12.5;
  s.count = 99;
  s.mode = Mode::kB;
  s.inner.xyz = {0.25, -1, 3};
  const std::string text = printYaml(sampleFields().list(), &s, "sec");
  EXPECT_NE(text.find("rate_hz: 12.5  # [Hz] a finite number in (0, 100]"), std::string::npos)
      << text;
  Sample back;
  sampleFields().read(YAML::Load(text)["sec"], "sec", back);
  EXPECT_EQ(back.rate_hz, 12.5);
  EXPECT_EQ(back.count, 99);
  EXPECT_EQ(back.mode, Mode::kB);
  EXPECT_EQ(back.inner.xyz[0], 0.25);
  EXPECT_NEAR(back.angle_rad, s.angle_rad, 1e-12);
  const std::string md = printMarkdown(sampleFields().list(), &s, "sec");
  EXPECT_NE(md.find("| `sec.inner.byte` | `7` |  | an integer in [0, 255] |"), std::string::npos)
      << md;
}

// loadYamlDocument: one bounded document for every loader (yaml-cpp 0.7's LoadAll never
// returned on a stray ',' and YAML::Load read it as an empty file).
std::string parseError(const std::string& text, std::size_t max_nodes = 1000000) {
  try {
    (void)loadYamlDocument(text, max_nodes);
  } catch (const YAML::ParserException& e) {
    return e.what();
  }
  return "";
}

TEST(LoadYamlDocument, OneDocumentReadsAsYamlLoadWould) {
  const std::string text = "a: 1\nb: [2, 3]\nc: {d: x}\n";
  const YAML::Node doc = loadYamlDocument(text);
  ASSERT_TRUE(doc.IsMap());
  EXPECT_EQ(doc["a"].as<int>(), 1);
  EXPECT_EQ(doc["b"][1].as<int>(), 3);
  EXPECT_EQ(doc["c"]["d"].as<std::string>(), "x");
  // A document closed by `---` first or by `...` is still one document.
  EXPECT_TRUE(loadYamlDocument("---\na: 1\n...\n").IsMap());
  EXPECT_TRUE(loadYamlDocument("%YAML 1.2\n---\na: 1\n").IsMap());
}

TEST(LoadYamlDocument, EmptyTextAndCommentsAreANullDocument) {
  EXPECT_TRUE(loadYamlDocument("").IsNull());
  EXPECT_TRUE(loadYamlDocument("# only a comment\n\n").IsNull());
}

TEST(LoadYamlDocument, ASecondDocumentIsRefusedWithItsLine) {
  const std::string e = parseError("a: 1\n---\nb: 2\n");
  EXPECT_NE(e.find("second YAML document"), std::string::npos) << e;
  EXPECT_NE(e.find("line 2"), std::string::npos) << e;
}

TEST(LoadYamlDocument, ATokenTheParserCannotPlaceIsAnErrorNotAHangOrAnEmptyFile) {
  for (const std::string text : {",\n", "\n,\n", "a: 1\n...\n,\n", "a: 1\n...\n, b\n",
                                 // the shape of fuzz_app_config's input: a tag, then a stray ','
                                 "# size: [250]\n!, 500, 200]\n"}) {
    const std::string e = parseError(text);
    EXPECT_NE(e.find("unexpected ','"), std::string::npos) << "text: " << text << " error: " << e;
  }
  EXPECT_NE(parseError("a: 1\n...\n,\n").find("line 3"), std::string::npos);
}

TEST(LoadYamlDocument, TheNodeBoundStopsTheParser) {
  std::string list = "[";
  for (int i = 0; i < 50; ++i) list += "1, ";
  list += "1]";
  // 52 nodes: the sequence and its 51 numbers.
  EXPECT_TRUE(parseError(list, 52).empty());
  EXPECT_NE(parseError(list, 51).find("more than 51 YAML nodes"), std::string::npos);
  const std::string e = parseError(list, 20);
  EXPECT_NE(e.find("more than 20 YAML nodes"), std::string::npos) << e;
}

TEST(LoadYamlDocument, YamlCppSyntaxErrorsPassThrough) {
  EXPECT_NE(parseError("a: [1,\n").find("line"), std::string::npos);
}

}  // namespace
}  // namespace cinepilot::config
