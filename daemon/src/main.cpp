// vibfused: the vibration condition-monitoring daemon. See docs/daemon.md.
#include <signal.h>
#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>

#include <array>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <optional>
#include <string>

#include "vibfuse/daemon/config.hpp"
#include "vibfuse/daemon/daemon.hpp"
#include "vibfuse/daemon/notify.hpp"

namespace {

using namespace vibfuse::daemon;
using Clock = std::chrono::steady_clock;

std::optional<DaemonConfig> load(const std::string& path, const PluginRegistries& reg,
                                 std::string& errors) {
  vibfuse::config::Diagnostics diag(path);
  auto cfg = load_config_file(path, diag, reg);
  if (!cfg) errors = diag.to_string();
  return cfg;
}

/// Signals that would end the process by default and that vibfused has no use for: taken by the
/// main loop and logged as ignored, so a stray `kill -USR1` (or an alarm from a library) never
/// kills the daemon silently. SIGQUIT keeps its core-dumping default on purpose (a debugging aid).
constexpr std::array kIgnoredSignals{SIGUSR1, SIGUSR2, SIGALRM, SIGVTALRM, SIGPOLL, SIGPWR};

/// Every signal the main loop takes with sigtimedwait.
sigset_t handled_signals() {
  sigset_t set;
  sigemptyset(&set);
  for (const int s : {SIGTERM, SIGINT, SIGHUP}) sigaddset(&set, s);
  for (const int s : kIgnoredSignals) sigaddset(&set, s);
  return set;
}

int run(const std::string& path, const PluginRegistries& reg) {
  // main() blocked these signals before anything else; one arriving while the configuration
  // loads or the daemon starts stays pending and is taken by the loop below.
  const sigset_t set = handled_signals();

  std::string errors;
  auto cfg = load(path, reg, errors);
  if (!cfg) {
    std::fprintf(stderr, "%s", errors.c_str());
    std::fprintf(stderr, "vibfused: %s: configuration invalid, not starting\n", path.c_str());
    return 1;
  }
  setup_logging(cfg->logging.level, cfg->logging.journal);
  spdlog::info("vibfused {} starting: {}", version(), summary(*cfg));

  Daemon daemon(reg);
  try {
    daemon.start(*cfg);
  } catch (const std::exception& e) {
    spdlog::critical("cannot start: {}", e.what());
    return 1;
  }
  if (daemon.http().running()) {
    spdlog::info("web UI on {}://{}/ , metrics on /metrics (port {})",
                 daemon.config().http.tls.enabled() ? "https" : "http", daemon.http().listen(),
                 daemon.http().port());
  }

  // Test-only hook (docs/daemon.md): stall the fusion thread after this many seconds, so a test
  // can watch WATCHDOG=1 stop. Read once here; nothing on the hot threads looks at the
  // environment.
  std::optional<Clock::time_point> stall_at;
  if (const char* v = std::getenv("VIBFUSE_TEST_STALL_FUSION_AFTER_S"); v != nullptr && *v) {
    char* end = nullptr;
    const double s = std::strtod(v, &end);
    if (end != v && *end == '\0' && s >= 0 && s < 1e6) {
      stall_at = Clock::now() +
                 std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(s));
      spdlog::warn("test hook VIBFUSE_TEST_STALL_FUSION_AFTER_S={}: the fusion thread will stall",
                   v);
    } else {
      spdlog::error("ignoring VIBFUSE_TEST_STALL_FUSION_AFTER_S='{}': not a number of seconds", v);
    }
  }

  const auto wd = watchdog_period();
  const auto wd_interval = wd ? *wd / 2 : std::chrono::microseconds(0);
  auto next_wd = Clock::now();
  auto next_status = Clock::now();
  bool ready = false;
  const auto ready_deadline = Clock::now() + std::chrono::seconds(5);

  for (;;) {
    timespec tick{0, 100 * 1000 * 1000};
    siginfo_t info{};
    const int sig = sigtimedwait(&set, &info, &tick);
    if (sig == SIGTERM || sig == SIGINT) {
      spdlog::info("{} received, stopping", strsignal(sig));
      notify("STOPPING=1");
      // The HTTP server closes its connections and joins its thread at once (no handler
      // blocks), so an orderly stop fits the 1 s budget with every destructor run.
      daemon.stop();
      spdlog::info("stopped");
      spdlog::default_logger()->flush();
      return 0;
    }
    if (sig > 0 && sig != SIGHUP && sigismember(&set, sig) == 1) {
      spdlog::warn("{} (signal {}) from pid {}: ignored, no action is defined for it",
                   strsignal(sig), sig, static_cast<long>(info.si_pid));
    }
    if (sig == SIGHUP) {
      spdlog::info("SIGHUP: reloading {}", path);
      std::string errs;
      auto next = load(path, reg, errs);
      if (!next) {
        spdlog::error("reload rejected, keeping the running configuration:\n{}", errs);
        daemon.reload_failed();
      } else {
        try {
          daemon.reload(*next);
          daemon.reload_succeeded();
          std::string kept;
          for (const auto& k : daemon.kept_channels()) kept += (kept.empty() ? "" : ", ") + k;
          spdlog::info("reloaded: {}; {}; filter state kept for: {}", summary(*next),
                       daemon.reuse_summary(), kept.empty() ? "none" : kept);
        } catch (const std::exception& e) {
          // Daemon::reload restored what it had touched: the running configuration goes on.
          spdlog::error("reload failed ({}); the running configuration is kept", e.what());
          daemon.reload_failed();
        }
      }
    }
    daemon.housekeeping();
    const auto now = Clock::now();
    if (stall_at && now >= *stall_at) {
      stall_at.reset();
      spdlog::warn("test hook: stalling the fusion thread now");
      daemon.stall_fusion_for_test();
    }
    if (!ready && (daemon.acquisition_running() || now > ready_deadline)) {
      // After the deadline, report ready anyway: the sources retry with backoff on their own
      // and STATUS= says how many run.
      ready = true;
      notify("READY=1\nSTATUS=" + daemon.status_line());
      spdlog::info("ready: {}", daemon.status_line());
    }
    if (wd && now >= next_wd) {
      next_wd = now + wd_interval;
      // Ping only if the fusion thread made progress: a stuck fusion loop gets us restarted.
      if (daemon.fusion_alive()) notify("WATCHDOG=1");
    }
    if (ready && now >= next_status) {
      next_status = now + std::chrono::seconds(5);
      notify("STATUS=" + daemon.status_line());
    }
  }
}

