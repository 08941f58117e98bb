// commserver C++ client: include this one header.  See docs/cpp.md.
#pragma once

#include "commserver/client.hpp"
#include "commserver/wire.hpp"
