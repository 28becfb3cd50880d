#include "api.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <iterator>

namespace vibfuse::stream::detail {

namespace {
void json_number(std::string& out, double v) {
  if (std::isfinite(v)) {
    fmt::format_to(std::back_inserter(out), "{:.9g}", v);
  } else {
    out += "null";  // JSON has no NaN/Inf
  }
}
}  // namespace

const std::vector<std::string>& api_prefixes() {
  static const std::vector<std::string> k = {"/api/v1/channels", "/api/v1/clients",
                                             "/api/v1/waveform", "/api/v1/spectrum",
                                             "/api/v1/live"};
  return k;
}

bool find_channel(const std::vector<outputs::ChannelInfo>& chans, const std::string& target,
                  std::size_t& index, web::Reply& err) {
  const auto q = web::parse_query(target);
  const auto ch_it = q.find("channel");
  if (ch_it == q.end()) {
    err = web::json_error(400, "missing channel=NAME", "bad_query");
    return false;
  }
  const auto c = std::find_if(chans.begin(), chans.end(),
                              [&](const auto& x) { return x.name == ch_it->second; });
  if (c == chans.end()) {
    err = web::json_error(404, "unknown channel '" + ch_it->second + "'", "bad_query");
    return false;
  }
  index = static_cast<std::size_t>(c - chans.begin());
  return true;
}

web::Reply handle_api(const ApiView& v, const web::Request& req) {
  const std::string_view target = req.target;
  const auto path = web::path_of(target);
  const auto q = web::parse_query(target);
  const auto& chans = *v.channels;
  if (path == "/api/v1/channels") {
    std::string b = "{\"channels\":[";
    for (std::size_t i = 0; i < chans.size(); ++i) {
      b += fmt::format("{}{{\"id\":{},\"name\":{},\"fs_hz\":", i ? "," : "", chans[i].id,
                       web::json_quote(chans[i].name));
      json_number(b, chans[i].fs_hz);
      b += "}";
    }
    return web::json_reply(b + "]}\n");
  }
  if (path == "/api/v1/clients") {
    std::string b = "{\"clients\":[";
    bool first = true;
    for (const auto& c : v.clients) {
      b += fmt::format("{}{{\"peer\":{},\"queued_blocks\":{},\"dropped_blocks\":{}}}",
                       first ? "" : ",", web::json_quote(c.peer), c.queued, c.dropped);
      first = false;
    }
    return web::json_reply(b + "]}\n");
  }
  const bool wave = path == "/api/v1/waveform";
  const bool spec = path == "/api/v1/spectrum";
  if (!wave && !spec) return web::json_error(404, "unknown path; see docs/http.md");
  const auto fmt_it = q.find("format");
  const std::string format = fmt_it == q.end() ? "json" : fmt_it->second;
  if (format != "json" && format != "csv")
    return web::json_error(400, "format must be json or csv", "bad_query");
  std::size_t ci = 0;
  web::Reply err;
  if (!find_channel(chans, req.target, ci, err)) return err;
  const auto c = chans.begin() + static_cast<std::ptrdiff_t>(ci);
  const History& h = (*v.histories)[ci];
  std::size_t n = 4096;
  if (const auto it = q.find("samples"); it != q.end()) {
    std::uint64_t s = 0;
    if (!web::parse_count(it->second, std::uint64_t{1} << 40, s)) {
      return web::json_error(400, "samples must be a positive integer", "bad_query");
    }
    n = static_cast<std::size_t>(s);
  }
  n = std::min(n, h.size());
  if (spec) {
    std::size_t p2 = 1;
    while (p2 * 2 <= n) p2 *= 2;
    n = p2;
    if (n < 8) return web::json_error(503, "not enough samples yet for a spectrum");
  } else if (n == 0) {
    return web::json_error(503, "no samples yet");
  }
  const auto x = h.latest(n);
  if (x.empty()) return web::json_error(503, "samples no longer held; try again");
  const std::int64_t first = h.next_index - static_cast<std::int64_t>(n);
  const double fs = c->fs_hz;
  // Time of the first returned sample, from the newest block's timestamp and the sample clock.
  const double t0_s = static_cast<double>(h.newest_time_ns) * 1e-9 -
                      static_cast<double>(h.newest_first - first) / fs;
  web::Reply r;
  if (wave) {
    if (format == "csv") {
      r.content_type = "text/csv";
      r.body = "index,time_s,accel_m_s2\n";
      for (std::size_t i = 0; i < n; ++i) {
        fmt::format_to(std::back_inserter(r.body), "{},{:.9f},{:.9g}\n",
                       first + static_cast<std::int64_t>(i), t0_s + static_cast<double>(i) / fs,
                       x[i]);
      }
    } else {
      r.body = fmt::format("{{\"channel\":{},\"fs_hz\":", web::json_quote(c->name));
      json_number(r.body, fs);
      r.body += fmt::format(
          ",\"first_index\":{},\"time_s\":{:.9f},\"unit\":\"m/s^2\",\"samples\":[", first, t0_s);
      for (std::size_t i = 0; i < n; ++i) {
        if (i) r.body += ',';
        json_number(r.body, x[i]);
      }
      r.body += "]}\n";
    }
    return r;
  }
  const auto amp = amplitude_spectrum(x);
  const double df = fs / static_cast<double>(n);
  if (format == "csv") {
    r.content_type = "text/csv";
    r.body = "frequency_hz,amplitude_m_s2\n";
    for (std::size_t k = 0; k < amp.size(); ++k) {
      fmt::format_to(std::back_inserter(r.body), "{:.9g},{:.9g}\n", df * static_cast<double>(k),
                     amp[k]);
    }
  } else {
    r.body = fmt::format("{{\"channel\":{},\"fs_hz\":", web::json_quote(c->name));
    json_number(r.body, fs);
    r.body += fmt::format(",\"n_fft\":{},\"window\":\"hann\",\"df_hz\":", n);
    json_number(r.body, df);
    r.body += fmt::format(",\"first_index\":{},\"unit\":\"m/s^2\",\"amplitude\":[", first);
    for (std::size_t k = 0; k < amp.size(); ++k) {
      if (k) r.body += ',';
      json_number(r.body, amp[k]);
    }
    r.body += "]}\n";
  }
  return r;
}

/// POST /api/v1/alarms/ack[?channel=NAME]: an operator acknowledges latched alarms. The command
/// goes to the monitoring publisher as an event on the bus (wait-free, never blocks this thread);
/// that publisher applies it on its own thread, so the answer is 202 (accepted, not yet applied).
/// A write, unlike the rest of the API: a browser page must not be able to trigger it (a form
/// POST to localhost is a "simple" cross-origin request that needs no preflight), so requests

}  // namespace vibfuse::stream::detail
