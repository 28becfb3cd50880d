#include "vibfuse/web/server.hpp"

#include <pthread.h>
#include <spdlog/spdlog.h>
#include <sys/socket.h>

#include <boost/asio/post.hpp>
#include <chrono>
#include <fstream>
#include <stdexcept>

#include "core.hpp"

namespace vibfuse::web {

namespace {
/// Trend history: one point per period, an hour of them.
constexpr auto kTrendPeriod = std::chrono::seconds(5);
constexpr std::size_t kTrendPoints = 720;

double unix_now_s() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}
}  // namespace

ServerMetrics::ServerMetrics(prometheus::Registry& r) {
  requests = &prometheus::BuildCounter()
                  .Name("vibfuse_http_requests_total")
                  .Help("HTTP requests answered by the server itself, by status code")
                  .Register(r);
  rejects = &prometheus::BuildCounter()
                 .Name("vibfuse_http_rejected_total")
                 .Help(
                     "HTTP requests and connections refused or cut off, by reason (limits, "
                     "timeouts, authentication, bad input)")
                 .Register(r);
  auto& conn = prometheus::BuildCounter()
                   .Name("vibfuse_http_connections_total")
                   .Help("HTTP connections by outcome (accepted, or refused at max_connections)")
                   .Register(r);
  accepted = &conn.Add({{"outcome", "accepted"}});
  refused = &conn.Add({{"outcome", "refused"}});
  auto& hand =
      prometheus::BuildCounter()
          .Name("vibfuse_http_handoffs_total")
          .Help("Requests handed to a publisher's routes, or refused (publisher down or busy)")
          .Register(r);
  handoff_queued = &hand.Add({{"outcome", "queued"}});
  handoff_refused = &hand.Add({{"outcome", "refused"}});
  open = &prometheus::BuildGauge()
              .Name("vibfuse_http_connections_open")
              .Help("HTTP and WebSocket connections open, at the time of the scrape")
              .Register(r)
              .Add({});
}

ServerCore::ServerCore(const HttpSettings& s, std::shared_ptr<prometheus::Registry> registry,
                       outputs::EventBus* events, std::shared_ptr<ConnectionGauge> gauge,
                       std::string token)
    : s_(s),
      registry_(std::move(registry)),
      events_(events),
      gauge_(std::move(gauge)),
      token_(std::move(token)),
      m_(*registry_),
      site_(std::make_shared<const Site>()),
      trends_(kTrendPoints) {
  if (s.tls.enabled()) {
    // TLS 1.2 and 1.3 only; the certificate and key are read once, at start.
    tls_.emplace(boost::asio::ssl::context::tls_server);
    tls_->set_options(boost::asio::ssl::context::default_workarounds |
                      boost::asio::ssl::context::no_sslv2 | boost::asio::ssl::context::no_sslv3 |
                      boost::asio::ssl::context::no_tlsv1 | boost::asio::ssl::context::no_tlsv1_1);
    boost::system::error_code ec;
    tls_->use_certificate_chain_file(s.tls.cert_file, ec);
    if (ec)
      throw std::runtime_error("http: cannot load TLS certificate " + s.tls.cert_file + ": " +
                               ec.message());
    tls_->use_private_key_file(s.tls.key_file, boost::asio::ssl::context::pem, ec);
    if (ec)
      throw std::runtime_error("http: cannot load TLS key " + s.tls.key_file + ": " + ec.message());
  }
}

std::uint16_t ServerCore::bind(const std::string& where) {
  std::string host;
  std::uint16_t port = 0;
  if (!parse_host_port(where, host, port)) throw std::runtime_error("http: bad address " + where);
  boost::system::error_code ec;
  const auto addr = asio::ip::make_address(host, ec);
  if (ec) throw std::runtime_error("http: bad address '" + host + "': " + ec.message());
  auto& acc = acceptors_.emplace_back(io_);
  const tcp::endpoint ep(addr, port);
  acc.open(ep.protocol(), ec);
  if (!ec) acc.set_option(tcp::acceptor::reuse_address(true), ec);
  if (!ec) acc.bind(ep, ec);
  if (!ec) acc.listen(asio::socket_base::max_listen_connections, ec);
  if (ec) throw std::runtime_error("http: cannot listen on " + where + ": " + ec.message());
  accept(acc);
  return acc.local_endpoint().port();
}

void ServerCore::run() {
  sample_trends();
  io_.run();
}

