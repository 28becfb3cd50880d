// Daemon configuration: good files load; every kind of bad file is rejected with the line,
// column and key path of the offending text. Expected positions are computed from the test's own
// YAML text (where the offending token is), not taken from the implementation.
// Over 400 lines: one test per kind of bad file; they share the position helpers.
#include <gtest/gtest.h>

#include <filesystem>

#include "fake_source.hpp"
#include "vibfuse/daemon/config.hpp"
#include "vibfuse/fusion/channel.hpp"

namespace vibfuse::daemon {
namespace {

using testing::fake_registries;

const std::string kGood = R"(sources:
  - name: s1
    type: fake
    settings:
      streams: [hi, lo]
streams:
  - name: hi
    unit: g
    rate_hz: 25600
  - name: lo
    rate_hz: 200
channels:
  - name: c1
    high: hi
    low: lo
    ratio: 128
    labels: {machine: m1, point: de, axis: x}
outputs:
  metrics: {window_s: 1.0}
http: {listen: "127.0.0.1:9787"}
)";

struct Pos {
  int line = 0;
  int column = 0;
};

/// 1-based line and column of the first occurrence of `needle` in `text`.
Pos where(const std::string& text, const std::string& needle) {
  const auto at = text.find(needle);
  EXPECT_NE(at, std::string::npos) << needle;
  Pos p;
  p.line =
      1 + static_cast<int>(std::count(text.begin(), text.begin() + static_cast<long>(at), '\n'));
  const auto bol = text.rfind('\n', at);
  p.column = static_cast<int>(at - (bol == std::string::npos ? 0 : bol + 1)) + 1;
  return p;
}

std::string replace(std::string s, const std::string& from, const std::string& to) {
  const auto at = s.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) s.replace(at, from.size(), to);
  return s;
}

struct Result {
  std::optional<DaemonConfig> cfg;
  config::Diagnostics diag{"test.yaml"};
};

Result load(const std::string& text) {
  Result r;
  const YAML::Node root = config::load_string(text, r.diag);
  r.cfg = load_config(root, r.diag, fake_registries());
  return r;
}

const config::Diagnostic* find(const Result& r, const std::string& key) {
  for (const auto& d : r.diag.items()) {
    if (d.key_path == key) return &d;
  }
  return nullptr;
}

std::string all(const Result& r) {
  return r.diag.to_string();
}

TEST(DaemonConfig, GoodFileLoads) {
  const auto r = load(kGood);
  ASSERT_TRUE(r.cfg) << all(r);
  EXPECT_TRUE(r.diag.ok());
  const auto& c = *r.cfg;
  ASSERT_EQ(c.channels.size(), 1U);
  EXPECT_EQ(c.channels[0].ratio, 128);
  const std::map<std::string, std::string> labels{
      {"machine", "m1"}, {"point", "de"}, {"axis", "x"}};
  EXPECT_EQ(c.channels[0].label_map, labels);
  EXPECT_EQ(c.sources[0].streams, (std::vector<std::string>{"hi", "lo"}));
  EXPECT_EQ(summary(c),
            "1 source, 2 streams, 1 channel, 0 publishers, metrics on "
            "http://127.0.0.1:9787/metrics");
  const auto p = channel_params(c.channels[0], c.find_stream("hi")->rate_hz);
  EXPECT_EQ(p.ratio, 128);
  EXPECT_DOUBLE_EQ(p.fs2_hz, 25600.0);
  EXPECT_EQ(p.drift.method, fusion::DriftMethod::local_poly);
  EXPECT_DOUBLE_EQ(unit_to_si(c.find_stream("hi")->unit), 9.80665);
  EXPECT_DOUBLE_EQ(unit_to_si(c.find_stream("lo")->unit), 1.0);
  EXPECT_EQ(c.http.listen, "127.0.0.1:9787");
}

TEST(DaemonConfig, DefaultMetricsPortIsTheDocumentedOne) {
  const auto r = load(replace(kGood, "http: {listen: \"127.0.0.1:9787\"}\n", ""));
  ASSERT_TRUE(r.cfg) << all(r);
  EXPECT_EQ(r.cfg->http.listen, "127.0.0.1:9787");
}

