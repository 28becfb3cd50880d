#include "vibfuse/acquisition/modbus/settings.hpp"

#include <algorithm>
#include <set>

namespace vibfuse::acquisition::modbus {

namespace {

const std::vector<std::string> kTypes{"int16", "uint16", "int32", "uint32", "float32"};
const std::vector<std::string> kOrders{"ABCD", "CDAB", "BADC", "DCBA"};

std::uint32_t words_of(const std::string& type) {
  return register_count(parse_data_type(type).value_or(DataType::uint16));
}

}  // namespace

const config::Schema<BlockSettings>& BlockSettings::schema() {
  static const config::Schema<BlockSettings> s = [] {
    config::Schema<BlockSettings> b("modbus block");
    b.field("counter_address", &BlockSettings::counter_address,
            {.doc = "Register address of the device's sample counter (samples acquired so far, "
                    "wrapping).",
             .required = true,
             .min = 0,
             .max = 65535})
        .field("counter_type", &BlockSettings::counter_type,
               {.doc = "Counter width.", .choices = {"uint16", "uint32"}})
        .field("counter_order", &BlockSettings::counter_order,
               {.doc = "Word/byte order of a uint32 counter.", .choices = kOrders})
        .field("samples", &BlockSettings::samples,
               {.doc = "Samples in the device's window of latest samples (oldest first, starting "
                       "at the stream's `address`).",
                .required = true,
                .min = 1,
                .max = 32768})
        .field("counts", &BlockSettings::counts,
               {.doc = "What the counter counts: `samples`, or `pulses` (a tacho's pulse counter; "
                       "the one sample is the sample index of its last increment, docs/orders.md).",
                .choices = {"samples", "pulses"}})
        .check([](const BlockSettings& v, const YAML::Node& map, const config::Context& c) {
          if (v.counts == "pulses" && v.samples != 1) {
            c.child("samples").error(map["samples"],
                                     "must be 1 with counts: pulses (the last pulse's sample "
                                     "index)");
          }
        });
    return b;
  }();
  return s;
}

const config::Schema<StreamSettings>& StreamSettings::schema() {
  static const config::Schema<StreamSettings> s = [] {
    config::Schema<StreamSettings> st("modbus stream");
    st.field("name", &StreamSettings::name,
             {.doc = "Stream name, as referenced by the channels.", .required = true})
        .field("function", &StreamSettings::function,
               {.doc = "Register table: holding (function 3) or input (function 4).",
                .choices = {"holding", "input"}})
        .field("address", &StreamSettings::address,
               {.doc = "First register, 0-based protocol address (register 40001 is address 0).",
                .required = true,
                .min = 0,
                .max = 65535})
        .field("type", &StreamSettings::type, {.doc = "Register data type.", .choices = kTypes})
        .field("order", &StreamSettings::order,
               {.doc = "Word/byte order of the value's bytes A (most significant) to D.",
                .choices = kOrders})
        .field("scale", &StreamSettings::scale,
               {.doc = "Engineering units per raw count: value = raw * scale + offset."})
        .field("offset", &StreamSettings::offset, {.doc = "Engineering units added after scaling."})
        .field("valid_min", &StreamSettings::valid_min,
               {.doc = "Values below (engineering units) are rejected and counted."})
        .field("valid_max", &StreamSettings::valid_max,
               {.doc = "Values above (engineering units) are rejected and counted."})
        .field("poll_period_s", &StreamSettings::poll_period_s,
               {.doc = "Seconds between reads. Plain mode: one sample per period (the stream's "
                       "sample clock). Block mode: must be shorter than the window's duration.",
                .min = 0.001,
                .max = 3600})
        .field("block", &StreamSettings::block,
               {.doc = "Block mode (DAQ devices that buffer samples); absent = plain mode."})
        .check([](const StreamSettings& v, const YAML::Node& map, const config::Context& c) {
          const std::uint32_t words = words_of(v.type);
          if (v.valid_min && v.valid_max && *v.valid_min > *v.valid_max) {
            c.child("valid_min").error(map["valid_min"], "must be <= valid_max");
          }
          const std::uint32_t n = v.block ? static_cast<std::uint32_t>(v.block->samples) : 1U;
          if (static_cast<std::uint64_t>(v.address) + std::uint64_t{n} * words > 65536) {
            c.child("address").error(map["address"], "register range runs past address 65535");
          }
          if (v.block) {
            const std::uint32_t cw = v.block->counter_type == "uint32" ? 2 : 1;
            const auto cb = static_cast<std::uint32_t>(v.block->counter_address);
            const auto sb = static_cast<std::uint32_t>(v.address);
            if (cb + cw > 65536) {
              c.child("block.counter_address")
                  .error(map["block"]["counter_address"], "counter runs past address 65535");
            } else if (cb < sb + n * words && sb < cb + cw) {
              c.child("block.counter_address")
                  .error(map["block"]["counter_address"], "counter overlaps the sample window");
            }
          }
        });
    return st;
  }();
  return s;
}

const config::Schema<ModbusSettings>& ModbusSettings::schema() {
  static const config::Schema<ModbusSettings> s = [] {
    config::Schema<ModbusSettings> m("modbus source");
    m.field("transport", &ModbusSettings::transport,
            {.doc = "Modbus TCP or RTU (serial).", .required = true, .choices = {"tcp", "rtu"}})
        .field("host", &ModbusSettings::host, {.doc = "tcp: server host name or address."})
        .field("port", &ModbusSettings::port, {.doc = "tcp: server port.", .min = 1, .max = 65535})
        .field("device", &ModbusSettings::device, {.doc = "rtu: serial device, e.g. /dev/ttyUSB0."})
        .field("baud", &ModbusSettings::baud,
               {.doc = "rtu: bit rate, bit/s.", .min = 300, .max = 4000000})
        .field("parity", &ModbusSettings::parity,
               {.doc = "rtu: parity (the Modbus default is E).", .choices = {"N", "E", "O"}})
        .field("data_bits", &ModbusSettings::data_bits,
               {.doc = "rtu: data bits.", .min = 5, .max = 8})
        .field("stop_bits", &ModbusSettings::stop_bits,
               {.doc = "rtu: stop bits.", .min = 1, .max = 2})
        .field("unit_id", &ModbusSettings::unit_id,
               {.doc = "Modbus unit (slave) id of the device.", .min = 0, .max = 255})
        .field("response_timeout_s", &ModbusSettings::response_timeout_s,
               {.doc = "Seconds to wait for a reply (also the TCP connect timeout).",
                .min = 0.001,
                .max = 60})
        .field("pause_after_connect_s", &ModbusSettings::pause_after_connect_s,
               {.doc = "Seconds to wait after connecting before the first request (devices that "
                       "drop early requests).",
                .min = 0,
                .max = 60})
        .field("pause_between_requests_s", &ModbusSettings::pause_between_requests_s,
               {.doc = "Seconds of silence between two requests (slow devices, RS-485 turnaround).",
                .min = 0,
                .max = 10})
        .field("max_registers_per_request", &ModbusSettings::max_registers_per_request,
               {.doc = "Largest read the device accepts (the protocol limit is 125).",
                .min = 1,
                .max = 125})
        .field("reconnect_initial_s", &ModbusSettings::reconnect_initial_s,
               {.doc = "First delay before reconnecting; doubles after each failure.",
                .min = 0.001,
                .max = 600})
        .field("reconnect_max_s", &ModbusSettings::reconnect_max_s,
               {.doc = "Longest delay between reconnection attempts.", .min = 0.001, .max = 3600})
        .field("flush_period_s", &ModbusSettings::flush_period_s,
               {.doc = "Longest time a sample waits in a partly filled block before it is "
                       "published.",
                .min = 0.001,
                .max = 10})
        .field("streams", &ModbusSettings::streams,
               {.doc = "Register map: one entry per stream.", .required = true})
        .check([](const ModbusSettings& v, const YAML::Node& map, const config::Context& c) {
          const bool tcp = v.transport == "tcp";
          if (tcp && v.host.empty()) c.child("host").error(map, "required for transport tcp");
          if (!tcp && v.device.empty()) c.child("device").error(map, "required for transport rtu");
          for (const char* k : {"device", "baud", "parity", "data_bits", "stop_bits"}) {
            if (tcp && map[k]) c.child(k).error(map[k], "only valid for transport rtu");
          }
          for (const char* k : {"host", "port"}) {
            if (!tcp && map[k]) c.child(k).error(map[k], "only valid for transport tcp");
          }
          if (!tcp && (v.unit_id < 1 || v.unit_id > 247)) {
            c.child("unit_id").error(map["unit_id"], "rtu unit ids are 1..247");
          }
          if (v.reconnect_max_s < v.reconnect_initial_s) {
            c.child("reconnect_max_s").error(map, "must be >= reconnect_initial_s");
          }
          if (v.streams.empty())
            c.child("streams").error(map["streams"], "needs at least one stream");
          std::set<std::string> names;
          for (std::size_t i = 0; i < v.streams.size(); ++i) {
            if (!names.insert(v.streams[i].name).second) {
              c.child("streams").index(i).child("name").error(
                  map["streams"][i]["name"], "duplicate stream name '" + v.streams[i].name + "'");
            }
          }
        });
    return m;
  }();
  return s;
}

std::vector<ReadRequest> split_reads(RegisterFunction fn, std::uint32_t address,
                                     std::uint32_t count, std::uint32_t max_per_request,
                                     std::uint32_t value_words, std::uint32_t buffer_offset) {
  std::vector<ReadRequest> out;
  std::uint32_t chunk = std::clamp<std::uint32_t>(max_per_request, 1, 125);
  if (value_words > 1 && chunk >= value_words) chunk -= chunk % value_words;
  for (std::uint32_t done = 0; done < count;) {
    const std::uint32_t n = std::min(chunk, count - done);
    out.push_back({fn, static_cast<std::uint16_t>(address + done), static_cast<std::uint16_t>(n),
                   buffer_offset + done});
    done += n;
  }
  return out;
}

std::vector<StreamPlan> compile_plans(const ModbusSettings& s) {
  std::vector<StreamPlan> plans;
  const auto max_req = static_cast<std::uint32_t>(s.max_registers_per_request);
  for (const auto& st : s.streams) {
    StreamPlan p;
    p.name = st.name;
    p.function = st.function == "input" ? RegisterFunction::input : RegisterFunction::holding;
    p.format.type = parse_data_type(st.type).value_or(DataType::float32);
    p.format.order = parse_word_order(st.order).value_or(WordOrder::ABCD);
    p.format.scale = st.scale;
    p.format.offset = st.offset;
    if (st.valid_min) p.format.valid_min = *st.valid_min;
    if (st.valid_max) p.format.valid_max = *st.valid_max;
    p.poll_period_s = st.poll_period_s;
    const std::uint32_t words = register_count(p.format.type);
    const auto addr = static_cast<std::uint32_t>(st.address);
    if (!st.block) {
      p.block_samples = 1;
      p.buffer_registers = words;
      p.requests = split_reads(p.function, addr, words, max_req, words);
    } else {
      p.block_mode = true;
      p.pulse_counter = st.block->counts == "pulses";
      p.block_samples = static_cast<std::uint32_t>(st.block->samples);
      p.counter_bits = st.block->counter_type == "uint32" ? 32 : 16;
      p.counter_format.type = p.counter_bits == 32 ? DataType::uint32 : DataType::uint16;
      p.counter_format.order = parse_word_order(st.block->counter_order).value_or(WordOrder::ABCD);
      const std::uint32_t cw = p.counter_bits / 16;
      const auto caddr = static_cast<std::uint32_t>(st.block->counter_address);
      const std::uint32_t nwin = p.block_samples * words;
      if (caddr + cw == addr || addr + nwin == caddr) {
        // Adjacent: one span, so that counter and window come from the same reply whenever the
        // span fits one request (the only way a device can guarantee they match).
        const std::uint32_t lo = std::min(caddr, addr);
        p.counter_offset = caddr - lo;
        p.samples_offset = addr - lo;
        p.buffer_registers = cw + nwin;
        p.requests = split_reads(p.function, lo, p.buffer_registers, max_req, 1);
      } else {
        p.counter_offset = 0;
        p.samples_offset = cw;
        p.buffer_registers = cw + nwin;
        p.requests = split_reads(p.function, caddr, cw, max_req, cw, 0);
        auto win = split_reads(p.function, addr, nwin, max_req, words, cw);
        p.requests.insert(p.requests.end(), win.begin(), win.end());
      }
      if (p.requests.size() > 1) {
        // Counter first, so that the final re-read brackets every window request.
        const auto holds_counter = [&](const ReadRequest& r) {
          return r.buffer_offset <= p.counter_offset &&
                 p.counter_offset + cw <= r.buffer_offset + r.count;
        };
        const auto it = std::find_if(p.requests.begin(), p.requests.end(), holds_counter);
        if (it != p.requests.end()) std::rotate(p.requests.begin(), it, it + 1);
        p.verify_counter = true;
        p.counter_request = {p.function, static_cast<std::uint16_t>(caddr),
                             static_cast<std::uint16_t>(cw), 0};
      }
    }
    plans.push_back(std::move(p));
  }
  return plans;
}

}  // namespace vibfuse::acquisition::modbus
