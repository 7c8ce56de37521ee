#pragma once
namespace carf {
inline constexpr const char* kVersion = "0.1.0";
}
