# lumenfarm::worker — device binding, iteration loop, transport (issue 4).