TEST(DaemonConfig, WrongTypeNamesLineColumnAndKey) {
  const std::string text = replace(kGood, "rate_hz: 25600", "rate_hz: fast");
  const auto r = load(text);
  EXPECT_FALSE(r.cfg);
  const auto* d = find(r, "streams[0].rate_hz");
  ASSERT_NE(d, nullptr) << all(r);
  const Pos p = where(text, "fast");
  EXPECT_EQ(d->mark.line, p.line);
  EXPECT_EQ(d->mark.column, p.column);
  EXPECT_NE(d->message.find("number"), std::string::npos) << d->message;
  // The compiler-style rendering editors jump to.
  EXPECT_NE(all(r).find("test.yaml:" + std::to_string(p.line) + ":" + std::to_string(p.column) +
                        ": streams[0].rate_hz: "),
            std::string::npos)
      << all(r);
}

TEST(DaemonConfig, UnknownKeyIsAnErrorWithASuggestion) {
  const std::string text = replace(kGood, "    ratio: 128\n", "    ratoi: 128\n");
  const auto r = load(text);
  EXPECT_FALSE(r.cfg);
  const auto* d = find(r, "channels[0].ratoi");
  ASSERT_NE(d, nullptr) << all(r);
  EXPECT_EQ(d->mark.line, where(text, "ratoi").line);
  EXPECT_EQ(d->mark.column, where(text, "ratoi").column);
  EXPECT_NE(d->message.find("did you mean 'ratio'"), std::string::npos) << d->message;
  EXPECT_NE(find(r, "channels[0].ratio"), nullptr) << "missing required ratio: " << all(r);
}

TEST(DaemonConfig, MissingChannelsIsReported) {
  const auto cut = kGood.find("channels:");
  const auto end = kGood.find("outputs:");
  const std::string text = kGood.substr(0, cut) + kGood.substr(end);
  const auto r = load(text);
  EXPECT_FALSE(r.cfg);
  const auto* d = find(r, "channels");
  ASSERT_NE(d, nullptr) << all(r);
  EXPECT_NE(d->message.find("required"), std::string::npos);
}

TEST(DaemonConfig, EmptyChannelListIsReported) {
  const auto cut = kGood.find("channels:");
  const auto end = kGood.find("outputs:");
  const std::string text = kGood.substr(0, cut) + "channels: []\n" + kGood.substr(end);
  const auto r = load(text);
  EXPECT_FALSE(r.cfg);
  const auto* d = find(r, "channels");
  ASSERT_NE(d, nullptr) << all(r);
  EXPECT_EQ(d->mark.line, where(text, "[]").line);
}

// Bad files of one shape: one edit of kGood, one error at a key, at the position of the edited
// text, with a message that names the problem.
struct BadEdit {
  const char* name;
  const char* from;  // text in kGood
  const char* to;    // replaced by
  const char* key;   // key path of the error
  const char* at;    // the error's line (and column, if check_column) is where this text is
  bool check_column;
  const char* message;  // part of the error message
};

class BadConfigEdit : public ::testing::TestWithParam<BadEdit> {};

TEST_P(BadConfigEdit, IsReportedAtItsKeyAndPosition) {
  const BadEdit& c = GetParam();
  const std::string text = replace(kGood, c.from, c.to);
  const auto r = load(text);
  EXPECT_FALSE(r.cfg);
  const auto* d = find(r, c.key);
  ASSERT_NE(d, nullptr) << all(r);
  const Pos p = where(text, c.at);
  EXPECT_EQ(d->mark.line, p.line) << all(r);
  if (c.check_column) {
    EXPECT_EQ(d->mark.column, p.column) << all(r);
  }
  EXPECT_NE(d->message.find(c.message), std::string::npos) << d->message;
}

