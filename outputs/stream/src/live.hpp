#pragma once
// The live waveform view of the web UI: min/max per pixel of a channel's latest window, computed
// on the publisher's thread (never the fusion thread) and sent over a binary WebSocket at a fixed
// rate. A frame is skipped (counted) while the previous one is still being written, so a slow
// browser costs nothing but its own frames.
//
// Frame (little-endian): u32 magic "VFLW", u16 version 1, u16 channel id, f64 fs_hz,
// i64 first_index, u32 window_samples, u32 points, f64 time_s (Unix s of the first sample),
// then f32 min[points], f32 max[points] (m/s^2). 40-byte header, so the arrays are 4-aligned.

#include <cstdint>
#include <span>
#include <vector>

namespace vibfuse::stream {

inline constexpr std::uint32_t kLiveMagic = 0x574C4656;  // "VFLW"
inline constexpr std::size_t kLiveHeaderBytes = 40;

/// Min and max of each of `points` equal buckets of `x` (points <= x.size()).
void decimate_minmax(std::span<const double> x, std::size_t points, std::vector<float>& mins,
                     std::vector<float>& maxs);

/// One live frame, as sent.
std::vector<std::uint8_t> encode_live_frame(std::uint16_t channel, double fs_hz,
                                            std::int64_t first_index, double time_s,
                                            std::uint32_t window_samples,
                                            const std::vector<float>& mins,
                                            const std::vector<float>& maxs);

}  // namespace vibfuse::stream
