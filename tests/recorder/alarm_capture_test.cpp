// Alarm -> event capture, end to end: the monitoring publisher and the recorder publisher run on
// their own threads, each fed its own copy of the same fused stream (as the daemon fans blocks
// out), and share an outputs::EventBus. A vibration that rises above the alert level must leave
// one capture file holding exactly the signal from event_pre_s before the alarm's window end to
// event_post_s after it; the samples are read back with sox and compared one by one.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <prometheus/registry.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <numbers>
#include <regex>
#include <thread>

#include "vibfuse/alarms/publisher.hpp"
#include "vibfuse/config/diagnostics.hpp"
#include "vibfuse/recorder/recorder.hpp"
#include "wav_read.hpp"

namespace vibfuse {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

constexpr double kFs = 5120;               // Hz; 1 s window = 5120 samples, hop 2560 = 5 blocks
constexpr std::int64_t kQuietEnd = 10240;  // the vibration steps up at 2 s
constexpr std::int64_t kTotal = 20480;     // 4 s
constexpr double kToneHz = 20;

// 20 Hz tone, 0.2 m/s^2 then 0.9 m/s^2: velocity RMS A / (2 pi 20) / sqrt2 = 1.13 mm/s (running,
// below alert 2.0) then 5.06 mm/s. Quantised to 2^-12 so float32 and sox carry it exactly.
double signal(std::int64_t i) {
  const double amp = i < kQuietEnd ? 0.2 : 0.9;
  const double v = amp * std::sin(2 * std::numbers::pi * kToneHz * static_cast<double>(i) / kFs);
  return std::round(v * 4096.0) / 4096.0;
}

/// Feeds the stream block by block; `gate` (when set) holds each block back until the other feed
/// has handed out the next one, so this consumer never runs far ahead of it.
class Feed {
 public:
  explicit Feed(const std::atomic<std::int64_t>* gate = nullptr) : gate_(gate) {}
  const outputs::FusedBlock* next() {
    if (idx_ >= kTotal) return nullptr;
    if (gate_ != nullptr && gate_->load() < std::min(kTotal, idx_ + 2 * 512)) return nullptr;
    blk_.channel = 0;
    blk_.count = acquisition::kBlockCapacity;
    blk_.first_index = idx_;
    blk_.mono_time_ns = static_cast<std::int64_t>(static_cast<double>(idx_) / kFs * 1e9);
    for (std::uint32_t i = 0; i < blk_.count; ++i) blk_.samples[i] = signal(idx_ + i);
    idx_ += blk_.count;
    handed_.store(idx_);
    return &blk_;
  }
  [[nodiscard]] const std::atomic<std::int64_t>& handed() const { return handed_; }

 private:
  const std::atomic<std::int64_t>* gate_;
  outputs::FusedBlock blk_;
  std::int64_t idx_ = 0;
  std::atomic<std::int64_t> handed_{0};
};

std::unique_ptr<outputs::Publisher> make(const outputs::PublisherDescriptor& d,
                                         const std::string& yaml) {
  config::Diagnostics diag;
  const auto node = config::load_string(yaml, diag);
  auto p = d.create(config::RawNode{node, "settings"}, config::Context{diag, "settings"});
  EXPECT_NE(p, nullptr) << diag.to_string();
  return p;
}

TEST(AlarmCapture, AlarmRiseWritesPreAndPostTriggerSamples) {
  const fs::path dir =
      fs::temp_directory_path() / ("vibfuse-alarm-capture-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  auto monitoring = make(alarms::monitoring_publisher_descriptor(),
                         "alarms:\n  rules:\n    - {indicator: velocity_rms_mm_s, alert: 2.0, "
                         "danger: 4.5, on_delay_s: 0}\n");
  auto rec = make(recorder::recorder_publisher_descriptor(),
                  "dir: '" + dir.string() +
                      "'\ncontinuous: false\nevent_pre_s: 1\nevent_post_s: 0.5\n"
                      "event_max_delay_s: 2\n");
  ASSERT_TRUE(monitoring && rec);

  outputs::EventBus bus;
  prometheus::Registry registry;
  const std::vector<outputs::ChannelInfo> channels{{0, "pump1", kFs, {}}};
  Feed mfeed;
  Feed rfeed(&mfeed.handed());
  std::stop_source stop;
  auto context = [&](Feed& f) {
    outputs::PublisherContext c;
    c.channels = channels;
    c.next = [&f] { return f.next(); };
    c.stop = stop.get_token();
    c.registry = &registry;
    c.events = &bus;
    return c;
  };
  auto mctx = context(mfeed);
  auto rctx = context(rfeed);
  std::thread mt([&] { monitoring->run(mctx); });
  std::thread rt([&] { rec->run(rctx); });
  // Bounded wait until the recorder has had the whole stream (the capture ends at 15360).
  const auto until = std::chrono::steady_clock::now() + 30s;
  while (rfeed.handed().load() < kTotal && std::chrono::steady_clock::now() < until) {
    std::this_thread::sleep_for(5ms);
  }
  std::this_thread::sleep_for(50ms);
  stop.request_stop();
  mt.join();
  rt.join();

  // The alarm: the window ending at 12800 is half quiet, half loud; its Hann-weighted velocity
  // RMS is sqrt((1.13^2 + 5.06^2) / 2) = 3.7 mm/s >= 2.0 (alert); the window ending at 10240 is
  // all quiet. With no on-delay the alert rises at sample 12800, danger at 15360 (all loud).
  const std::int64_t trigger = 12800;
  std::vector<std::int64_t> captured;
  fs::path file;
  const std::regex re("pump1-.*-([0-9]+)-alarm\\.wav");
  for (const auto& e : fs::directory_iterator(dir / "events")) {
    std::smatch m;
    const auto name = e.path().filename().string();
    if (e.path().extension() == ".json") continue;  // each capture's sidecar
    ASSERT_TRUE(std::regex_match(name, m, re)) << name;
    captured.push_back(std::stoll(m[1]));
    if (captured.back() == trigger) file = e.path();
  }
  // The danger rise at 15360 comes as the first capture ends: absorbed, or a capture of its own.
  EXPECT_THAT(captured, testing::IsSubsetOf({trigger, std::int64_t{15360}}));
  ASSERT_FALSE(file.empty()) << "no capture at the alert rise";
  const auto x = recorder::test::sox_read(file);
  const std::int64_t pre = 5120, post = 2560;
  ASSERT_EQ(static_cast<std::int64_t>(x.size()), pre + post);
  for (std::size_t i = 0; i < x.size(); ++i) {
    const std::int64_t idx = trigger - pre + static_cast<std::int64_t>(i);
    ASSERT_EQ(x[i], static_cast<float>(signal(idx))) << "sample index " << idx;
  }
  fs::remove_all(dir);
}

}  // namespace
}  // namespace vibfuse
