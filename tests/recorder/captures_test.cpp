// The recorder's capture routes as pure functions over a real directory: the listing, a download
// byte for byte, and names that are not in the listing (traversal included) refused.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "vibfuse/recorder/recorder.hpp"

namespace vibfuse::recorder {
namespace {

namespace fs = std::filesystem;

web::Request get(std::string target) {
  web::Request r;
  r.target = std::move(target);
  return r;
}

TEST(Captures, ListAndDownload) {
  const fs::path dir = fs::path(::testing::TempDir()) / "vibfuse-captures-test";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string bytes("RIFF\x24\0\0\0WAVEdata", 16);
  std::ofstream(dir / "mill-20261217T001500Z-512-alarm.wav", std::ios::binary) << bytes;
  std::ofstream(dir / "notes.txt") << "not a capture";
  std::ofstream(fs::path(::testing::TempDir()) / "secret.wav") << "outside";

  const auto list = captures_reply(dir.string(), get("/api/v1/captures"));
  ASSERT_EQ(list.status, 200U);
  const auto j = nlohmann::json::parse(list.body);
  ASSERT_EQ(j["captures"].size(), 1U);
  EXPECT_EQ(j["captures"][0]["name"], "mill-20261217T001500Z-512-alarm.wav");
  EXPECT_EQ(j["captures"][0]["bytes"], bytes.size());
  EXPECT_EQ(j["captures"][0]["url"], "/api/v1/captures/mill-20261217T001500Z-512-alarm.wav");

  const auto wav =
      captures_reply(dir.string(), get("/api/v1/captures/mill-20261217T001500Z-512-alarm.wav"));
  ASSERT_EQ(wav.status, 200U);
  EXPECT_EQ(wav.content_type, "audio/wav");
  EXPECT_EQ(wav.body, bytes);
  ASSERT_EQ(wav.headers.size(), 1U);
  EXPECT_EQ(wav.headers[0].first, "Content-Disposition");

  for (const char* bad : {"/api/v1/captures/notes.txt", "/api/v1/captures/..%2fsecret.wav",
                          "/api/v1/captures/../secret.wav", "/api/v1/captures/nope.wav"}) {
    const auto r = captures_reply(dir.string(), get(bad));
    EXPECT_EQ(r.status, 404U) << bad;
    EXPECT_TRUE(nlohmann::json::accept(r.body)) << r.body;
  }
  web::Request post = get("/api/v1/captures");
  post.method = "POST";
  EXPECT_EQ(captures_reply(dir.string(), post).status, 405U);
  // No directory yet (nothing captured): an empty list, not an error.
  EXPECT_EQ(nlohmann::json::parse(
                captures_reply((dir / "none").string(), get("/api/v1/captures")).body)["captures"]
                .size(),
            0U);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace vibfuse::recorder
