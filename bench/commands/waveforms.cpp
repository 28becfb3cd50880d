// vibfuse-bench waveforms: throughput of the stream publisher fanning fused blocks out to N
// loopback clients (all reading), and of the recorder writing WAV files.
#include <boost/lockfree/spsc_queue.hpp>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <stop_token>
#include <thread>
#include <vector>

#include "command.hpp"
#include "vibfuse/recorder/recorder.hpp"
#include "vibfuse/stream/client.hpp"
#include "vibfuse/stream/stream_publisher.hpp"

namespace {

using Clock = std::chrono::steady_clock;
using vibfuse::outputs::FusedBlock;

int stream_fanout(int clients, int blocks) {
  vibfuse::stream::StreamSettings s;
  s.listen = "127.0.0.1:0";
  s.client_queue_blocks = 1024;
  vibfuse::stream::StreamPublisher pub(s);
  std::vector<FusedBlock> pool(256);
  boost::lockfree::spsc_queue<FusedBlock*> data(256);
  boost::lockfree::spsc_queue<FusedBlock*> free_q(256);
  for (auto& b : pool) {
    for (std::size_t i = 0; i < b.samples.size(); ++i)
      b.samples[i] = 0.001 * static_cast<double>(i);
    b.count = 512;
    free_q.push(&b);
  }
  FusedBlock* last = nullptr;
  std::stop_source stop;
  vibfuse::outputs::PublisherContext ctx;
  ctx.channels = {{0, "bench", 25600.0, {}}};
  ctx.stop = stop.get_token();
  ctx.next = [&]() -> const FusedBlock* {
    if (last != nullptr) free_q.push(last);
    last = nullptr;
    FusedBlock* b = nullptr;
    if (data.pop(b)) last = b;
    return last;
  };
  std::thread server([&] { pub.run(ctx); });
  while (pub.stream_port() == 0) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  std::atomic<int> ready{0};
  std::vector<std::uint64_t> got(static_cast<std::size_t>(clients), 0);
  std::vector<std::uint64_t> dropped(static_cast<std::size_t>(clients), 0);
  std::vector<std::thread> readers;
  for (int c = 0; c < clients; ++c) {
    readers.emplace_back([&, c] {
      vibfuse::stream::StreamClient cl;
      cl.connect("127.0.0.1", pub.stream_port());
      cl.subscribe({});
      ++ready;
      vibfuse::stream::Received r;
      while (got[static_cast<std::size_t>(c)] + dropped[static_cast<std::size_t>(c)] <
                 static_cast<std::uint64_t>(blocks) &&
             cl.read(r, 2.0)) {
        if (r.type != vibfuse::stream::MsgType::kData) continue;
        ++got[static_cast<std::size_t>(c)];
        dropped[static_cast<std::size_t>(c)] += r.data.dropped;
      }
    });
  }
  while (ready.load() < clients) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  const auto t0 = Clock::now();
  for (int k = 0; k < blocks; ++k) {
    FusedBlock* b = nullptr;
    while (!free_q.pop(b)) std::this_thread::yield();
    b->first_index = static_cast<std::int64_t>(k) * 512;
    data.push(b);
  }
  for (auto& t : readers) t.join();
  const double secs = std::chrono::duration<double>(Clock::now() - t0).count();
  stop.request_stop();
  server.join();
  std::uint64_t total_got = 0;
  std::uint64_t total_drop = 0;
  for (int c = 0; c < clients; ++c) {
    total_got += got[static_cast<std::size_t>(c)];
    total_drop += dropped[static_cast<std::size_t>(c)];
  }
  std::printf("stream fan-out: %d clients x %d blocks of 512 samples in %.3f s\n", clients, blocks,
              secs);
  std::printf(
      "  offered %.0f blocks/s (%.2f Msamples/s per client); delivered %llu, dropped %llu\n",
      blocks / secs, blocks * 512.0 / secs / 1e6, static_cast<unsigned long long>(total_got),
      static_cast<unsigned long long>(total_drop));
  return 0;
}

int recorder_write(int blocks) {
  const auto dir = std::filesystem::temp_directory_path() / "vibfuse-bench-recorder";
  std::filesystem::remove_all(dir);
  vibfuse::recorder::RecorderSettings s;
  s.dir = dir.string();
  s.event_pre_s = 1.0;
  vibfuse::recorder::Recorder r(s, {{0, "bench", 25600.0, {}}}, nullptr);
  FusedBlock b;
  b.count = 512;
  for (std::size_t i = 0; i < b.samples.size(); ++i) b.samples[i] = 0.001 * static_cast<double>(i);
  const auto t0 = Clock::now();
  for (int k = 0; k < blocks; ++k) {
    b.first_index = static_cast<std::int64_t>(k) * 512;
    r.consume(b);
    if (k % 64 == 0) r.tick();
  }
  r.close();
  const double secs = std::chrono::duration<double>(Clock::now() - t0).count();
  std::printf("recorder: %d blocks of 512 samples (page cache, %s) in %.3f s = %.2f Msamples/s\n",
              blocks, dir.c_str(), secs, blocks * 512.0 / secs / 1e6);
  std::filesystem::remove_all(dir);
  return 0;
}

const vibfuse::bench::Registrar reg{
    "waveforms", "stream fan-out and recorder write throughput: [clients] [blocks]",
    [](const std::vector<std::string>& args) {
      int clients = 4;
      int blocks = 20000;
      CLI::App app{"stream fan-out and recorder write throughput", "vibfuse-bench waveforms"};
      app.add_option("clients,--clients", clients, "stream clients")->check(CLI::PositiveNumber);
      app.add_option("blocks,--blocks", blocks, "blocks of 512 samples")
          ->check(CLI::PositiveNumber);
      if (const int rc = vibfuse::bench::parse_args(app, args); rc >= 0) return rc;
      stream_fanout(clients, blocks);
      return recorder_write(blocks);
    }};

}  // namespace