INSTANTIATE_TEST_SUITE_P(
    DaemonConfig, BadConfigEdit,
    ::testing::Values(
        // 25600 / 300 = 85.33: not an integer, whatever `ratio` says.
        BadEdit{"NonIntegerRateRatio", "rate_hz: 200", "rate_hz: 300", "channels[0].ratio",
                "ratio: 128", false, "not an integer"},
        BadEdit{"RatioMustMatchTheRates", "ratio: 128", "ratio: 100", "channels[0].ratio",
                "ratio: 100", false, "= 128"},
        BadEdit{"FractionalRatioLiteral", "ratio: 128", "ratio: 128.5", "channels[0].ratio",
                "128.5", true, "integer"},
        BadEdit{"ChannelMustReferenceDeclaredStreams", "high: hi", "high: nope", "channels[0].high",
                "nope", false, "'nope'"},
        BadEdit{"DuplicateNameAtTheSecond", "  - name: lo\n", "  - name: hi\n", "streams[1].name",
                "  - name: hi\n    rate_hz", false, "duplicate"},
        BadEdit{"UnknownSourceTypeListsKnownTypes", "type: fake", "type: fak", "sources[0].type",
                "fak\n", false, "known: fake"},
        BadEdit{"PluginSettingsValidatedByThePlugin", "      streams: [hi, lo]",
                "      stream: [hi, lo]", "sources[0].settings.stream", "stream: [hi", true,
                "unknown"},
        // Label names the daemon and the monitoring publisher set themselves (docs/metrics.md).
        BadEdit{"ReservedStaticLabelBand", "machine: m1", "band: m1", "channels[0].labels.band",
                "band: m1", true, "set by the daemon"},
        BadEdit{"ReservedStaticLabelIndicator", "machine: m1", "indicator: m1",
                "channels[0].labels.indicator", "indicator: m1", true, "set by the daemon"}),
    [](const ::testing::TestParamInfo<BadEdit>& i) { return std::string(i.param.name); });

/// kGood with `fusion: <settings>` on its channel.
std::string with_fusion(const std::string& settings) {
  return replace(kGood, "    labels: {machine: m1, point: de, axis: x}",
                 "    labels: {machine: m1, point: de, axis: x}\n    fusion: " + settings);
}

TEST(DaemonConfig, JointFusionSettingsMapOntoTheChannel) {
  const std::string text =
      with_fusion("{method: joint, lag_s: 0.02, drift: {quartz_corner_hz: 50}}");
  const auto r = load(text);
  ASSERT_TRUE(r.cfg) << all(r);
  const auto p = channel_params(r.cfg->channels[0], 25600.0);
  EXPECT_EQ(p.method, fusion::FusionMethod::joint);
  EXPECT_DOUBLE_EQ(p.lag_s, 0.02);
  EXPECT_EQ(p.drift.observation, fusion::DriftObservation::automatic);
  EXPECT_EQ(fusion::Channel(p).lag_samples(), 512);
  const auto two = load(replace(text, "method: joint, lag_s: 0.02", "method: two_stage"));
  ASSERT_TRUE(two.cfg) << all(two);
  EXPECT_EQ(channel_params(two.cfg->channels[0], 25600.0).method, fusion::FusionMethod::two_stage);
}

TEST(DaemonConfig, BadLagIsReportedAtTheChannelsFusionKey) {
  // 1e-5 s at 25.6 kHz is 0.256 samples: not a whole number; a lag needs the joint method.
  for (const std::string& fusion :
       {std::string("{lag_s: 0.00001}"), std::string("{method: two_stage, lag_s: 0.01}")}) {
    const std::string text = replace(kGood, "    labels: {machine: m1, point: de, axis: x}",
                                     "    labels: {machine: m1, point: de, axis: x}\n"
                                     "    fusion: " +
                                         fusion);
    const auto r = load(text);
    EXPECT_FALSE(r.cfg) << fusion;
    const auto* d = find(r, "channels[0].fusion");
    ASSERT_NE(d, nullptr) << all(r);
    EXPECT_NE(d->message.find("lag_s"), std::string::npos) << d->message;
    EXPECT_EQ(d->mark.line, where(text, "fusion: ").line);
  }
  // Out of the schema's range and an unknown method: the key itself.
  const auto r = load(replace(kGood, "    labels: {machine: m1, point: de, axis: x}",
                              "    labels: {machine: m1, point: de, axis: x}\n"
                              "    fusion: {lag_s: 2, method: kalman}"));
  EXPECT_FALSE(r.cfg);
  EXPECT_NE(find(r, "channels[0].fusion.lag_s"), nullptr) << all(r);
  EXPECT_NE(find(r, "channels[0].fusion.method"), nullptr) << all(r);
}