void ServerCore::accept(tcp::acceptor& acc) {
  acc.async_accept([this, &acc](const boost::system::error_code& ec, tcp::socket sock) {
    if (ec == asio::error::operation_aborted) return;
    if (ec) {
      // Typically EMFILE: retry shortly instead of spinning on a failing accept.
      spdlog::warn("http: accept failed: {}", ec.message());
      retry_.expires_after(std::chrono::milliseconds(100));
      retry_.async_wait([this, &acc](const boost::system::error_code& e) {
        if (!e) accept(acc);
      });
      return;
    }
    if (gauge_->open.load(std::memory_order_relaxed) >= s_.max_connections) {
      refuse(sock);
    } else {
      m_.accepted->Increment();
      boost::system::error_code ignore;
      sock.set_option(tcp::no_delay(true), ignore);
      start_session(*this, std::move(sock), ConnectionTicket(gauge_));
    }
    accept(acc);
  });
}

void ServerCore::refuse(tcp::socket& sock) {
  m_.refused->Increment();
  m_.rejected("too_many_connections");
  m_.request(503);
  send_refusal(sock.native_handle(), "{\"error\":\"too many connections, try later\"}\n");
  boost::system::error_code ec;
  sock.shutdown(tcp::socket::shutdown_both, ec);
  sock.close(ec);
}

void ServerCore::sample_trends() {
  trends_.sample(registry_->Collect(), unix_now_s());
  trend_timer_.expires_after(kTrendPeriod);
  trend_timer_.async_wait([this](const boost::system::error_code& ec) {
    if (!ec) sample_trends();
  });
}

void send_refusal(int fd, std::string_view json_body) {
  const std::string msg =
      "HTTP/1.1 503 Service Unavailable\r\nContent-Type: application/json\r\nConnection: close\r\n"
      "Retry-After: 1\r\nContent-Length: " +
      std::to_string(json_body.size()) + "\r\n\r\n" + std::string(json_body);
  (void)::send(fd, msg.data(), msg.size(), MSG_DONTWAIT | MSG_NOSIGNAL);
}

std::shared_ptr<Mount> ServerCore::mount_for(std::string_view path) const {
  const auto site = site_.load();
  for (const auto& m : site->mounts) {
    if (m->matches(path)) return m;
  }
  return nullptr;
}

Reply ServerCore::answer(const Request& r) {
  const auto site = site_.load();
  std::vector<prometheus::MetricFamily> families;
  if (needs_families(path_of(r.target))) {
    m_.open->Set(static_cast<double>(gauge_->open.load(std::memory_order_relaxed)));
    families = registry_->Collect();
  }
  RouteView v;
  v.families = &families;
  v.channels = &site->channels;
  v.trends = &trends_;
  v.assets = &embedded_assets();
  v.events = events_;
  v.token = token_;
  return route(v, r);
}

// ----- HttpServer -----

std::string read_token_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("http: cannot read auth token file " + path);
  std::string line;
  std::getline(in, line);
  const auto b = line.find_first_not_of(" \t\r\n");
  const auto e = line.find_last_not_of(" \t\r\n");
  if (b == std::string::npos)
    throw std::runtime_error("http: auth token file " + path + " is empty");
  return line.substr(b, e - b + 1);
}

HttpServer::HttpServer(std::shared_ptr<prometheus::Registry> registry, outputs::EventBus* events)
    : registry_(std::move(registry)),
      events_(events),
      gauge_(std::make_shared<ConnectionGauge>()),
      pending_site_(std::make_shared<const Site>()) {}

HttpServer::~HttpServer() {
  stop();
}

void HttpServer::start(const HttpSettings& s) {
  stop();
  std::string token;
  if (!s.auth.token_file.empty()) token = read_token_file(s.auth.token_file);
  auto core = std::make_unique<ServerCore>(s, registry_, events_, gauge_, std::move(token));
  port_ = core->bind(s.listen);
  alias_port_ = s.alias_listen.empty() ? 0 : core->bind(s.alias_listen);
  core->set_site(pending_site_);
  core_ = std::move(core);
  listen_ = s.listen;
  thread_ = std::thread([c = core_.get()] {
    pthread_setname_np(pthread_self(), "vf-http");  // top -H, bench's per-thread CPU
    try {
      c->run();
    } catch (const std::exception& e) {
      spdlog::error("http: server thread stopped: {}", e.what());
    }
  });
  spdlog::info("http: serving on {} (port {}){}", s.listen, port_,
               s.alias_listen.empty() ? std::string() : ", alias " + s.alias_listen);
}

void HttpServer::stop() {
  if (!core_) return;
  core_->stop();
  if (thread_.joinable()) thread_.join();
  core_.reset();
  port_ = 0;
  alias_port_ = 0;
  listen_.clear();
}

void HttpServer::set_site(Site site) {
  pending_site_ = std::make_shared<const Site>(std::move(site));
  if (core_) core_->set_site(pending_site_);
}

}  // namespace vibfuse::web