void print_reference() {
  auto section = [](const char* title, const std::string& table) {
    std::printf("### %s\n\n%s\n", title, table.c_str());
  };
  section("top level", DaemonConfig::schema().markdown());
  section("sources[]", SourceConfig::schema().markdown());
  section("sources[].backoff, outputs.publishers[].backoff",
          vibfuse::acquisition::Backoff::schema().markdown());
  section("streams[]", StreamConfig::schema().markdown());
  section("streams[].calibration", CalibrationConfig::schema().markdown());
  section("channels[]", ChannelConfig::schema().markdown());
  section("channels[].fusion", FusionConfig::schema().markdown());
  section("channels[].fusion.drift", DriftConfig::schema().markdown());
  section("channels[].fusion.denoise", DenoiseConfig::schema().markdown());
  section("outputs", OutputsConfig::schema().markdown());
  section("outputs.metrics", MetricsConfig::schema().markdown());
  section("http", vibfuse::web::HttpSettings::schema().markdown());
  section("http.auth", vibfuse::web::AuthSettings::schema().markdown());
  section("http.tls", vibfuse::web::TlsSettings::schema().markdown());
  section("outputs.publishers[]", PublisherConfig::schema().markdown());
  section("logging", LoggingConfig::schema().markdown());
  PluginRegistries reg;
  register_builtin_plugins(reg);
  for (const auto& t : reg.sources.types()) {
    const auto* d = reg.sources.find(t);
    section(("source type `" + t + "`: " + d->summary).c_str(),
            d->settings_markdown ? d->settings_markdown() : std::string());
  }
  for (const auto& d : reg.publishers) {
    section(("publisher type `" + d.type + "`: " + d.summary).c_str(),
            d.settings_markdown ? d.settings_markdown() : std::string());
  }
}

}  // namespace

int main(int argc, char** argv) {
  // First of all, before any library call or thread: the daemon's signals are blocked (taken
  // synchronously by the main loop), so SIGTERM or SIGHUP in the first milliseconds after start
  // no longer kill the process with their default action. Threads inherit the mask. SIGPIPE is
  // ignored: a peer closing a socket is an error return, never a reason to exit.
  const sigset_t daemon_signals = handled_signals();
  sigset_t original_mask;
  pthread_sigmask(SIG_BLOCK, &daemon_signals, &original_mask);
  std::signal(SIGPIPE, SIG_IGN);
  std::string config_path;
  std::string check_path;
  bool reference = false;
  bool show_version = false;
  CLI::App app{"vibfused: the vibration condition-monitoring daemon", "vibfused"};
  app.footer(
      "Signals: SIGTERM/SIGINT stop, SIGHUP reloads FILE (an invalid file is logged and the\n"
      "running configuration kept); SIGUSR1/2, SIGALRM, SIGVTALRM, SIGPOLL, SIGPWR are logged\n"
      "and ignored. Documentation: docs/daemon.md, docs/config.md.");
  auto* run_opt =
      app.add_option("-c,--config", config_path, "run the daemon with FILE")->option_text("FILE");
  auto* check_opt =
      app.add_option("--check-config", check_path, "validate FILE: every error, or a summary")
          ->option_text("FILE");
  auto* ref_opt =
      app.add_flag("--config-reference", reference, "print the settings reference (Markdown)");
  auto* ver_opt = app.add_flag("--version", show_version, "print the version");
  // One action per run: a second one given with it would be ignored silently.
  run_opt->excludes(check_opt)->excludes(ref_opt)->excludes(ver_opt);
  check_opt->excludes(ref_opt)->excludes(ver_opt);
  ref_opt->excludes(ver_opt);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);  // prints the help (rc 0) or the error
    return rc == 0 ? 0 : 2;
  }
  if (show_version) {
    std::printf("vibfused %s\n", version());
    return 0;
  }
  if (reference) {
    // The key tables of docs/config.md, generated from the schemas so they cannot drift.
    print_reference();
    return 0;
  }
  PluginRegistries reg;
  register_builtin_plugins(reg);
  if (!check_path.empty()) {
    // --check-config is an ordinary tool: it gets the default signal actions back, so a SIGTERM
    // ends it as it would any command.
    pthread_sigmask(SIG_SETMASK, &original_mask, nullptr);
    std::string errors;
    auto cfg = load(check_path, reg, errors);
    if (!cfg) {
      std::fprintf(stderr, "%s", errors.c_str());
      return 1;
    }
    std::printf("%s: OK: %s\n", check_path.c_str(), summary(*cfg).c_str());
    return 0;
  }
  if (config_path.empty()) {
    std::fprintf(stderr, "vibfused: --config FILE or --check-config FILE is required\n%s",
                 app.help().c_str());
    return 2;
  }
  return run(config_path, reg);
}
