#pragma once
// The `modbus` source plugin: polls one Modbus TCP or RTU device (one instance = one device =
// one libmodbus context on the host's thread for this source) and writes its register map into
// streams, in plain mode (one value per poll period) or block mode (a sample counter plus a
// window of buffered samples, with lost and repeated samples turned into index gaps).

#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "vibfuse/acquisition/modbus/settings.hpp"
#include "vibfuse/acquisition/source.hpp"

namespace vibfuse::acquisition::modbus {

/// Modbus-specific counters beyond SourceCounters. Written by the plugin thread only, read by
/// any thread (relaxed atomics). Exception responses are counted by exception code.
struct ModbusCounters {
  /// exceptions[code] for codes 1..11 (1 illegal function, 2 illegal data address, 3 illegal data
  /// value, 4 server failure, 5 acknowledge, 6 busy, 8 memory parity, 10 gateway path,
  /// 11 gateway target); exceptions[0] counts codes outside that range.
  std::array<std::atomic<std::uint64_t>, 12> exceptions{};
  std::atomic<std::uint64_t> requests{0};          ///< read requests sent
  std::atomic<std::uint64_t> timeouts{0};          ///< requests or connects that timed out
  std::atomic<std::uint64_t> link_errors{0};       ///< other I/O errors (EPIPE, ECONNRESET, ...)
  std::atomic<std::uint64_t> bad_frames{0};        ///< replies with bad CRC/length/unit id
  std::atomic<std::uint64_t> connect_failures{0};  ///< connection attempts that failed
  std::atomic<std::uint64_t> rejected_values{0};   ///< NaN/inf/out-of-range values dropped
  std::atomic<std::uint64_t> lost_samples{0};      ///< block mode: samples that outran the window
  std::atomic<std::uint64_t> repeated_reads{0};   ///< block mode: counter unchanged since last read
  std::atomic<std::uint64_t> device_restarts{0};  ///< block mode: counter went backwards
  std::atomic<std::uint64_t> torn_reads{0};       ///< block mode: counter moved during a split read
  std::atomic<std::uint64_t> samples{0};          ///< samples written to streams
  std::atomic<std::uint64_t> pulse_reverse{0};    ///< counts: pulses: counter stepped backwards
  std::atomic<std::uint64_t> pulse_wraps{0};      ///< counts: pulses: counter wraps
};

/// One Modbus device. Thread-safety: run() and the destructor on the host's thread; counters()
/// from any thread.
class ModbusSource final : public SourcePlugin {
 public:
  explicit ModbusSource(ModbusSettings settings);
  ~ModbusSource() override;
  ModbusSource(const ModbusSource&) = delete;
  ModbusSource& operator=(const ModbusSource&) = delete;

  [[nodiscard]] std::vector<std::string> stream_names() const override;
  void run(SourceContext& ctx) override;

  [[nodiscard]] const ModbusCounters& counters() const { return *counters_; }
  /// The counters, shared so that a metrics exporter may outlive this instance.
  [[nodiscard]] std::shared_ptr<const ModbusCounters> shared_counters() const { return counters_; }
  [[nodiscard]] const ModbusSettings& settings() const { return settings_; }

 private:
  struct Impl;
  ModbusSettings settings_;
  std::vector<StreamPlan> plans_;
  std::shared_ptr<ModbusCounters> counters_;
};

/// Parses and validates `settings` (errors go to `ctx`); nullptr when invalid.
std::unique_ptr<ModbusSource> make_modbus_source(const config::RawNode& settings,
                                                 const config::Context& ctx);

}  // namespace vibfuse::acquisition::modbus

namespace vibfuse::acquisition {
/// The plugin's descriptor (type "modbus"), for SourceRegistry::add.
const SourceDescriptor& modbus_source_descriptor();
}  // namespace vibfuse::acquisition