TEST(DaemonConfig, NoiseAutoMapsOntoTheChannelAndBadValuesAreReportedAtTheirKey) {
  const std::string text = with_fusion("{noise: auto, noise_window_s: 30}");
  const auto r = load(text);
  ASSERT_TRUE(r.cfg) << all(r);
  const auto p = channel_params(r.cfg->channels[0], 25600.0);
  EXPECT_EQ(p.noise, fusion::NoiseSource::automatic);
  EXPECT_EQ(channel_params(load(kGood).cfg->channels[0], 25600.0).noise,
            fusion::NoiseSource::configured);
  // An unknown value: the key itself, with its position.
  const std::string bad = replace(text, "noise: auto", "noise: guess");
  const auto rb = load(bad);
  EXPECT_FALSE(rb.cfg);
  const auto* d = find(rb, "channels[0].fusion.noise");
  ASSERT_NE(d, nullptr) << all(rb);
  EXPECT_EQ(d->mark.line, where(bad, "guess").line);
  // auto without a window to estimate over: the fusion core names the keys.
  const auto rw = load(replace(text, "noise_window_s: 30", "noise_window_s: 0"));
  EXPECT_FALSE(rw.cfg);
  const auto* dw = find(rw, "channels[0].fusion");
  ASSERT_NE(dw, nullptr) << all(rw);
  EXPECT_NE(dw->message.find("noise_window_s"), std::string::npos) << dw->message;
}

TEST(DaemonConfig, EachStreamNeedsExactlyOneSource) {
  // Two sources feed `hi`.
  std::string twice = replace(kGood, "streams:\n  - name: hi",
                              "  - name: s2\n    type: fake\n    settings:\n      streams: [hi]\n"
                              "streams:\n  - name: hi");
  auto r = load(twice);
  EXPECT_FALSE(r.cfg);
  const auto* d = find(r, "sources[1].settings");
  ASSERT_NE(d, nullptr) << all(r);
  EXPECT_NE(d->message.find("already fed by source 's1'"), std::string::npos) << d->message;
  EXPECT_EQ(d->mark.line, where(twice, "streams: [hi]\n").line);

  // No source feeds `lo`.
  const std::string none = replace(kGood, "streams: [hi, lo]", "streams: [hi]");
  r = load(none);
  EXPECT_FALSE(r.cfg);
  d = find(r, "streams[1].name");
  ASSERT_NE(d, nullptr) << all(r);
  EXPECT_EQ(d->mark.line, where(none, "name: lo").line);

  // A source produces a stream nobody declared.
  const std::string undeclared = replace(kGood, "streams: [hi, lo]", "streams: [hi, lo, extra]");
  r = load(undeclared);
  EXPECT_FALSE(r.cfg);
  d = find(r, "sources[0].settings");
  ASSERT_NE(d, nullptr) << all(r);
  EXPECT_NE(d->message.find("'extra'"), std::string::npos);
}

TEST(DaemonConfig, BadLabelAndBadListenAreReported) {
  std::string text = replace(kGood, "machine: m1", "9machine: m1");
  text = replace(text, "127.0.0.1:9787", "localhost");
  const auto r = load(text);
  EXPECT_FALSE(r.cfg);
  ASSERT_NE(find(r, "channels[0].labels.9machine"), nullptr) << all(r);
  ASSERT_NE(find(r, "http.listen"), nullptr) << all(r);
}

