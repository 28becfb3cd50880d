#pragma once
// Settings of the `modbus` source plugin and their compilation into a read plan: which Modbus
// requests each stream needs (split at the 125-register protocol limit and the device's own
// max_registers_per_request) and where counter and samples sit in the reply. Pure; no I/O.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "vibfuse/acquisition/modbus/registers.hpp"
#include "vibfuse/config/schema.hpp"

namespace vibfuse::acquisition::modbus {

/// Block mode of one stream: the device buffers samples and exposes a sample counter plus a
/// window of the latest samples. Plain settings data (immutable once parsed).
struct BlockSettings {
  int counter_address = 0;              ///< register address of the sample counter
  std::string counter_type = "uint16";  ///< uint16 or uint32 (wraps at 2^16 / 2^32)
  std::string counter_order = "ABCD";   ///< word/byte order of a uint32 counter
  int samples = 0;                      ///< samples in the window (oldest first)
  /// What the counter counts: `samples` (a sample window), or `pulses`: a tacho's pulse counter,
  /// the one-sample window holding the sample index of its last increment (docs/orders.md).
  std::string counts = "samples";
  static const config::Schema<BlockSettings>& schema();
};

/// One stream (one register map entry) of a device. Plain settings data.
struct StreamSettings {
  std::string name;
  std::string function = "holding";  ///< holding (FC 3) or input (FC 4) registers
  int address = 0;                   ///< first register, 0-based protocol address
  std::string type = "float32";
  std::string order = "ABCD";
  double scale = 1.0;               ///< engineering units per raw count
  double offset = 0.0;              ///< engineering units
  std::optional<double> valid_min;  ///< engineering units; values below are rejected
  std::optional<double> valid_max;  ///< engineering units; values above are rejected
  double poll_period_s = 0.1;
  std::optional<BlockSettings> block;
  static const config::Schema<StreamSettings>& schema();
};

/// Settings of one device (one plugin instance). Plain settings data.
struct ModbusSettings {
  std::string transport;     ///< tcp or rtu
  std::string host;          ///< tcp: name or address of the server
  int port = 502;            ///< tcp: server port
  std::string device;        ///< rtu: serial device path
  int baud = 19200;          ///< rtu: bit/s
  std::string parity = "E";  ///< rtu: N, E or O
  int data_bits = 8;
  int stop_bits = 1;
  int unit_id = 1;  ///< Modbus unit (slave) id
  double response_timeout_s = 0.5;
  double pause_after_connect_s = 0.0;
  double pause_between_requests_s = 0.0;
  int max_registers_per_request = 125;
  double reconnect_initial_s = 0.1;  ///< first reconnect delay; doubles up to reconnect_max_s
  double reconnect_max_s = 10.0;
  double flush_period_s = 0.05;  ///< longest time a sample waits in a partial block
  std::vector<StreamSettings> streams;
  static const config::Schema<ModbusSettings>& schema();
};

enum class RegisterFunction : std::uint8_t { holding, input };

/// One read request: `count` registers from `address`, landing at `buffer_offset` of the
/// stream's register buffer.
struct ReadRequest {
  RegisterFunction function = RegisterFunction::holding;
  std::uint16_t address = 0;
  std::uint16_t count = 0;
  std::uint32_t buffer_offset = 0;
};

/// Splits a read of `count` registers into requests of at most `max_per_request` registers,
/// never splitting one value of `value_words` registers across two requests (when it fits).
std::vector<ReadRequest> split_reads(RegisterFunction fn, std::uint32_t address,
                                     std::uint32_t count, std::uint32_t max_per_request,
                                     std::uint32_t value_words, std::uint32_t buffer_offset = 0);

/// A stream compiled for polling: its format and the requests that fetch it. Immutable.
struct StreamPlan {
  std::string name;
  RegisterFunction function = RegisterFunction::holding;
  RegisterFormat format;
  double poll_period_s = 0.1;
  bool block_mode = false;
  /// Block mode with `counts: pulses`: (pulse counter, sample index of its last increment)
  /// reports, decoded by acquisition::PulseCounter into pulse positions.
  bool pulse_counter = false;
  RegisterFormat counter_format;  ///< block mode: counter type/order (no scaling)
  unsigned counter_bits = 16;
  std::uint32_t block_samples = 1;   ///< samples per read (1 in plain mode)
  std::uint32_t counter_offset = 0;  ///< block mode: counter position in the buffer
  std::uint32_t samples_offset = 0;  ///< first sample's position in the buffer
  std::uint32_t buffer_registers = 0;
  std::vector<ReadRequest> requests;
  /// Block mode over several requests: the counter is read first and again last
  /// (counter_request, into scratch), and the read is kept only if both agree, since a device
  /// that moved its window between the requests would otherwise mislabel samples.
  bool verify_counter = false;
  ReadRequest counter_request;
};

/// Builds the read plans of every stream. Settings must have passed the schema (ranges checked).
std::vector<StreamPlan> compile_plans(const ModbusSettings& s);

}  // namespace vibfuse::acquisition::modbus
