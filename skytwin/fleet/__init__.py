"""skytwin.fleet: N UAVs over one city, one (shared) twin, scheduling across the fleet."""