TEST(DaemonConfig, EveryErrorIsCollectedInOnePass) {
  std::string text = replace(kGood, "rate_hz: 25600", "rate_hz: fast");
  text = replace(text, "  metrics: {window_s", "  metrics: {colour: red, window_s");
  text = replace(text, "low: lo", "low: nope");
  text = replace(text, "unit: g", "unit: furlong");
  const auto r = load(text);
  EXPECT_FALSE(r.cfg);
  for (const char* key :
       {"streams[0].rate_hz", "outputs.metrics.colour", "channels[0].low", "streams[0].unit"}) {
    const auto* d = find(r, key);
    EXPECT_NE(d, nullptr) << key << " missing in:\n" << all(r);
    if (d) {
      EXPECT_GT(d->mark.line, 0) << key;
    }
  }
}

TEST(DaemonConfig, SyntaxErrorIsADiagnostic) {
  const auto r = load("sources: [\n");
  EXPECT_FALSE(r.cfg);
  ASSERT_FALSE(r.diag.ok());
  EXPECT_NE(r.diag.items()[0].message.find("YAML"), std::string::npos);
}

TEST(DaemonConfig, SameFilterDetectsSettingChanges) {
  const auto a = load(kGood);
  const auto b =
      load(replace(kGood, "ratio: 128", "ratio: 128\n    fusion: {drift: {order_q: 3}}"));
  ASSERT_TRUE(a.cfg && b.cfg) << all(a) << all(b);
  const auto& ca = *a.cfg;
  const auto& cb = *b.cfg;
  EXPECT_TRUE(same_filter(ca.channels[0], *ca.find_stream("hi"), *ca.find_stream("lo"),
                          ca.channels[0], *ca.find_stream("hi"), *ca.find_stream("lo")));
  EXPECT_FALSE(same_filter(ca.channels[0], *ca.find_stream("hi"), *ca.find_stream("lo"),
                           cb.channels[0], *cb.find_stream("hi"), *cb.find_stream("lo")));
}

// A repeated key would otherwise vanish silently (yaml-cpp keeps one of the two): a second
// top-level `channels:`, or a label given twice in a flow map. Each is an error at the second
// occurrence that also names the first.
TEST(DaemonConfig, DuplicateKeysAreErrorsNamingBothPositions) {
  struct Case {
    std::string text;
    std::string key_path;
    std::string first;   ///< text at the first occurrence
    std::string second;  ///< text at the second occurrence
  };
  const std::vector<Case> cases{
      {kGood + "channels:\n  - {name: c2, high: hi, low: lo, ratio: 128}\n", "channels",
       "channels:", "channels:\n  - {name: c2"},
      {replace(kGood, "labels: {machine: m1, point: de, axis: x}",
               "labels: {machine: m1, point: de, axis: x, machine: m2}"),
       "channels[0].labels.machine", "machine: m1", "machine: m2"},
  };
  for (const auto& c : cases) {
    const auto r = load(c.text);
    EXPECT_FALSE(r.cfg) << c.key_path;
    const auto* d = find(r, c.key_path);
    ASSERT_NE(d, nullptr) << all(r);
    const auto first = where(c.text, c.first);
    const auto second = where(c.text, c.second);
    EXPECT_EQ(d->mark.line, second.line) << c.key_path;
    EXPECT_EQ(d->mark.column, second.column) << c.key_path;
    const std::string first_at =
        "first at test.yaml:" + std::to_string(first.line) + ":" + std::to_string(first.column);
    EXPECT_NE(d->message.find(first_at), std::string::npos) << d->message;
  }
}

// Every shipped example must validate against the plugins compiled into vibfused.
TEST(DaemonConfig, ShippedExamplesValidate) {
  PluginRegistries reg;
  register_builtin_plugins(reg);
  if (reg.sources.find("simulated") == nullptr) {
    GTEST_SKIP() << "the simulated source plugin is not part of this build";
  }
  const std::filesystem::path dir = std::filesystem::path(VIBFUSE_SOURCE_DIR) / "config/examples";
  int n = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    if (e.path().extension() != ".yaml") continue;
    ++n;
    config::Diagnostics diag(e.path().string());
    const auto cfg = load_config_file(e.path().string(), diag, reg);
    EXPECT_TRUE(cfg) << diag.to_string();
  }
  EXPECT_GE(n, 4) << "simulated, paper-sec4, paper-sec5, mine";
}

}  // namespace
}  // namespace vibfuse::daemon
