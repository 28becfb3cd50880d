// <utility> first: Boost 1.74 Asio uses std::exchange without including it (GCC 12, C++20).
#include <utility>

#include "vibfuse/alarms/webhook.hpp"

// GCC's flow-based -Wnull-dereference fires inside Asio's scheduler once inlined here; the
// warning is about Boost's code, not ours, so it is silenced for those headers only.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wnull-dereference"
#include <boost/asio/connect.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#pragma GCC diagnostic pop

#include <cmath>
#include <cstdio>
#include <ctime>
#include <nlohmann/json.hpp>
#include <stdexcept>

namespace vibfuse::alarms {

namespace beast = boost::beast;
namespace http = boost::beast::http;
namespace asio = boost::asio;
using tcp = asio::ip::tcp;

std::string rfc3339(std::chrono::system_clock::time_point t) {
  const auto ms =
      std::chrono::duration_cast<std::chrono::milliseconds>(t.time_since_epoch()).count();
  const std::time_t secs = static_cast<std::time_t>(ms / 1000);
  std::tm tm{};
  gmtime_r(&secs, &tm);
  char buf[64];
  std::snprintf(buf, sizeof buf, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", tm.tm_year + 1900,
                tm.tm_mon + 1, tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec,
                static_cast<int>(ms % 1000));
  return buf;
}

namespace {

// One POST exchange with a single deadline; runs its own io_context so attempts share nothing.
class Exchange {
 public:
  Exchange(const std::string& host, const std::string& port, const std::string& target,
           const std::string& body, double timeout_s)
      : resolver_(ioc_), stream_(ioc_), host_(host), port_(port) {
    req_.method(http::verb::post);
    req_.target(target);
    req_.version(11);
    req_.set(http::field::host, host);
    req_.set(http::field::user_agent, "vibfuse");
    req_.set(http::field::content_type, "application/json");
    req_.set(http::field::connection, "close");
    req_.body() = body;
    req_.prepare_payload();
    timeout_ = std::chrono::milliseconds(static_cast<long>(std::llround(timeout_s * 1000)));
  }

  HttpResult run() {
    stream_.expires_after(timeout_);
    resolver_.async_resolve(
        host_, port_, [this](beast::error_code ec, tcp::resolver::results_type r) {
          if (ec) return fail(ec, "resolve");
          stream_.async_connect(r, [this](beast::error_code ec2, const tcp::endpoint&) {
            if (ec2) return fail(ec2, "connect");
            http::async_write(stream_, req_, [this](beast::error_code ec3, std::size_t) {
              if (ec3) return fail(ec3, "write");
              http::async_read(stream_, buffer_, res_, [this](beast::error_code ec4, std::size_t) {
                if (ec4) return fail(ec4, "read");
                result_.status = static_cast<int>(res_.result_int());
                beast::error_code ignored;
                stream_.socket().shutdown(tcp::socket::shutdown_both, ignored);
              });
            });
          });
        });
    // The resolver is not covered by the stream's expiry: bound the whole run as well.
    ioc_.run_for(timeout_ + std::chrono::milliseconds(100));
    if (result_.status == 0 && result_.error.empty()) result_.error = "timeout";
    return result_;
  }

 private:
  void fail(const beast::error_code& ec, const char* what) {
    result_.error = std::string(what) + ": " + ec.message();
  }

