#pragma once
/// Version and ABI stamp of the safeland framework.
///
/// kAbiVersion changes whenever a type that crosses the plugin boundary (value types in types.hpp,
/// stage interfaces in stage.hpp, the registry in plugin.hpp) changes layout or virtual table. The
/// loader refuses a plugin whose stamp differs (see docs/writing-a-plugin.md, "ABI policy").
#include <cstdint>

namespace safeland {

inline constexpr const char* kVersion = "0.8.1";
inline constexpr std::uint32_t kAbiVersion = 7;  // 2: frame and zone filter kinds, LandingZone::reason;
                                                 // 3: Frame/FrameRecord::capture_steady_s, RunSummary latency and not-ready counters;
                                                 // 4: StageTiming::cpu_ms, RunSummary::stage_mean_cpu_ms and threads (parallel graph)
                                                 // 5: CameraIntrinsics::distortion and distortion_coeffs (lens models)
                                                 // 6: the MAVLink library's Link, LinkOptions, LinkStats, ParserOptions and
                                                 //    ParserStats (message signing, tcpin); safeland/image_io.hpp
                                                 // 7: the MAVLink library's Endpoint (ipv6), Link (IPv6 peer address,
                                                 //    restored signing timestamp) and message variant (SETUP_SIGNING)

}  // namespace safeland
