// SHA-256 (FIPS 180-4) of a byte string, as 64 lower-case hex digits: the ids of uploaded assets.
#pragma once

#include <string>
#include <string_view>

namespace vecset::serve {

std::string sha256_hex(std::string_view data);

}  // namespace vecset::serve
