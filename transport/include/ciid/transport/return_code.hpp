#pragma once
// Fast DDS 2.9's ReturnCode_t, compared the one way that compiles: C++20 sees its comparison
// operators as ambiguous (the reversed candidates), so compare the raw value. For code that calls
// Fast DDS directly (the transport's own sources, the daemon's reliable trace writer).
#include <fastrtps/types/TypesBase.h>

#include <cstdint>

namespace ciid::transport {

// True when rc is RETCODE_OK. RT-safe.
inline bool rc_ok(const eprosima::fastrtps::types::ReturnCode_t& rc) noexcept {
  return rc() == static_cast<std::uint32_t>(eprosima::fastrtps::types::ReturnCode_t::RETCODE_OK);
}

}  // namespace ciid::transport
