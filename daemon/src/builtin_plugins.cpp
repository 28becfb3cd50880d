// The plugin composition root: every source and publisher type compiled into vibfused is
// registered here, and nowhere else. A plugin library vibfuse::<lib> that exists in the build is
// linked into vibfuse::engine and announced as the macro VIBFUSE_HAVE_<LIB> (daemon/CMakeLists.txt,
// e.g. vibfuse::source_modbus -> VIBFUSE_HAVE_SOURCE_MODBUS),
// so this file builds at every stage of the tree's growth.
//
// TO ADD A PLUGIN: add one guarded include and one guarded registration line below, in the
// matching section, and add the library name to `vibfuse_plugin_libs` in daemon/CMakeLists.txt.
#include "vibfuse/daemon/config.hpp"

// ---- source plugin headers ----
#ifdef VIBFUSE_HAVE_SOURCE_SIMULATED
#include "vibfuse/acquisition/simulated.hpp"
#endif
#ifdef VIBFUSE_HAVE_SOURCE_MODBUS
#include "vibfuse/acquisition/modbus/modbus_source.hpp"
#endif
#ifdef VIBFUSE_HAVE_SOURCE_CAN
#include "vibfuse/can/plugin.hpp"
#endif

// ---- publisher plugin headers ----
#ifdef VIBFUSE_HAVE_ALARMS
#include "vibfuse/alarms/publisher.hpp"
#endif
#ifdef VIBFUSE_HAVE_STREAM
#include "vibfuse/stream/stream_publisher.hpp"
#endif
#ifdef VIBFUSE_HAVE_RECORDER
#include "vibfuse/recorder/recorder.hpp"
#endif
#ifdef VIBFUSE_HAVE_MQTT
#include "vibfuse/mqtt/publisher.hpp"
#endif
#ifdef VIBFUSE_HAVE_ORDERS_PUBLISHER
#include "vibfuse/orders/publisher.hpp"
#endif

namespace vibfuse::daemon {

void register_builtin_plugins(PluginRegistries& registries) {
  // ---- sources: registries.sources.add(<descriptor>()); ----
#ifdef VIBFUSE_HAVE_SOURCE_SIMULATED
  registries.sources.add(acquisition::simulated_source_descriptor());
#endif
#ifdef VIBFUSE_HAVE_SOURCE_MODBUS
  registries.sources.add(acquisition::modbus_source_descriptor());
#endif
#ifdef VIBFUSE_HAVE_SOURCE_CAN
  registries.sources.add(can::socketcan_source_descriptor());
  registries.sources.add(can::candump_source_descriptor());
#endif

  // ---- publishers: registries.publishers.push_back(<descriptor>()); ----
#ifdef VIBFUSE_HAVE_ALARMS
  registries.publishers.push_back(alarms::monitoring_publisher_descriptor());
#endif
#ifdef VIBFUSE_HAVE_STREAM
  registries.publishers.push_back(stream::stream_publisher_descriptor());
#endif
#ifdef VIBFUSE_HAVE_RECORDER
  registries.publishers.push_back(recorder::recorder_publisher_descriptor());
#endif
#ifdef VIBFUSE_HAVE_MQTT
  registries.publishers.push_back(mqtt::mqtt_publisher_descriptor());
#endif
#ifdef VIBFUSE_HAVE_ORDERS_PUBLISHER
  registries.publishers.push_back(orders::orders_publisher_descriptor());
#endif
  (void)registries;
}

}  // namespace vibfuse::daemon
