# lumenfarm::http — the coordinator's status page, live previews and Prometheus metrics:
# the board the loop publishes to, the HTTP server (cpp-httplib), the page, the metrics
# text. Links the scheduler (it reads its state, on the loop's thread) and the PNG
# encoder; never the renderer (lumenfarm::core) itself.
add_library(lumenfarm_http status_board.cpp farm_publisher.cpp metrics_text.cpp
  status_page.cpp http_server.cpp status_service.cpp)
add_library(lumenfarm::http ALIAS lumenfarm_http)
lumenfarm_headers(lumenfarm_http http DIRS http)
target_link_libraries(lumenfarm_http
  PUBLIC lumenfarm::scheduler lumenfarm::proto lumenfarm::film nlohmann_json::nlohmann_json
         Threads::Threads
  PRIVATE lumenfarm::png PkgConfig::HTTPLIB spdlog::spdlog lumenfarm::warnings
          lumenfarm::sanitizers)
