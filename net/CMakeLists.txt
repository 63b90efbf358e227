# lumenfarm::net — the ZeroMQ transports behind proto's Transport: the worker's and clients'
# DEALER, the coordinator's ROUTER. The only library that includes zmq.hpp.
add_library(lumenfarm_net dealer_transport.cpp router_transport.cpp)
add_library(lumenfarm::net ALIAS lumenfarm_net)
lumenfarm_headers(lumenfarm_net net DIRS net)
target_link_libraries(lumenfarm_net
  PUBLIC lumenfarm::proto
  PRIVATE lumenfarm::util cppzmq spdlog::spdlog Threads::Threads
          lumenfarm::warnings lumenfarm::sanitizers)