  asio::io_context ioc_;
  tcp::resolver resolver_;
  beast::tcp_stream stream_;
  std::string host_, port_;
  http::request<http::string_body> req_;
  http::response<http::string_body> res_;
  beast::flat_buffer buffer_;
  std::chrono::milliseconds timeout_{1000};
  HttpResult result_;
};

}  // namespace

std::string alertmanager_json(const std::vector<AlertEvent>& alerts) {
  auto out = nlohmann::json::array();
  for (const auto& a : alerts) {
    nlohmann::json alert = {
        {"labels", a.labels}, {"annotations", a.annotations}, {"startsAt", rfc3339(a.starts_at)}};
    if (a.ends_at) alert["endsAt"] = rfc3339(*a.ends_at);
    out.push_back(std::move(alert));
  }
  // Labels come from config and may hold any bytes: invalid UTF-8 is replaced, never thrown on.
  return out.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

HttpResult http_post_json(const std::string& host, const std::string& port,
                          const std::string& target, const std::string& body, double timeout_s) {
  try {
    Exchange ex(host, port, target, body, timeout_s);
    return ex.run();
  } catch (const std::exception& e) {
    return HttpResult{0, e.what()};
  }
}

WebhookSender::WebhookSender(const WebhookSettings& settings)
    : cfg_(settings), queue_(static_cast<std::size_t>(std::max(1, settings.queue_capacity))) {
  const std::string prefix = "http://";
  if (cfg_.url.rfind(prefix, 0) != 0) throw std::invalid_argument("webhook url must be http://");
  const std::string rest = cfg_.url.substr(prefix.size());
  const auto slash = rest.find('/');
  const std::string hostport = rest.substr(0, slash);
  target_ = slash == std::string::npos ? "/" : rest.substr(slash);
  const auto colon = hostport.rfind(':');
  if (colon == std::string::npos) {
    host_ = hostport;
    port_ = "80";
  } else {
    host_ = hostport.substr(0, colon);
    port_ = hostport.substr(colon + 1);
  }
  if (host_.empty() || port_.empty() ||
      port_.find_first_not_of("0123456789") != std::string::npos) {
    throw std::invalid_argument("webhook url '" + cfg_.url + "': expected http://host[:port]/path");
  }
}

WebhookSender::~WebhookSender() {
  stop();
  AlertEvent* e = nullptr;
  while (queue_.pop(e)) delete e;
}

void WebhookSender::start() {
  if (thread_.joinable()) return;
  thread_ = std::jthread([this](const std::stop_token& st) { run(st); });
}

void WebhookSender::stop() {
  if (!thread_.joinable()) return;
  thread_.request_stop();
  thread_.join();
}

bool WebhookSender::enqueue(AlertEvent event) {
  auto* e = new AlertEvent(std::move(event));
  if (!queue_.push(e)) {
    delete e;
    counters_.dropped.fetch_add(1, std::memory_order_relaxed);
    return false;
  }
  counters_.queued.fetch_add(1, std::memory_order_relaxed);
  return true;
}

void WebhookSender::run(const std::stop_token& stop) {
  using namespace std::chrono;
  // Sleeps in short slices so stop() is honoured within ~20 ms even during a long backoff.
  auto sleep_for = [&](duration<double> d) {
    const auto until = steady_clock::now() + duration_cast<steady_clock::duration>(d);
    while (!stop.stop_requested() && steady_clock::now() < until) {
      std::this_thread::sleep_for(
          std::min<steady_clock::duration>(milliseconds(20), until - steady_clock::now()));
    }
  };
  std::vector<AlertEvent> batch;
  constexpr std::size_t kMaxBatch = 64;
  while (!stop.stop_requested()) {
    batch.clear();
    AlertEvent* e = nullptr;
    while (batch.size() < kMaxBatch && queue_.pop(e)) {
      batch.push_back(std::move(*e));
      delete e;
    }
    if (batch.empty()) {
      sleep_for(milliseconds(20));
      continue;
    }
    const std::string body = alertmanager_json(batch);
    double backoff = cfg_.backoff_s;
    bool delivered = false;
    for (int attempt = 1; attempt <= cfg_.max_attempts && !stop.stop_requested(); ++attempt) {
      counters_.attempts.fetch_add(1, std::memory_order_relaxed);
      const auto r = http_post_json(host_, port_, target_, body, cfg_.timeout_s);
      if (r.status >= 200 && r.status < 300) {
        delivered = true;
        break;
      }
      counters_.failed_attempts.fetch_add(1, std::memory_order_relaxed);
      if (attempt < cfg_.max_attempts) {
        sleep_for(duration<double>(backoff));
        backoff = std::min(cfg_.backoff_max_s, backoff * 2);
      }
    }
    (delivered ? counters_.sent : counters_.given_up)
        .fetch_add(batch.size(), std::memory_order_relaxed);
  }
}

}  // namespace vibfuse::alarms
