// The status page that `/` serves: one HTML file with its style and a little script, no
// external resources. The script polls /api/status every second and draws the jobs (the
// running one, the queued ones and those finished lately), the workers with their
// devices (host, cores, threads), states, leases and iterations/s, and per job its
// preview image, reloaded whenever the coordinator has published a newer one.
#pragma once

#include <string_view>

namespace lumenfarm {

std::string_view StatusPageHtml();

}  // namespace lumenfarm
