// Progress reports of long-running stages.
#pragma once

#include <functional>

namespace warpcubes {

/// Called with the name of the running stage ("extract", "warp", ...) and the fraction of it done, in
/// [0, 1]. Called only from the thread that started the stage, a few hundred times per stage at most;
/// an empty callback costs nothing.
using ProgressCallback = std::function<void(const char* stage, double fraction)>;

} // namespace warpcubes
