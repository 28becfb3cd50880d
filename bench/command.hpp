#pragma once
// Subcommands of vibfuse-bench register themselves here, one per file in bench/commands/.

#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <functional>
#include <map>
#include <string>
#include <vector>

namespace vibfuse::bench {

/// A subcommand: receives its own arguments (without the subcommand name), returns the exit code.
using Command = std::function<int(const std::vector<std::string>& args)>;

struct CommandInfo {
  Command run;
  std::string summary;
};

/// The table of subcommands, filled by static registrars before main() runs.
inline std::map<std::string, CommandInfo>& commands() {
  static std::map<std::string, CommandInfo> table;
  return table;
}

/// Registers a subcommand at static-initialisation time: `static Registrar r{"paper", ...};`
struct Registrar {
  Registrar(const std::string& name, std::string summary, Command run) {
    commands()[name] = CommandInfo{std::move(run), std::move(summary)};
  }
};

/// Parses a subcommand's arguments with `app` (CLI11: a missing value, an unknown option or a
/// bad number is an error, never skipped). Returns the exit code to stop with (0 after --help, 2
/// after a usage error, both printed), or -1 to go on.
inline int parse_args(CLI::App& app, const std::vector<std::string>& args) {
  std::vector<std::string> reversed(args.rbegin(), args.rend());  // CLI11 takes them backwards
  try {
    app.parse(reversed);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : 2;
  }
  return -1;
}

/// A number for the subcommands' JSON output: %.6g, NaN and infinities as null. Hand-written: a
/// flat object of numbers and plain ASCII names needs no JSON library.
inline std::string json_number(double v) {
  if (!std::isfinite(v)) return "null";
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

}  // namespace vibfuse::bench
