// The recorder's settings schema (docs/recorder.md lists them, generated from here).
#include "vibfuse/recorder/recorder.hpp"

namespace vibfuse::recorder {

const config::Schema<RecorderSettings>& RecorderSettings::schema() {
  static const config::Schema<RecorderSettings> s = [] {
    config::Schema<RecorderSettings> sc("recorder publisher settings");
    sc.field("dir", &RecorderSettings::dir,
             {.doc = "directory of the recordings (created if missing); event captures go to "
                     "its events/ subdirectory."})
        .field("channels", &RecorderSettings::channels,
               {.doc = "channel names to record; empty or absent records every channel."})
        .field("continuous", &RecorderSettings::continuous,
               {.doc = "write rotating continuous recordings; false keeps only event captures."})
        .field("rotate_period_s", &RecorderSettings::rotate_period_s,
               {.doc = "start a new file after this much signal (sample clock), s.",
                .min = 1.0,
                .max = 7 * 86400.0})
        .field("rotate_bytes", &RecorderSettings::rotate_bytes,
               {.doc = "start a new file before one would exceed this size, bytes.",
                .min = 4096,
                .max = 2147483648.0})
        .field("retention_bytes", &RecorderSettings::retention_bytes,
               {.doc = "total size of continuous recordings kept; the oldest files are deleted "
                       "first, bytes.",
                .min = 4096})
        .field("header_update_period_s", &RecorderSettings::header_update_period_s,
               {.doc = "how often the sizes in open files' headers are refreshed, s (after a "
                       "crash, files are repaired at the next start anyway).",
                .min = 0.01,
                .max = 3600.0})
        .field("event_pre_s", &RecorderSettings::event_pre_s,
               {.doc = "signal kept before a trigger in an event capture, s.",
                .min = 0.0,
                .max = 600.0})
        .field("event_post_s", &RecorderSettings::event_post_s,
               {.doc = "signal recorded from the trigger on in an event capture, s.",
                .max = 600.0,
                .positive = true})
        .field("event_retention_bytes", &RecorderSettings::event_retention_bytes,
               {.doc = "total size of event captures kept; the oldest are deleted first, bytes.",
                .min = 4096})
        .field("trigger_abs_threshold_m_s2", &RecorderSettings::trigger_abs_threshold_m_s2,
               {.doc = "start an event capture when abs(a) exceeds this, m/s^2; 0 disables (alarm "
                       "events still trigger captures).",
                .min = 0.0})
        .field("event_on_alarm", &RecorderSettings::event_on_alarm,
               {.doc = "vibration alarm rises that start an event capture of their channel: alert "
                       "(into alert or danger), danger (into danger only), off.",
                .choices = {"alert", "danger", "off"}})
        .field("event_on_sensor_health", &RecorderSettings::event_on_sensor_health,
               {.doc = "sensor-health alarm rises (clipping, sensors_disagree, ...) also start a "
                       "capture."})
        .field("event_max_delay_s", &RecorderSettings::event_max_delay_s,
               {.doc = "how late an alarm may reach the recorder and still get its whole "
                       "pre-trigger window (the ring holds event_pre_s plus this), s.",
                .min = 0.0,
                .max = 60.0})
        .field("retry_min_s", &RecorderSettings::retry_min_s,
               {.doc = "after a failed write (disk full, quota, I/O error) recording pauses this "
                       "long before the next try, doubling on each failure, s.",
                .min = 0.001,
                .max = 3600.0})
        .field("retry_max_s", &RecorderSettings::retry_max_s,
               {.doc = "the longest pause between retries after failed writes, s.",
                .min = 0.001,
                .max = 86400.0});
    return sc;
  }();
  return s;
}

}  // namespace vibfuse::recorder
